"""md deciding, against md run to the end, on every pattern where the default let md decide.
Usage: python benchmarks/md_decides.py [runs/enumerate.h5] (made by `make enumerate`).

Both start from the touching lattice on all cores; md_decides hands md's late creep to
implicit steps (granforce.dem.relax.protocol). md runs to 20,000,000 steps (ten times the solver's
cap); where it is still creeping there, Newton finishes from md's last state. Prints the wall times,
the largest force difference and how many patterns end in another state (a difference above
the solver's 1e-6)."""
import json
import sys
import time

import h5py
import numba
import numpy as np
from numba import njit, prange

import granforce
from granforce.dem.forces import bottom_forces
from granforce.dem.relax.md import md_timestep
from granforce.dem.relax.protocol import _polish, md_decides


@njit(parallel=True, cache=True)
def _md_decides_batch(q0, mass, kmat, radius, active, width, fext, load, bottom, dt, md_tol, forces, steps):
    cap = 12 * radius.size + 16
    for g in prange(kmat.shape[0]):
        q = q0.copy()
        status, used, res, npairs = md_decides(q, mass, kmat[g], radius, active, width, fext, load, dt, md_tol,
                                               2_000_000,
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
args = (scene.q0, scene.mass, kmat, scene.radius, scene.active, scene.width, scene.fext, scene.f_in,
        scene.bottom.astype(np.int64), md_timestep(scene.k_ratio), tol)
_md_decides_batch(*args[:2], kmat[:2], *args[3:], forces[:2], steps[:2])
t = time.perf_counter()
_md_decides_batch(*args, forces, steps)
wall_creep = time.perf_counter() - t
t = time.perf_counter()
# ten times the solver's own step cap: a few creep for more than 2,000,000 steps
full = granforce.solve(scene, genomes, granforce.SolverSettings(method="md", tol=1e-12, max_steps=20_000_000))
wall_full = time.perf_counter() - t
diff = np.abs(forces / scene.load - full.forces).max(axis=1)
capped = ~full.converged
if capped.any():
    # md at its step cap is still creeping: Newton finishes from its last state, as the
    # default does, and that state is md's answer
    q_last = full.q[capped]
    cap = 12 * scene.n + 16
    for row, q in zip(np.flatnonzero(capped), q_last.copy()):
        _polish(q, kmat[row], scene.radius, scene.active, np.zeros((cap, 2), np.int64), np.zeros(cap), -1,
                np.zeros(q.size), scene.width, scene.fext, tol, 60)
        f = np.zeros(scene.n_bottom)
        bottom_forces(q, kmat[row], scene.radius, scene.active, scene.bottom.astype(np.int64), f)
        diff[row] = np.abs(forces[row] - f).max() / scene.load
print(json.dumps({
    "patterns": len(genomes), "threads": numba.get_num_threads(),
    "md_decides_s": wall_creep, "md_to_the_end_s": wall_full, "speedup": wall_full / wall_creep,
    "md_decides_unconverged": int(np.sum(steps < 0)), "md_at_step_cap": int(np.sum(capped)),
    "median_steps": {"md_decides": float(np.median(steps[steps >= 0])), "md": float(np.median(full.iterations))},
    "max_force_difference": float(diff.max()), "other_state": int(np.sum(diff > 1e-6)),
    "other_state_genomes": ["".join(map(str, genomes[i])) for i in np.flatnonzero(diff > 1e-6)],
}))
