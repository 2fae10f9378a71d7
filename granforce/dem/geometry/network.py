"""What a solved state reports beyond the bottom-wall forces: every contact, the load each
particle carries, and the force each wall takes from each particle.

Everything here is a pure function of the final state ``q`` (the same Hertz law and wall
geometry as :mod:`granforce.dem.forces`, from :mod:`granforce.dem.laws.normal` and
:mod:`granforce.dem.geometry.boundary`, so a wall force here is bit for bit the solver's
``bottom_forces``), divided by the case's input force F_i (``scene.f_in`` where the scene has
point loads, else the top-wall load). Bodies are 0-based particle indices; a wall is a negative
code, the same as :class:`granforce.dem.geometry.contacts.ContactNetwork`: -1 left, -2 right, -3
bottom, -4 top. Outputs for people number particles 1..N (docs/hdf5.md).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from granforce.dem.geometry.boundary import disk_wall_overlap, pair_separation
from granforce.dem.jit import kernel
from granforce.dem.laws.normal import hertz_force, hertz_pair_constant, hertz_wall_constant

WALLS = ("left", "right", "bottom", "top")
WALL_CODES = {"left": -1, "right": -2, "bottom": -3, "top": -4}


def input_force(scene) -> float:
    """F_i of a scene: the top load minus the points' vertical parts (y up), or the load."""
    return float(getattr(scene, "f_in", scene.load))


@kernel
def _state_contacts(q, k, radius, active, width, f_in, store, normals, bi, bj, bf, bnx, bny, start, cmax, csum,
                    walls):
    """One state: its contacts from ``start`` on (when ``store``; their normals too when
    ``normals``), each particle's largest and summed contact force and each wall's force per
    particle (all / f_in); returns the count."""
    n = radius.size
    c = start
    for i in range(n):
        cmax[i] = 0.0
        csum[i] = 0.0
        for w in range(4):
            walls[w, i] = 0.0
    for i in range(n):
        if not active[i]:
            continue
        for j in range(i + 1, n):
            if not active[j]:
                continue
            dx, dy, r2, s = pair_separation(q, radius, i, j)
            if r2 < s * s:
                r = np.sqrt(r2)
                d = s - r
                fm = hertz_force(hertz_pair_constant(k[i], k[j], radius[i], radius[j]), d) / f_in
                cmax[i] = max(cmax[i], fm)
                cmax[j] = max(cmax[j], fm)
                csum[i] += fm
                csum[j] += fm
                if store:
                    bi[c] = i
                    bj[c] = j
                    bf[c] = fm
                    if normals:
                        bnx[c] = dx / r
                        bny[c] = dy / r
                c += 1
    for i in range(n):
        if not active[i]:
            continue
        for w in range(4):
            d, nx, ny = disk_wall_overlap(q, radius, i, w, width)
            if d > 0.0:
                fm = hertz_force(hertz_wall_constant(k[i], radius[i]), d) / f_in
                walls[w, i] = fm
                cmax[i] = max(cmax[i], fm)
                csum[i] += fm
                if store:
                    bi[c] = i
                    bj[c] = -1 - w
                    bf[c] = fm
                    if normals:
                        bnx[c] = nx
                        bny[c] = ny
                c += 1
    return c - start


@kernel
def _batch_loads(q, kmat, radius, active, width, f_in, cmax, csum, walls):
    dummy_i = np.zeros(0, dtype=np.int64)
    dummy_f = np.zeros(0)
    counts = np.zeros(q.shape[0], dtype=np.int64)
    for g in range(q.shape[0]):
        # np.bool_, np.int64: constants would compile a version of their own (Numba literals)
        counts[g] = _state_contacts(q[g], kmat[g], radius, active, width, f_in, np.bool_(False), np.bool_(False),
                                    dummy_i, dummy_i, dummy_f, dummy_f, dummy_f, np.int64(0), cmax[g], csum[g],
                                    walls[g])
    return counts


@kernel
def _batch_report(q, kmat, radius, active, width, f_in, normals, lo, offsets, bi, bj, bf, bnx, bny, cmax, csum,
                  walls):
    """The loads and the contacts of states lo, lo+1, ... in one pass, each state's contacts
    after the one before's (``offsets``); stops before a state that might not fit in the
    buffers (``most``: every pair and every wall touching) and returns the first state not done."""
    n = radius.size
    na = 0
    for i in range(n):
        if active[i]:
            na += 1
    most = na * (na - 1) // 2 + 4 * na
    cap = bi.size
    for g in range(lo, q.shape[0]):
        start = offsets[g]
        if start + most > cap:
            return g
        offsets[g + 1] = start + _state_contacts(q[g], kmat[g], radius, active, width, f_in, np.bool_(True),
                                                 np.bool_(normals), bi, bj, bf, bnx, bny, start, cmax[g], csum[g],
                                                 walls[g])
    return q.shape[0]


