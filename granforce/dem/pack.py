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

Both relaxations run FIRE as ``solve(scene, every disk soft, SolverSettings(method="fire"))``
does (granforce.dem.relax.protocol.solve_one), to the bit, but in calls into its kernel of at
most CHUNK_WORK disk-steps (:func:`relax`): Python sees Ctrl-C only between two calls into a
compiled kernel, so that an interrupt stops a pack within one call (about a quarter of a second),
not at the end of the stage.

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
from granforce.dem.status import CONVERGED, MAX_STEPS, REASONS, SADDLE
from granforce.errors import UserError

RATIO = 1.4          # large / small diameter of the bidisperse packing
PHI_GUESS = 0.84     # packing fraction that sets the default width (a roughly square packing)
LOAD_PER_WIDTH = 0.002   # default top load per unit width (issue 24's lattices: 0.002 L)
SETTLE_TOL = 1e-6
TOL = 1e-8
PITCH = 1.02        # the placing grid's pitch, in largest diameters
# FIRE's work per call into its kernel, in disk-steps (a step costs about its disks' number):
# 1,000 steps at 2,000 disks, about 0.2 s, 20 steps at 100,000
CHUNK_WORK = 2_000_000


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


@dataclass
class FireRun:
    """FIRE's state between two calls into its kernel (granforce.dem.relax.fire.fire_relax, which
    continues from it in place): positions, velocities, FIRE's own state, the candidate list
    (pairs, their constants, their count, -1 for none yet, and where it was built) and the
    forces at q."""
    q: np.ndarray
    v: np.ndarray
    st: np.ndarray
    pairs: np.ndarray
    cpair: np.ndarray
    npairs: int
    ref: np.ndarray
    f: np.ndarray

    def copy(self) -> "FireRun":
        return FireRun(self.q.copy(), self.v.copy(), self.st.copy(), self.pairs.copy(), self.cpair.copy(),
                       self.npairs, self.ref.copy(), self.f.copy())


@dataclass(frozen=True)
class Relaxed:
    """A relaxation's end, as SolveResult holds it for one genome."""
    q: np.ndarray
    status: int
    residual: float      # max force residual / F_i
    iterations: int      # FIRE steps

    @property
    def converged(self) -> bool:
        return self.status == CONVERGED

    def reason(self) -> str:
        return REASONS.get(self.status, f"status {self.status}")


def fire_chunk(scene: Scene, k: np.ndarray, run: FireRun, tol_abs: float, budget: int) -> tuple[int, int, float]:
    """At most ``budget`` FIRE steps from ``run``, in place: (status, steps, residual)."""
    from granforce.dem.geometry.contacts import SKIN
    from granforce.dem.relax.fire import fire_relax

    status, steps, res, run.npairs = fire_relax(run.q, run.v, run.st, scene.mass, k, scene.radius, scene.active,
                                                run.pairs, run.cpair, run.npairs, run.ref, SKIN, scene.width,
                                                scene.fext, tol_abs, budget, run.f)
    return int(status), int(steps), float(res)


def _seam_is_exact(run: FireRun) -> bool:
    """Whether FIRE continues from this state as it would have without the seam. fire_relax
    recomputes the forces at q (the same bits, with the same candidate list) and the power
    f . v (summed in another order than its loop sums it: only its sign is read, which the two
    sums agree on unless it is within their round-off of zero)."""
    import math

    prod = run.f * run.v
    scale = float(np.abs(prod).sum())
    return scale == 0.0 or abs(math.fsum(prod)) > 4.0 * prod.size * np.finfo(float).eps * scale


def is_minimum(scene: Scene, k: np.ndarray, q: np.ndarray) -> bool:
    """The solver's stability test of a converged state (granforce.dem.relax.protocol.check_minimum:
    its Hessian positive definite, rattlers pinned), with the disks numbered bottom-up. The test
    is one of the matrix, whatever the numbering; the band its factorisation needs is not: in a
    packing's own order (the placing's, random) it is every coordinate, a 4,001-wide band at
    2,000 disks (36 s in one uninterruptible call), bottom-up a few rows of disks (0.1 s)."""
    from granforce.dem.forces import pair_constants
    from granforce.dem.geometry.contacts import SKIN, build_pairs
    from granforce.dem.relax.protocol import check_minimum

    n = scene.n
    order = np.lexsort((q[0:2 * n:2], q[1:2 * n:2]))
    dof = np.empty(2 * n + 1, dtype=np.int64)
    dof[0:2 * n:2], dof[1:2 * n:2], dof[2 * n] = 2 * order, 2 * order + 1, 2 * n
    q, k, radius, active = q[dof], np.ascontiguousarray(k[order]), scene.radius[order], scene.active[order]
    cap = 12 * n + 16
    pairs, cpair, ref = np.zeros((cap, 2), dtype=np.int64), np.zeros(cap), np.zeros(2 * n + 1)
    npairs = build_pairs(q, radius, active, SKIN, pairs, ref)
    if npairs > 0:
        pair_constants(k, radius, pairs, npairs, cpair)
    stable, _ = check_minimum(q, k, radius, active, pairs, cpair, npairs, scene.width)
    return bool(stable)


