"""``granforce pack``: a disordered packing of N disks between the side walls, jammed under the
free top wall's load, written as a disk file (granforce.dem.disks, docs/scenes.md).

1. Sizes: bidisperse by default, half the disks (N // 2, picked by the seed) large, diameter
   ratio 1.4 (the usual choice for 2D jamming: it does not crystallise), number-mean diameter 1;
   or, with ``polydispersity`` P, diameters 1 + P z, z standard normal clipped at 3 (as
   ``scene.polydispersity`` draws them).
2. Placing: the disks on a loose square grid of pitch 1.02 d_max, one a cell, the cells and
   a jitter within each cell's slack drawn from the seed; no two overlap.
3. Settling: every disk pulled down by a weight load / N (a point load, granforce.dem.scene)
   under a top wall loaded by 0.001 load, relaxed by the package's FIRE (granforce.dem.relax.fire)
   to 1e-6 of the weight: a deposit, the dense start that the top load alone cannot make of a
   loose gas (a disk with no contact feels no force).
4. Jamming: the weights removed, the top wall's load on, relaxed by FIRE to ``tol`` (1e-8 F_i):
   the static state under the top load that the file states.

The state is jammed when FIRE converged and every disk that is not a rattler has at least three
contacts (walls included): rattlers are removed one by one, a disk with fewer than three
contacts among the remaining ones, until none is left (``JammedPacking.rattlers``). The file holds
the jammed state's positions, the bottom disks first, left to right, then the others from the
bottom up (the order a disk file's particles take, granforce.dem.disks, and a narrow band for
the Newton solver). Everything is deterministic: the same arguments give the same file, to the
byte.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.dem.disks import BOTTOM_GAP, DiskFile, check_disks, write_disks
from granforce.dem.scene import Scene
from granforce.errors import UserError

RATIO = 1.4          # large / small diameter of the bidisperse packing
PHI_GUESS = 0.84     # packing fraction that sets the default width (a roughly square packing)
LOAD_PER_WIDTH = 0.002   # default top load per unit width (issue 24's lattices: 0.002 L)
SETTLE_TOL = 1e-6
TOL = 1e-8
PITCH = 1.02        # the placing grid's pitch, in largest diameters


@dataclass(frozen=True)
class JammedPacking:
    x: np.ndarray
    y: np.ndarray
    radius: np.ndarray
    width: float
    load: float
    residual: float       # max force residual / F_i of the jammed state
    contacts: np.ndarray  # (n,) contacts of each disk, walls included
    rattlers: np.ndarray  # (n,) bool
    steps: tuple          # FIRE steps of the settling and of the jamming
    seconds: tuple

    @property
    def n(self) -> int:
        return int(self.x.size)

    @property
    def jammed(self) -> bool:
        backbone = ~self.rattlers
        return bool(self.residual <= TOL and backbone.any() and np.all(self.contacts[backbone] >= 3))

    @property
    def packing_fraction(self) -> float:
        """Disk area over the area below the highest disk's top."""
        return float(np.sum(np.pi * self.radius ** 2) / (self.width * np.max(self.y + self.radius)))


