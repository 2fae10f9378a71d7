"""The Python entry point of the DEM: ``solve(scene, genomes, settings)``."""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from granforce.dem.relax.batch import solve_batch, thread_pool
from granforce.dem.static.large import LARGE_FROM, solve_large
from granforce.dem.relax.md import md_timestep
from granforce.dem.relax.protocol import (
    MOVE_LIMIT, SWITCH_TOL, I_BYMD, I_DOUBT, I_ITERS, I_MULTI, I_RESID, I_STABLE, I_STATUS, METHODS, N_INFO,
)
from granforce.dem.geometry.contacts import CELL_LIST_FROM, overlapping_pairs
from granforce.dem.geometry.rearranged import rearranged as is_rearranged
from granforce.dem.scene import Scene
from granforce.dem.status import CONVERGED, REASONS
from granforce.dem.compile_note import note_if_compiling
from granforce.errors import UserError
from granforce.genome import parse_genome

# The largest overlap (units of D, disk-disk or disk-wall) of a state the Hertz law still
# describes (docs/solver.md, "The contact law's range"). Hertz treats each body as a half-space
# near its contact, so the contact width must stay small against the radius; at this overlap a
# wall contact is already a/R = 0.55 wide (a disk-disk one 0.39), neighbouring contacts 60
# degrees apart on a disk nearly share their material, and the disk reader (granforce.dem.disks)
# refuses a file with such overlaps as more likely wrong than compressed. The paper's states
# reach 0.042 D at its load (all 15,000 published patterns), a margin of 3.6 in overlap.
OVERLAP_BOUND = 0.15
_OVERLAP_CHUNK = 1 << 19   # (state, pair) entries a pass of overlap_max: each temporary stays at 4 MB


@dataclass(frozen=True)
class SolverSettings:
    method: str = "newton"
    tol: float = 1e-12          # max force residual / F_i
    max_steps: int = 2_000_000  # cap on FIRE / MD steps
    max_newton: int = 60
    probe: bool = True          # second opinion on the state, md decides (default method only)
    switch_tol: float = SWITCH_TOL   # FIRE -> Newton hand-over residual / F_i (default method)
    move_limit: float = MOVE_LIMIT   # largest Newton polish move (units of D) still trusted
    threads: int | None = None
    lanes: bool = True          # relax from the touching lattice in SIMD lanes (same bits, faster)

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"unknown solver method {self.method!r}; choose from {sorted(METHODS)}")


@dataclass(frozen=True, eq=False)
class SolveResult:
    """One row per genome. ``forces`` are each bottom particle's force on the bottom wall over
    F_i (``f_in``: the top-wall load plus the point loads' downward parts), left to right. A
    row that is not ``usable`` (not ``converged``, or converged past the contact law's range,
    ``past_law``) must not be used as a value."""

    genomes: np.ndarray       # (g, n) uint8
    q: np.ndarray             # (g, 2n+1) final state
    forces: np.ndarray        # (g, n_bottom)
    alt_forces: np.ndarray    # (g, n_bottom) the other stable state where one was found, else NaN
    status: np.ndarray        # (g,) int, see granforce.dem.status
    residual: np.ndarray      # (g,) max |force| / F_i
    iterations: np.ndarray    # (g,) force evaluations and Newton iterations
    stable: np.ndarray        # (g,) Hessian positive definite
    multistable: np.ndarray   # (g,) a second stable state was found
    doubt: np.ndarray         # (g,) another stationary state was seen, so md decided
    decided_by_md: np.ndarray # (g,) md picked a different state than FIRE
    rearranged: np.ndarray    # (g,) the contact network is no longer the lattice's (granforce.dem.geometry.rearranged)
    load: float               # the top wall's load
    f_in: float | None = None  # F_i, the scale of forces and residual (None: ``load``, no point loads)
    # (g,) the state's largest disk-disk or disk-wall overlap, units of D (NaN where the state is
    # not finite); None where a result was put together without it (fill it with overlap_max)
    overlap_max: np.ndarray | None = None

    def __post_init__(self):
        if self.f_in is None:
            object.__setattr__(self, "f_in", float(self.load))

    @property
    def converged(self) -> np.ndarray:
        return self.status == CONVERGED

    @property
    def past_law(self) -> np.ndarray:
        """(g,) the largest overlap is past the contact law's range (OVERLAP_BOUND): the state
        solves the model, but the model is no longer Hertz's physics there."""
        if self.overlap_max is None:
            raise ValueError("this SolveResult has no overlap_max; fill it with granforce.dem.solve.overlap_max")
        return self.overlap_max > OVERLAP_BOUND

    @property
    def usable(self) -> np.ndarray:
        """(g,) a value: converged, and within the contact law's range."""
        return self.converged & ~self.past_law

    def reason(self, row: int) -> str:
        return REASONS.get(int(self.status[row]), f"status {int(self.status[row])}")

    def unusable_reason(self, row: int) -> str | None:
        """Why row ``row`` is no value (the solver's reason, or the overlap), None where it is one."""
        if not self.converged[row]:
            return self.reason(row)
        if self.past_law[row]:
            return past_law_reason(float(self.overlap_max[row]))
        return None

    def __len__(self) -> int:
        return self.genomes.shape[0]


