"""The unit-drag gradient flow from the touching lattice for a batch of genomes, in SIMD lanes.

The second opinion's flow start (``_flow_start`` in granforce.dem.relax.protocol) for many genomes
at once, each lane bit for bit the one-genome flow, a lane taking the next genome as soon as
its own is done (see granforce.dem.relax.lane_fire, which this mirrors). Genomes that leave the
common path come back as LANE_FALLBACK for the one-genome solver.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.geometry.contacts import SKIN, band_width, build_pairs, move_limit2
from granforce.dem.relax.flow import MAX_FLOW_STEPS
from granforce.dem.forces import pair_constants
from granforce.dem.jit import kernel
from granforce.dem.relax.lane_fire import LANE_FALLBACK, MIN_BATCH, same_pairs
from granforce.dem.relax.lanes import WALL_REACH, cholesky_lanes, forces_stiffness_lanes, shared_lists, solve_lanes
from granforce.dem.status import CONVERGED

FLOW_LANES = 16   # the band of 16 lanes still fits the first-level cache


@kernel
def _release(lane, genome, q, h, q0):
    """Free the lane: back to the touching lattice with a unit step, finite while idle."""
    genome[lane] = -1
    for a in range(q0.size):
        q[a, lane] = q0[a]
    h[lane] = 1.0


@kernel
def flow_lanes(q0, kmat, radius, active, width, fext, tol_abs, first_step, growth, q_out, status_out, steps_out):
    """``_flow_start`` (unit drag) from q0 for every row of kmat, to ``tol_abs``."""
    n_gen = kmat.shape[0]
    m = q0.size
    n = radius.size
    W = FLOW_LANES
    pairs, npairs, walls, nwalls = shared_lists(q0, radius, active, width)
    cap = pairs.shape[0]
    for g in range(n_gen):
        status_out[g] = LANE_FALLBACK
    if npairs < 0 or n_gen < MIN_BATCH:
        return
    nb = band_width(pairs, npairs, q0, radius, active)
    limit2 = move_limit2(radius, SKIN)
    wall_limit2 = (0.5 * WALL_REACH) ** 2
    pairs_new = np.zeros((cap, 2), dtype=np.int64)
    ref_new = np.zeros(m)
    q = np.zeros((m, W))
    ref = np.zeros((m, W))
    f = np.zeros((m, W))
    dq = np.zeros((m, W))
    band = np.zeros((m, nb, W))
    work = np.zeros((m, nb, W))
    k = np.ones((n, W))
    cpair = np.zeros((max(npairs, 1), W))
    energy = np.zeros(W)
    need = np.zeros(W, dtype=np.int64)
    no_shift = np.zeros(W)
    failed = np.zeros(W, dtype=np.bool_)
    cpair_one = np.zeros(cap)
    genome = np.full(W, -1, dtype=np.int64)
    h = np.ones(W)
    in_call = np.zeros(W, dtype=np.int64)  # steps of the current gradient_flow call
    total = np.zeros(W, dtype=np.int64)
    for lane in range(W):
        for a in range(m):
            q[a, lane] = q0[a]
            ref[a, lane] = q0[a]
    following = 0
    busy = 0
    while True:
        for lane in range(W):
            if genome[lane] < 0 and following < n_gen:
                g = following
                following += 1
                genome[lane] = g
                for a in range(m):
                    q[a, lane] = q0[a]
                    ref[a, lane] = q0[a]
                for i in range(n):
                    k[i, lane] = kmat[g, i]
                pair_constants(kmat[g], radius, pairs, npairs, cpair_one)
                for c in range(npairs):
                    cpair[c, lane] = cpair_one[c]
                h[lane] = first_step
                in_call[lane] = 0
                total[lane] = 0
                busy += 1
        if busy == 0:
            return
        forces_stiffness_lanes(q, k, radius, pairs, cpair, npairs, walls, nwalls, width, fext, f, band, energy, need)
        for lane in range(W):
            g = genome[lane]
            if g < 0:
                continue
            res = 0.0
            for a in range(m):
                res = max(res, abs(f[a, lane]))
            done = False
            if in_call[lane] >= MAX_FLOW_STEPS or not np.isfinite(res) or need[lane] > 0:
                done = True  # the one-genome flow reports this genome
            elif res < tol_abs:
                for a in range(m):
                    q_out[g, a] = q[a, lane]
                status_out[g] = CONVERGED
                steps_out[g] = total[lane] + in_call[lane]
                done = True
            if done:
                _release(lane, genome, q, h, q0)
                busy -= 1
        for a in range(m):
            for t in range(nb):
                for lane in range(W):
                    work[a, t, lane] = band[a, t, lane]
            for lane in range(W):
                work[a, 0, lane] += 1.0 / h[lane]
        cholesky_lanes(work, no_shift, no_shift, failed)
        for a in range(m):
            for lane in range(W):
                dq[a, lane] = f[a, lane]
        solve_lanes(work, dq)
        for a in range(m):
            for lane in range(W):
                if genome[lane] >= 0 and not failed[lane]:
                    q[a, lane] += dq[a, lane]
        for lane in range(W):
            g = genome[lane]
            if g < 0:
                continue
            in_call[lane] += 1
            if failed[lane]:
                h[lane] *= 0.25  # negative curvature stronger than B/h: a shorter step
                continue
            h[lane] *= growth
            moved = False
            far = (q[m - 1, lane] - q0[m - 1]) ** 2 > wall_limit2
            for i in range(n):
                dx = q[2 * i, lane] - ref[2 * i, lane]
                dy = q[2 * i + 1, lane] - ref[2 * i + 1, lane]
                moved = moved or dx * dx + dy * dy > limit2
                dx = q[2 * i, lane] - q0[2 * i]
                dy = q[2 * i + 1, lane] - q0[2 * i + 1]
                far = far or dx * dx + dy * dy > wall_limit2
            ok = not far
            if ok and moved:
                # _flow builds a new list and band here and starts gradient_flow again
                qa = q[:, lane].copy()
                count = build_pairs(qa, radius, active, SKIN, pairs_new, ref_new)
                ok = same_pairs(pairs, npairs, pairs_new, count) and band_width(pairs_new, count, qa, radius,
                                                                                  active) == nb
                if ok:
                    for a in range(m):
                        ref[a, lane] = ref_new[a]
                    total[lane] += in_call[lane]
                    in_call[lane] = 0
                    h[lane] = first_step
            if not ok:
                _release(lane, genome, q, h, q0)
                busy -= 1
