"""Speed against error: each relaxer over a ladder of tolerances, timed on one core, with
its error measured against the paper's protocol (md from the touching lattice to a
1e-12 F_i residual, as tight as its round-off allows)."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from granforce.dem.scene import Scene, lattice_scene
from granforce.dem.solve import SolverSettings, solve

LADDER = {
    "newton": (1e-6, 1e-8, 1e-10, 1e-12),
    "fire": (1e-4, 1e-6, 1e-8, 1e-10, 1e-12),
    "md": (1e-6, 1e-8, 1e-10),
    "static": (1e-12,),
    "flow": (1e-12,),
}
REFERENCE_TOL = 1e-12  # md stalls near 6e-13 F_i (its round-off floor)
CHUNK = 256  # genomes per timed solve: the lanes (granforce.dem.relax.lane_fire) need a full batch


@dataclass
class BenchRow:
    method: str
    tol: float
    median_us: float
    p95_us: float
    max_error: float
    median_error: float
    n_converged: int
    n_multistable: int
    n: int
    chunks: int = 1      # timed chunks of CHUNK solves: the median and p95 are over these


@dataclass
class BenchReport:
    rows: list[BenchRow]
    n: int
    seed: int
    reference: str
    scaling: list[dict] = field(default_factory=list)


def _set_one_thread():
    import numba

    numba.set_num_threads(1)


def _timed(scene: Scene, genomes: np.ndarray, settings: SolverSettings):
    """Solve in chunks, timing each: per-solve microseconds per chunk, on one core."""
    solve(scene, genomes[:2], settings)  # compile / warm up outside the clock
    per_solve = []
    parts = []
    for start in range(0, len(genomes), CHUNK):
        chunk = genomes[start:start + CHUNK]
        t = time.perf_counter()
        parts.append(solve(scene, chunk, settings))
        per_solve.append((time.perf_counter() - t) / len(chunk) * 1e6)
    forces = np.concatenate([p.forces for p in parts])
    conv = np.concatenate([p.converged for p in parts])
    multi = np.concatenate([p.multistable | p.doubt for p in parts])
    return np.array(per_solve), forces, conv, multi


def run_bench(scene: Scene, n: int = 2000, seed: int = 0, ladder=None, progress=None, scaling: bool = True) -> BenchReport:
    _set_one_thread()
    ladder = ladder or LADDER
    genomes = np.random.default_rng(seed).integers(0, 2, (n, scene.n)).astype(np.uint8)
    ref = solve(scene, genomes, SolverSettings(method="md", tol=REFERENCE_TOL))
    flagged_ref = solve(scene, genomes)  # which patterns have another equilibrium
    exclude = flagged_ref.multistable | flagged_ref.doubt | ~ref.converged
    rows = []
    for method, tols in ladder.items():
        for tol in tols:
            if progress:
                progress(method, tol)
            us, forces, conv, multi = _timed(scene, genomes, SolverSettings(method=method, tol=tol))
            keep = conv & ~exclude & ~multi
            err = np.abs(forces[keep] - ref.forces[keep]).max(axis=1) if keep.any() else np.array([np.nan])
            rows.append(BenchRow(method, tol, float(np.median(us)), float(np.percentile(us, 95)), float(err.max()),
                                 float(np.median(err)), int(conv.sum()), int((multi | exclude).sum()), n, len(us)))
    report = BenchReport(rows, n, seed, f"md to {REFERENCE_TOL:g} F_i from the touching lattice")
    if scaling:
        for rows_spec in ((5, 4, 5, 4, 5), (12, 11) * 5, (32, 31) * 16):
            big = lattice_scene(rows=rows_spec, k_ratio=scene.k_ratio, load=scene.load)
            count = 40 if big.n < 200 else 4
            g = np.random.default_rng(seed).integers(0, 2, (count, big.n)).astype(np.uint8)
            solve(big, g[:1])
            t = time.perf_counter()
            r = solve(big, g, SolverSettings(probe=False))
            report.scaling.append({"n_particles": big.n, "us_per_solve": (time.perf_counter() - t) / count * 1e6,
                                   "converged": int(r.converged.sum()), "solves": count})
    return report