@dataclass(frozen=True, eq=False)
class Loads:
    """Per genome and particle, / F_i: ``contact_max`` the largest single contact force,
    ``contact_sum`` the sum of contact-force magnitudes (wall contacts included), ``walls`` the
    force each wall takes from each particle, in the order of ``WALLS``. ``extra``: (g,)
    columns that a layer above derives from the same states (a holding power)."""

    contact_max: np.ndarray   # (g, n)
    contact_sum: np.ndarray   # (g, n)
    walls: np.ndarray         # (g, 4, n)
    n_contacts: np.ndarray    # (g,)
    extra: dict = field(default_factory=dict)

    def wall(self, name: str) -> np.ndarray:
        return self.walls[:, WALLS.index(name), :]


@dataclass(frozen=True, eq=False)
class Contacts:
    """Every force-carrying contact of g states as flat arrays: genome g's contacts are rows
    ``offsets[g]:offsets[g+1]``. ``i`` is a particle (0-based), ``j`` a particle or a wall code
    (negative); ``force`` is the normal force / F_i, ``normal`` the unit normal from i to j."""

    offsets: np.ndarray   # (g+1,)
    i: np.ndarray         # (m,)
    j: np.ndarray         # (m,)
    force: np.ndarray     # (m,)
    normal: np.ndarray    # (m, 2)

    def of(self, g: int) -> slice:
        return slice(int(self.offsets[g]), int(self.offsets[g + 1]))


def _inputs(scene, genomes, q):
    q = np.ascontiguousarray(np.atleast_2d(q), dtype=np.float64)
    kmat = np.ascontiguousarray(scene.stiffness(np.atleast_2d(genomes)), dtype=np.float64)
    return q, kmat


def particle_loads(scene, genomes, q) -> Loads:
    """The load every particle carries and every wall's force per particle, for states q."""
    q, kmat = _inputs(scene, genomes, q)
    g, n = kmat.shape
    cmax = np.zeros((g, n))
    csum = np.zeros((g, n))
    walls = np.zeros((g, 4, n))
    counts = _batch_loads(q, kmat, scene.radius, scene.active, scene.width, input_force(scene), cmax, csum, walls)
    return Loads(cmax, csum, walls, counts)


def contact_list(scene, genomes, q, normals: bool = True) -> tuple[Contacts, Loads]:
    """Every contact of states q as flat arrays with per-genome offsets, and their loads, in one
    pass over the states (``normals=False`` leaves ``Contacts.normal`` empty, (0, 2))."""
    q, kmat = _inputs(scene, genomes, q)
    g, n = kmat.shape
    cmax = np.zeros((g, n))
    csum = np.zeros((g, n))
    walls = np.zeros((g, 4, n))
    offsets = np.zeros(g + 1, np.int64)
    # a triangular packing has about 2.5 contacts a particle; the buffers grow where it has more
    cap = 3 * n * g + n * n
    bi = np.empty(cap, np.int64)
    bj = np.empty(cap, np.int64)
    bf = np.empty(cap)
    bnx = np.empty(cap if normals else 0)
    bny = np.empty(cap if normals else 0)
    done = 0
    while True:
        done = _batch_report(q, kmat, scene.radius, scene.active, scene.width, input_force(scene), normals, done,
                             offsets, bi, bj, bf, bnx, bny, cmax, csum, walls)
        if done == g:
            break
        cap = 2 * cap
        bi, bj, bf = (np.resize(a, cap) for a in (bi, bj, bf))
        if normals:
            bnx, bny = np.resize(bnx, cap), np.resize(bny, cap)
    m = int(offsets[-1])
    normal = np.stack([bnx[:m], bny[:m]], axis=1) if normals else np.zeros((0, 2))
    return (Contacts(offsets, bi[:m].copy(), bj[:m].copy(), bf[:m].copy(), normal),
            Loads(cmax, csum, walls, np.diff(offsets)))


def touching_wall(rows, wall: str) -> list[int]:
    """0-based particles that touch ``wall`` in the lattice: the bottom row, the top row, or
    the end particle of each row that reaches a side wall (the long rows)."""
    rows = list(rows)
    starts = np.concatenate([[0], np.cumsum(rows)[:-1]]).astype(int)
    if wall == "bottom":
        return list(range(rows[0]))
    if wall == "top":
        return list(range(int(starts[-1]), int(starts[-1]) + rows[-1]))
    long = max(rows)
    ends = []
    for s, r in zip(starts, rows):
        if r == long:
            ends.append(int(s) if wall == "left" else int(s) + r - 1)
    return ends
