"""A batch of genomes: the relaxations from the touching lattice in SIMD lanes, then
``solve_one`` for each genome, in parallel over chunks of the batch.

The lanes (granforce.dem.relax.lane_fire, granforce.dem.relax.lane_flow) run the first FIRE run and the
second opinion's gradient flow of every genome of a chunk; solve_one takes their results as
its own, and does the rest, and everything the lanes handed back, one genome at a time. The
results are the same bits with lanes on or off, and in any batch.
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache

import numpy as np

from granforce.dem.relax.flow import FIRST_STEP, GROWTH
from granforce.dem.jit import kernel, nogil_kernel
from granforce.dem.relax.lane_fire import LANE_FALLBACK, MIN_BATCH, fire_lanes
from granforce.dem.relax.lane_flow import flow_lanes
from granforce.dem.relax.protocol import METHOD_FIRE, METHOD_NEWTON, roundoff_floor, solve_one

# Genomes per chunk at most: enough that lanes rarely wait at the end of one. A smaller batch
# is split so that every thread gets a chunk (an AFPO generation is a hundred or two).
LANE_CHUNK = 256


def solve_batch(method, scene, settings, lanes, threads, out):
    """solve_one for every row of the scene's kmat, in chunks over ``threads`` threads.

    ``scene``: (q0, mass, kmat, radius, active, width, fext, f_in, bottom), a row of kmat a
    genome's moduli, ``fext`` the external force on every dof (the point loads, -load on the top
    wall), ``f_in`` F_i; ``settings`` and ``method``: solve_one's; ``lanes``: relax from the
    touching lattice in SIMD lanes first; ``out``: (q, forces, alt_forces, info), a row a genome."""
    q0, mass, kmat, *_ = scene
    rows = kmat.shape[0]
    chunk = max(1, min(LANE_CHUNK, (rows + threads - 1) // threads))
    bounds = [(lo, min(rows, lo + chunk)) for lo in range(0, rows, chunk)]
    if threads <= 1 or len(bounds) == 1:
        for lo, hi in bounds:
            solve_chunk(lo, hi, method, scene, settings, lanes, out)
        return
    for _ in thread_pool(threads).map(lambda b: solve_chunk(b[0], b[1], method, scene, settings, lanes, out), bounds):
        pass


@lru_cache(maxsize=1)
def thread_pool(threads: int) -> ThreadPoolExecutor:
    # one pool per process (per thread count), not one per batch: AFPO solves a batch a generation
    return ThreadPoolExecutor(threads, thread_name_prefix="granforce-solve")


# Chunks run in Python threads rather than in a numba prange loop: numba compiles a parallel
# loop over again as a gufunc, which took 68 s of a cold start's 171 s. The kernel releases the
# GIL, so the threads run side by side (and a Dask worker's event loop is not blocked).
@nogil_kernel
def solve_chunk(lo, hi, method, scene, settings, lanes, out):
    """solve_one for rows lo..hi of kmat, relaxed in SIMD lanes first where ``lanes``."""
    q0, mass, kmat, radius, active, width, fext, f_in, bottom = scene
    tol, max_steps, max_newton, probe, dt0, switch_tol, move_limit = settings
    q_out, forces_out, alt_out, info_out = out
    size_c = hi - lo
    m = q0.size
    fire_q = np.zeros((size_c, m))
    fire_v = np.zeros((size_c, m))
    fire_ref = np.zeros((size_c, m))
    fire_st = np.zeros((size_c, 7))
    fire_status = np.full(size_c, LANE_FALLBACK, dtype=np.int64)
    fire_steps = np.zeros(size_c, dtype=np.int64)
    fire_res = np.zeros(size_c)
    flow_q = np.zeros((size_c, m))
    flow_status = np.full(size_c, LANE_FALLBACK, dtype=np.int64)
    flow_steps = np.zeros(size_c, dtype=np.int64)
    # a chunk too small for lanes skips them altogether (lanes would hand every genome back)
    use_lanes = lanes and size_c >= MIN_BATCH
    if use_lanes and (method == METHOD_NEWTON or method == METHOD_FIRE):
        # the default's hand-over, whose tolerance the second opinion's flow shares, or FIRE
        # to the full tolerance
        tols = _tolerances(kmat, lo, hi, q0, radius, width, f_in, bottom.size, tol,
                           switch_tol if method == METHOD_NEWTON else 0.0)
        for rows_g, tol_g in _groups(tols, lo):
            kq = _rows_of(kmat, rows_g)
            size = rows_g.size
            out_q, out_v, out_ref = np.zeros((size, m)), np.zeros((size, m)), np.zeros((size, m))
            out_st = np.zeros((size, 7))
            out_status = np.zeros(size, dtype=np.int64)
            out_steps = np.zeros(size, dtype=np.int64)
            out_res = np.zeros(size)
            fire_lanes(q0, mass, kq, radius, active, width, fext, f_in, dt0, tol_g, max_steps, out_q, out_v,
                       out_ref, out_st, out_status, out_steps, out_res)
            for r in range(size):
                g = rows_g[r] - lo
                fire_q[g], fire_v[g], fire_ref[g], fire_st[g] = out_q[r], out_v[r], out_ref[r], out_st[r]
                fire_status[g], fire_steps[g], fire_res[g] = out_status[r], out_steps[r], out_res[r]
            if method == METHOD_NEWTON and probe:
                end_q = np.zeros((size, m))
                end_status = np.zeros(size, dtype=np.int64)
                end_steps = np.zeros(size, dtype=np.int64)
                flow_lanes(q0, kq, radius, active, width, fext, tol_g, FIRST_STEP, GROWTH, end_q, end_status,
                           end_steps)
                for r in range(size):
                    g = rows_g[r] - lo
                    flow_q[g], flow_status[g], flow_steps[g] = end_q[r], end_status[r], end_steps[r]
    for g in range(lo, hi):
        h = g - lo
        solve_one(method, (q0, mass, kmat[g], radius, active, width, fext, f_in, bottom), settings,
                  (fire_q[h], fire_v[h], fire_ref[h], fire_st[h], fire_status[h], fire_steps[h], fire_res[h]),
                  (flow_q[h], flow_status[h], flow_steps[h]), (q_out[g], forces_out[g], alt_out[g], info_out[g]))


@kernel
def _tolerances(kmat, lo, hi, q0, radius, width, f_in, n_bottom, tol, hand_over):
    """solve_one's tolerance for the first relaxation of rows lo..hi (it depends on the genome
    through the round-off floor): the full one, or the hand-over where ``hand_over`` > 0."""
    m = q0.size
    tols = np.empty(hi - lo)
    for g in range(lo, hi):
        tol_abs = max(tol * f_in, roundoff_floor(f_in, kmat[g], radius, n_bottom, width, q0[m - 1]))
        tols[g - lo] = max(tol_abs, hand_over * f_in)
    return tols


@kernel
def _groups(tols, lo):
    """The rows (offset by lo) that share a tolerance, group by group, each with its tolerance."""
    groups = []
    taken = np.zeros(tols.size, dtype=np.bool_)
    for start in range(tols.size):
        if taken[start]:
            continue
        members = []
        for r in range(start, tols.size):
            if not taken[r] and tols[r] == tols[start]:
                taken[r] = True
                members.append(lo + r)
        groups.append((np.array(members, dtype=np.int64), tols[start]))
    return groups


@kernel
def _rows_of(kmat, rows):
    out = np.empty((rows.size, kmat.shape[1]))
    for r in range(rows.size):
        out[r] = kmat[rows[r]]
    return out