def diameters(n: int, rng: np.random.Generator, polydispersity: float | None) -> np.ndarray:
    if polydispersity is None:
        small = 2.0 / (1.0 + RATIO)   # number-mean diameter 1
        large = np.zeros(n, dtype=bool)
        large[rng.permutation(n)[:n // 2]] = True
        return np.where(large, RATIO * small, small)
    return 1.0 + polydispersity * np.clip(rng.standard_normal(n), -3.0, 3.0)


def default_width(d: np.ndarray) -> float:
    """The width of a roughly square packing of these disks at PHI_GUESS, to 3 decimals."""
    return round(float(np.sqrt(np.sum(np.pi / 4 * d ** 2) / PHI_GUESS)), 3)


def check_width(n: int, seed: int, polydispersity: float | None, width: float | None) -> float:
    """The packing's width (default_width where None, at least the placing grid's pitch); refuses
    one narrower than the pitch, 1.02 times the largest diameter, before any work."""
    d = diameters(n, np.random.default_rng(seed), polydispersity)   # pack's own first draw
    pitch = PITCH * float(d.max())
    if width is None:
        return max(default_width(d), round(pitch + 5e-4, 3))
    if width < pitch:
        raise UserError(f"--width {width:g}: narrower than the largest disk with room to place it "
                        f"({PITCH:g} x {float(d.max()):.4g} D = {pitch:.4g} D)")
    return float(width)


def _place(d: np.ndarray, width: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    n = d.size
    pitch = PITCH * float(d.max())
    cols = max(1, int(width // pitch))
    cell = width / cols
    rows = -(-n // cols)
    slot = rng.permutation(rows * cols)[:n]
    cx = (slot % cols + 0.5) * cell
    cy = (slot // cols + 0.5) * pitch
    x = cx + 0.9 * rng.uniform(-1.0, 1.0, n) * (cell - d) / 2
    y = cy + 0.9 * rng.uniform(-1.0, 1.0, n) * (pitch - d) / 2
    return x, y


def _scene(x, y, r, width, load, points=None) -> Scene:
    n = x.size
    q0 = np.empty(2 * n + 1)
    q0[0:2 * n:2] = x
    q0[1:2 * n:2] = y
    q0[2 * n] = float(np.max(y + r))
    mass = np.ones(2 * n + 1)
    mass[2 * n] = float(width)
    bottom = np.flatnonzero(y - r <= BOTTOM_GAP)
    if bottom.size == 0:   # a loose start: the lowest disk stands for the floor's (tolerances only)
        bottom = np.array([int(np.argmin(y - r))])
    return Scene((n,), r, q0, mass, np.ones(n, dtype=np.bool_), float(width), 3.0, float(load), bottom, points)


def count_contacts(scene: Scene, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(contacts, rattlers) of a state: each disk's contacts with disks and walls, and the
    rattlers, removed one by one while a disk has fewer than three contacts with the rest."""
    from granforce.dem.geometry.network import contact_list

    n = scene.n
    c, _ = contact_list(scene, np.zeros((1, n), np.uint8), q[None, :], normals=False)
    count = np.bincount(c.i, minlength=n) + np.bincount(c.j[c.j >= 0], minlength=n)
    alive = np.ones(n, dtype=bool)
    while True:
        keep = alive[c.i] & ((c.j < 0) | alive[np.maximum(c.j, 0)])
        live = np.bincount(c.i[keep], minlength=n) + np.bincount(c.j[keep & (c.j >= 0)], minlength=n)
        now = alive & (live >= 3)
        if np.array_equal(now, alive):
            return count, ~alive
        alive = now


def pack(n: int, seed: int, polydispersity: float | None = None, width: float | None = None,
         load: float | None = None, stage=lambda text: None) -> JammedPacking:
    """A jammed packing (see the module's text); ``stage(text)`` is told each stage's start."""
    import time

    from granforce.dem.solve import SolverSettings, solve

    width = check_width(n, seed, polydispersity, width)
    rng = np.random.default_rng(seed)
    d = diameters(n, rng, polydispersity)
    load = LOAD_PER_WIDTH * width if load is None else float(load)
    r = d / 2.0
    stage("placing")
    x, y = _place(d, width, rng)
    genome = np.zeros((1, n), np.uint8)

    stage("settling under a weight on every disk (FIRE)")
    t0 = time.perf_counter()
    weight = np.zeros((n, 2))
    weight[:, 1] = -load / n
    settle = solve(_scene(x, y, r, width, 1e-3 * load, weight), genome,
                   SolverSettings(method="fire", tol=SETTLE_TOL, probe=False))
    if not settle.converged[0]:
        raise UserError(f"pack: the settling did not converge ({settle.reason(0)}); try another --seed")
    q = settle.q[0]
    x, y = q[0:2 * n:2].copy(), q[1:2 * n:2].copy()
    t1 = time.perf_counter()

    stage("jamming under the top load (FIRE)")
    jam_scene = _scene(x, y, r, width, load)
    jam = solve(jam_scene, genome, SolverSettings(method="fire", tol=TOL, probe=False))
    q = jam.q[0]
    x, y = q[0:2 * n:2].copy(), q[1:2 * n:2].copy()
    t2 = time.perf_counter()
    stage("counting contacts")
    contacts, rattlers = count_contacts(jam_scene, q)

    # the file's order: bottom disks left to right, then the rest from the bottom up
    bottom = y - r <= BOTTOM_GAP
    order = np.lexsort((x, y, ~bottom))
    order = np.concatenate([order[:bottom.sum()][np.argsort(x[order[:bottom.sum()]], kind="stable")],
                            order[bottom.sum():]])
    return JammedPacking(x[order], y[order], r[order], width, load, float(jam.residual[0]), contacts[order],
                   rattlers[order], (int(settle.iterations[0]), int(jam.iterations[0])), (t1 - t0, t2 - t1))


def write_packing(path, p: JammedPacking, seed: int, polydispersity: float | None) -> None:
    """The packing as a disk file, checked as ``scene.disks`` will check it."""
    check_disks(DiskFile(str(path), p.x, p.y, p.radius, None, p.width, np.arange(p.n) + 3), p.width)
    sizes = f"polydispersity {polydispersity:g}" if polydispersity is not None else f"bidisperse {RATIO:g}"
    write_disks(path, p.x, p.y, p.radius, p.width, comments=(
        f"granforce pack --n {p.n} --seed {seed}: {sizes}, jammed under the top load {p.load!r} (k_soft D^2)",
        f"rattlers {int(p.rattlers.sum())}, mean contacts of the others {p.contacts[~p.rattlers].mean():.3f}, "
        f"residual {p.residual:.2e} F_i",
    ))