def as_genome_matrix(genomes, n: int) -> np.ndarray:
    if isinstance(genomes, str):
        genomes = [genomes]
    if isinstance(genomes, np.ndarray) and genomes.ndim == 2:
        g = genomes.astype(np.uint8)
        if g.shape[1] != n:
            raise ValueError(f"genomes have {g.shape[1]} columns, the scene has {n} particles")
        return g
    if isinstance(genomes, np.ndarray) and genomes.ndim == 1 and genomes.dtype != object:
        return parse_genome(genomes, n)[None, :]
    return np.stack([parse_genome(x, n) for x in genomes]) if len(genomes) else np.zeros((0, n), np.uint8)


# the paper's scene: up to this many disks the Newton polish is trusted within move_limit itself
TRUSTED_AT = 23


def trusted_move(move_limit: float, n: int) -> float:
    """The largest Newton polish move still trusted at n disks. The hand-over (FIRE to
    switch_tol F_i) stops farther from equilibrium in a larger, softer packing: its polish moved
    0.002, 0.008, 0.055 and 0.22 D at 23, 105, 410 and 1,007 disks (random patterns, rows L, L-1,
    ..., load 0.002 L; 2026-12-23), about N^1.5. A fixed 0.05 D refused every polish from about
    410 disks on, and each such solve fell back to FIRE and was flagged doubt though md agreed
    (benchmarks/scale.py). Scaled as N^1.5 the limit keeps its 25x margin at every size; at 23
    disks and below it is move_limit, to the bit."""
    return float(move_limit) * max(1.0, n / TRUSTED_AT) ** 1.5


def past_law_reason(overlap: float) -> str:
    return (f"the largest overlap, {overlap:.3g} D, is past the Hertz law's range ({OVERLAP_BOUND:g} D; "
            "docs/solver.md): the load crushes the disks")


