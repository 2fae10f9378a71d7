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
from granforce.dem.geometry.rearranged import rearranged as is_rearranged
from granforce.dem.scene import Scene
from granforce.dem.status import CONVERGED, REASONS
from granforce.dem.compile_note import note_if_compiling
from granforce.genome import parse_genome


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
    row whose ``converged`` is False must not be used as a value."""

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

    def __post_init__(self):
        if self.f_in is None:
            object.__setattr__(self, "f_in", float(self.load))

    @property
    def converged(self) -> np.ndarray:
        return self.status == CONVERGED

    def reason(self, row: int) -> str:
        return REASONS.get(int(self.status[row]), f"status {int(self.status[row])}")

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


def solve(scene: Scene, genomes, settings: SolverSettings | None = None) -> SolveResult:
    """Static force network of each genome (a string, a list of strings or a (g, n) array)."""
    g = as_genome_matrix(genomes, scene.n)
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
        rearranged=rearranged, load=scene.load, f_in=scene.f_in,
    )