def relax(scene: Scene, tol: float, max_steps: int | None = None, chunk: int | None = None,
          check_stable: bool = True) -> Relaxed:
    """FIRE from ``scene.q0`` to ``tol`` F_i, every disk soft: what ``solve(scene, zeros,
    SolverSettings(method="fire", tol=tol, probe=False))`` returns for it, to the bit (its
    state, residual and steps; its status, with the stability test where ``check_stable``, in
    :func:`is_minimum`'s numbering), in calls of at most ``chunk`` steps (default CHUNK_WORK / n),
    so that Ctrl-C is seen between two. ``max_steps``: the solver's cap (SolverSettings.max_steps).

    A seam between two calls is exact where the last step neither rebuilt the candidate list (the
    kernel's loop goes on with the forces of the old list, a new call computes them with the new
    one) nor left the power f . v within round-off of zero (:func:`_seam_is_exact`); at any other
    seam the call is run again from its start one step longer."""
    from granforce.dem.compile_note import note_kernels
    from granforce.dem.relax.fire import fire_relax, fire_state
    from granforce.dem.relax.md import md_timestep
    from granforce.dem.relax.protocol import check_minimum, roundoff_floor
    from granforce.dem.solve import SolverSettings

    max_steps = SolverSettings().max_steps if max_steps is None else int(max_steps)
    note_kernels("the FIRE kernels", "about 15 s", (fire_relax, check_minimum))
    n, m = scene.n, scene.n_dof
    k = np.ascontiguousarray(scene.stiffness(np.zeros(n, np.uint8)), dtype=np.float64)
    f_in = scene.f_in
    tol_abs = max(tol * f_in, roundoff_floor(f_in, k, scene.radius, scene.bottom.size, scene.width, scene.q0[m - 1]))
    cap = 12 * n + 16
    run = FireRun(scene.q0.copy(), np.zeros(m), fire_state(md_timestep(max(scene.k_ratio, float(k.max()))), f_in),
                  np.zeros((cap, 2), dtype=np.int64), np.zeros(cap), -1, np.zeros(m), np.zeros(m))
    chunk = max(1, CHUNK_WORK // n) if chunk is None else int(chunk)
    steps, res = 0, np.inf
    while True:
        start, budget = run.copy(), min(chunk, max_steps - steps)
        while True:
            status, used, res_c = fire_chunk(scene, k, run, tol_abs, budget)
            if (status != MAX_STEPS or used < budget or steps + used >= max_steps
                    or (np.isfinite(res_c) and _seam_is_exact(run))):
                break
            run, budget = start.copy(), min(budget + 1, max_steps - steps)   # a seam the kernel would not have
        if not (status == MAX_STEPS and used == 0):   # a call that stopped at once: the residual is the last step's
            res = res_c
        steps += used
        if status != MAX_STEPS or used < budget or steps >= max_steps:
            break
    if check_stable and status == CONVERGED and run.npairs >= 0 and not is_minimum(scene, k, run.q):
        status = SADDLE
    return Relaxed(run.q, status, res / f_in, steps)


def pack(n: int, seed: int, polydispersity: float | None = None, width: float | None = None,
         load: float | None = None, stage=lambda text: None) -> JammedPacking:
    """A jammed packing (see the module's text); ``stage(text)`` is told each stage's start."""
    import time

    width = check_width(n, seed, polydispersity, width)
    rng = np.random.default_rng(seed)
    d = diameters(n, rng, polydispersity)
    load = LOAD_PER_WIDTH * width if load is None else float(load)
    r = d / 2.0
    stage("placing")
    x, y = _place(d, width, rng)

    stage("settling under a weight on every disk (FIRE)")
    t0 = time.perf_counter()
    weight = np.zeros((n, 2))
    weight[:, 1] = -load / n
    settle = relax(_scene(x, y, r, width, 1e-3 * load, weight), SETTLE_TOL)
    if not settle.converged:
        raise UserError(f"pack: the settling did not converge ({settle.reason()}); try another --seed")
    q = settle.q
    x, y = q[0:2 * n:2].copy(), q[1:2 * n:2].copy()
    t1 = time.perf_counter()

    stage("jamming under the top load (FIRE)")
    jam_scene = _scene(x, y, r, width, load)
    jam = relax(jam_scene, TOL, check_stable=False)   # the file states the residual and the contacts
    q = jam.q
    x, y = q[0:2 * n:2].copy(), q[1:2 * n:2].copy()
    t2 = time.perf_counter()
    stage("counting contacts")
    contacts, rattlers = count_contacts(jam_scene, q)

    # the file's order: bottom disks left to right, then the rest from the bottom up
    bottom = y - r <= BOTTOM_GAP
    order = np.lexsort((x, y, ~bottom))
    order = np.concatenate([order[:bottom.sum()][np.argsort(x[order[:bottom.sum()]], kind="stable")],
                            order[bottom.sum():]])
    return JammedPacking(x[order], y[order], r[order], width, load, float(jam.residual), contacts[order],
                         rattlers[order], (settle.iterations, jam.iterations), (t1 - t0, t2 - t1))


def write_packing(path, p: JammedPacking, seed: int, polydispersity: float | None) -> None:
    """The packing as a disk file, checked as ``scene.disks`` will check it."""
    check_disks(DiskFile(str(path), p.x, p.y, p.radius, None, p.width, np.arange(p.n) + 3), p.width)
    sizes = f"polydispersity {polydispersity:g}" if polydispersity is not None else f"bidisperse {RATIO:g}"
    write_disks(path, p.x, p.y, p.radius, p.width, comments=(
        f"granforce pack --n {p.n} --seed {seed}: {sizes}, jammed under the top load {p.load!r} (k_soft D^2)",
        f"rattlers {int(p.rattlers.sum())}, mean contacts of the others {p.contacts[~p.rattlers].mean():.3f}, "
        f"residual {p.residual:.2e} F_i",
    ))