def overlap_max(scene: Scene, q) -> np.ndarray:
    """(g,) each state's largest overlap, units of D: of two active disks, or of an active disk
    and a wall (left, right, floor, the top wall at q[2n]); NaN where a state is not finite."""
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    n = scene.n
    r = scene.radius
    idx = np.flatnonzero(scene.active)
    out = np.full(q.shape[0], -np.inf)
    if idx.size == 0:
        return out
    ra = r[idx]
    if n <= CELL_LIST_FROM:
        # states as columns: each (pair, state) array is filled a row at a time, and the squared
        # distance and its root are taken in place (a third of np.hypot's time)
        i, j = np.triu_indices(idx.size, 1)
        reach = (ra[i] + ra[j])[:, None]
        chunk = max(1, _OVERLAP_CHUNK // max(1, i.size))
        for lo in range(0, q.shape[0], chunk):
            qt = np.ascontiguousarray(q[lo:lo + chunk].T)
            x, y, top = qt[2 * idx], qt[2 * idx + 1], qt[2 * n]
            rc = ra[:, None]
            best = np.maximum(np.maximum(rc - x, x + rc - scene.width), np.maximum(rc - y, y + rc - top)).max(axis=0)
            if i.size:
                dx = x[j] - x[i]
                dy = y[j] - y[i]
                dx *= dx
                dy *= dy
                dx += dy
                np.sqrt(dx, out=dx)
                np.subtract(reach, dx, out=dx)
                best = np.maximum(best, dx.max(axis=0))
            out[lo:lo + chunk] = best
    else:
        # a k-d tree a state, as the large packings' other reports (an N x N array would not fit)
        for g, state in enumerate(q):
            x, y, top = state[0:2 * n:2], state[1:2 * n:2], state[2 * n]
            if not np.all(np.isfinite(state)):
                continue
            walls = np.maximum(np.maximum(ra - x[idx], x[idx] + ra - scene.width),
                               np.maximum(ra - y[idx], y[idx] + ra - top))
            best = float(walls.max())
            pairs = overlapping_pairs(x, y, r, idx)
            if pairs.size:
                a, b = pairs[:, 0], pairs[:, 1]
                best = max(best, float((r[a] + r[b] - np.hypot(x[b] - x[a], y[b] - y[a])).max()))
            out[g] = best
    out[~np.all(np.isfinite(q), axis=1)] = np.nan
    return out


def overlap_floor(scene: Scene, k_top: float) -> float:
    """The smallest largest overlap (units of D) that any equilibrium of ``scene`` can have: the
    top wall's load, and the floor's (F_i), is carried by at most one contact a disk, each at
    most k_top sqrt(R_max) d^1.5 (a wall contact of the stiffest, largest disk)."""
    carried = max(float(scene.load), float(scene.f_in))
    count = int(np.count_nonzero(scene.active))
    if count == 0 or not carried > 0.0:
        return 0.0
    return (carried / (count * k_top * float(np.sqrt(scene.radius[scene.active].max())))) ** (2.0 / 3.0)


def refuse_crushing_load(scene: Scene, kmat=None) -> None:
    """A UserError where the load alone puts every equilibrium past the contact law's range,
    whatever the pattern (the stiffest disk the scene allows, or of ``kmat``, everywhere)."""
    k_top = max(scene.k_ratio, 1.0) * (1.0 if scene.modulus is None else float(np.max(scene.modulus)))
    if kmat is not None and np.size(kmat):
        k_top = max(k_top, float(np.max(kmat)))
    floor = overlap_floor(scene, k_top)
    if floor > OVERLAP_BOUND:
        count = int(np.count_nonzero(scene.active))
        raise UserError(
            f"load {max(scene.load, scene.f_in):g} (k_soft D^2): shared by {count} disk{'s' if count > 1 else ''} "
            f"at the stiffest modulus, one contact each with the wall, it overlaps them by at least {floor:.3g} D "
            f"in any equilibrium, past the Hertz law's range ({OVERLAP_BOUND:g} D; docs/solver.md); "
            "the paper's load is 0.01")


def solve(scene: Scene, genomes, settings: SolverSettings | None = None) -> SolveResult:
    """Static force network of each genome (a string, a list of strings or a (g, n) array). A
    composed scene (granforce.dem.composed) is solved by its own solver, with its settings
    (granforce.dem.composed.batch.ComposedSettings)."""
    g = as_genome_matrix(genomes, scene.n)
    if not isinstance(scene, Scene):
        from granforce.dem.composed.batch import solve_patterns

        return solve_patterns(scene, g, settings)
    return solve_stiffness(scene, scene.stiffness(g), settings, g)


def solve_stiffness(scene: Scene, kmat, settings: SolverSettings | None = None, genomes=None) -> SolveResult:
    """The same for any positive per-particle moduli ``kmat`` (g, n), in units of k_soft: a
    relaxed design, or a finite-difference step of one (granforce.dem.static.adjoint). ``genomes``
    default: k > 1."""
    settings = settings or SolverSettings()
    kmat = np.ascontiguousarray(np.atleast_2d(kmat), dtype=np.float64)
    if kmat.shape[1] != scene.n:
        raise ValueError(f"stiffness has {kmat.shape[1]} columns, the scene has {scene.n} particles")
    if kmat.size and not np.all(kmat > 0):
        raise ValueError("particle moduli must be positive")
    # md's time step is set by the stiffest particle (a pattern's is k_ratio: the same bits)
    k_top = max(scene.k_ratio, float(kmat.max())) if kmat.size else scene.k_ratio
    refuse_crushing_load(scene, kmat)
    g = (kmat > 1.0).astype(np.uint8) if genomes is None else genomes
    if settings.threads:
        numba.set_num_threads(min(settings.threads, numba.config.NUMBA_NUM_THREADS))
    rows = g.shape[0]
    q = np.zeros((rows, scene.n_dof))
    forces = np.zeros((rows, scene.n_bottom))
    alt = np.zeros((rows, scene.n_bottom))
    info = np.zeros((rows, N_INFO))
    if rows and settings.method == "newton" and scene.n >= LARGE_FROM:
        note_if_compiling()
        dt = md_timestep(k_top)

        def one(r):
            q[r], forces[r], alt[r], info[r] = solve_large(scene, kmat[r], settings, dt)

        # a genome a thread: md, where it decides, releases the GIL (the glue of the sparse
        # Newton does not, but it is the small part of a solve md decides), and the genomes are
        # independent, so every thread count gives the same bits
        threads = min(rows, numba.get_num_threads())
        if threads <= 1:
            for r in range(rows):
                one(r)
        else:
            for _ in thread_pool(threads).map(one, range(rows)):
                pass
    elif rows:
        note_if_compiling()
        solve_batch(
            METHODS[settings.method],
            (scene.q0, scene.mass, kmat, scene.radius, scene.active, scene.width, scene.fext, scene.f_in,
             scene.bottom.astype(np.int64)),
            (settings.tol, settings.max_steps, settings.max_newton, settings.probe, md_timestep(k_top),
             settings.switch_tol, trusted_move(settings.move_limit, scene.n)),
            settings.lanes, numba.get_num_threads(), (q, forces, alt, info),
        )
    rearranged = is_rearranged(scene, q)
    return SolveResult(
        genomes=g, q=q, forces=forces, alt_forces=alt,
        status=info[:, I_STATUS].astype(np.int64), residual=info[:, I_RESID],
        iterations=info[:, I_ITERS].astype(np.int64), stable=info[:, I_STABLE] > 0,
        multistable=info[:, I_MULTI] > 0, doubt=info[:, I_DOUBT] > 0, decided_by_md=info[:, I_BYMD] > 0,
        rearranged=rearranged, load=scene.load, f_in=scene.f_in, overlap_max=overlap_max(scene, q),
    )
