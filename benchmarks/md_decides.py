"""md deciding, against md run to the end, on every pattern where the default let md decide.
Usage: python benchmarks/md_decides.py [runs/enumerate.h5] (made by `make enumerate`).

Both start from the touching lattice on all cores; md_decides hands md's late creep to
implicit steps (granforce.dem.protocol). Prints the wall times, the largest force difference
and how many patterns end in another state (a difference above the solver's 1e-6)."""
import json
import sys
import time

import h5py
import numba
import numpy as np
from numba import njit, prange

import granforce
from granforce.dem.forces import bottom_forces
from granforce.dem.md import md_timestep
from granforce.dem.protocol import md_decides


@njit(parallel=True, cache=True)
def _md_decides_batch(q0, mass, kmat, radius, active, width, load, bottom, dt, md_tol, forces, steps):
    cap = 12 * radius.size + 16
    for g in prange(kmat.shape[0]):
        q = q0.copy()
        status, used, res, npairs = md_decides(q, mass, kmat[g], radius, active, width, load, dt, md_tol, 2_000_000,
                                               np.zeros((cap, 2), np.int64), np.zeros(cap), np.zeros(q.size),
                                               np.zeros(q.size))
        bottom_forces(q, kmat[g], radius, active, bottom, forces[g])
        steps[g] = used if status == 0 else -1


path = sys.argv[1] if len(sys.argv) > 1 else "runs/enumerate.h5"
with h5py.File(path) as fh:
    index = np.flatnonzero(fh["flagged"][:])
genomes = ((index[:, None] >> np.arange(23)) & 1).astype(np.uint8)
scene = granforce.paper_scene()
kmat = np.ascontiguousarray(scene.stiffness(genomes), dtype=np.float64)
tol = 1e-12 * scene.load
forces = np.zeros((len(genomes), scene.n_bottom))
steps = np.zeros(len(genomes), np.int64)
args = (scene.q0, scene.mass, kmat, scene.radius, scene.active, scene.width, scene.load,
        scene.bottom.astype(np.int64), md_timestep(scene.k_ratio), tol)
_md_decides_batch(*args[:2], kmat[:2], *args[3:], forces[:2], steps[:2])
t = time.perf_counter()
_md_decides_batch(*args, forces, steps)
wall_creep = time.perf_counter() - t
t = time.perf_counter()
full = granforce.solve(scene, genomes, granforce.SolverSettings(method="md", tol=1e-12))
wall_full = time.perf_counter() - t
diff = np.abs(forces / scene.load - full.forces).max(axis=1)
print(json.dumps({
    "patterns": len(genomes), "threads": numba.get_num_threads(),
    "md_decides_s": wall_creep, "md_to_the_end_s": wall_full, "speedup": wall_full / wall_creep,
    "md_decides_unconverged": int(np.sum(steps < 0)), "md_unconverged": int(np.sum(~full.converged)),
    "median_steps": {"md_decides": float(np.median(steps[steps >= 0])), "md": float(np.median(full.iterations))},
    "max_force_difference": float(diff.max()), "other_state": int(np.sum(diff > 1e-6)),
}))
