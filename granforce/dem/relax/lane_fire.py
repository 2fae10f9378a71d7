"""FIRE from the touching lattice for a batch of genomes, several at once in SIMD lanes.

Each lane runs ``fire_relax`` for one genome, step for step and bit for bit (the same
arithmetic in the same order, on the list the one-genome solver starts with). When a lane's
genome is done the lane takes the next one, so lanes do not wait for the slowest genome of a
group. Where fire_relax would rebuild its candidate list, the lane rebuilds it too and goes
on if the list is the shared one. A genome whose relaxation leaves the common path (its list
would change, a disk or the top wall moves out of the wall candidates' reach, a step cap, a
blow-up) is handed back as LANE_FALLBACK, and the one-genome solver then does all of it
again: a result never depends on which lane or batch a genome ran in.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.geometry.contacts import SKIN, build_pairs, move_limit2
from granforce.dem.relax.fire import (
    ST_ALPHA, ST_DT, ST_DTMAX, ST_DTMIN, ST_NNEG, ST_NPOS, ST_STEP, ALPHA0, F_ALPHA, F_DEC, F_INC, N_DELAY, N_NEG_MAX, fire_state,
)
from granforce.dem.forces import forces_energy, pair_constants
from granforce.dem.jit import kernel
from granforce.dem.relax.lanes import WALL_REACH, forces_lanes, shared_lists
from granforce.dem.status import CONVERGED

LANE_FALLBACK = -1   # status: this genome is for the one-genome solver
FIRE_LANES = 32      # the force kernel reaches its vector speed from about 32 lanes
# Fewer genomes than this are handed back: lanes that run out of genomes idle until the others
# are done, and a lane computes every candidate pair, open or not, where the one-genome kernel
# skips the open ones. (The lane counts stay compile-time constants: the loops over the lanes
# in this module vectorise markedly better with a fixed trip count.)
MIN_BATCH = 64


@kernel
def same_pairs(pairs, npairs, other, count):
    if count != npairs:
        return False
    for c in range(npairs):
        if pairs[c, 0] != other[c, 0] or pairs[c, 1] != other[c, 1]:
            return False
    return True


@kernel
def _record(g, lane, q, v, ref, st, steps, res, q_out, v_out, ref_out, st_out, status_out, steps_out, res_out):
    """Genome g, done in the lane: its state is fire_relax's."""
    for a in range(q.shape[0]):
        q_out[g, a] = q[a, lane]
        v_out[g, a] = v[a, lane]
        ref_out[g, a] = ref[a, lane]
    for s in range(st.shape[0]):
        st_out[g, s] = st[s, lane]
    status_out[g] = CONVERGED
    steps_out[g] = steps
    res_out[g] = res


@kernel
def _load_lane(lane, g, q0, kmat, radius, active, pairs, npairs, width, fext, f_in, dt0, q, ref, v, k, cpair, st, f,
               cpair_one, f_one):
    """Put genome g in the lane at the touching lattice; return its starting residual."""
    m = q0.size
    n = radius.size
    for a in range(m):
        q[a, lane] = q0[a]
        ref[a, lane] = q0[a]
        v[a, lane] = 0.0
    for i in range(n):
        k[i, lane] = kmat[g, i]
    pair_constants(kmat[g], radius, pairs, npairs, cpair_one)
    for c in range(npairs):
        cpair[c, lane] = cpair_one[c]
    st0 = fire_state(dt0, f_in)
    for s in range(st0.size):
        st[s, lane] = st0[s]
    forces_energy(q0, kmat[g], radius, active, pairs, cpair_one, npairs, width, fext, f_one)
    res = 0.0
    for a in range(m):
        f[a, lane] = f_one[a]
        res = max(res, abs(f_one[a]))
    return res


@kernel
def fire_lanes(q0, mass, kmat, radius, active, width, fext, f_in, dt0, tol_abs, max_steps, q_out, v_out, ref_out,
               st_out, status_out, steps_out, res_out):
    """``fire_relax`` from q0 with a fresh list for every row of kmat (genomes' stiffnesses),
    to ``tol_abs``. Fills the outputs of each row (``ref_out``: where its list was last built);
    status LANE_FALLBACK where the one-genome solver must do the work."""
    n_gen = kmat.shape[0]
    m = q0.size
    n = radius.size
    W = FIRE_LANES
    pairs, npairs, walls, nwalls = shared_lists(q0, radius, active, width)
    cap = pairs.shape[0]
    limit2 = move_limit2(radius, SKIN)
    wall_limit2 = (0.5 * WALL_REACH) ** 2
    pairs_new = np.zeros((cap, 2), dtype=np.int64)
    ref_new = np.zeros(m)
    for g in range(n_gen):
        status_out[g] = LANE_FALLBACK
    if npairs < 0 or n_gen < MIN_BATCH:
        return
    inv_mass = np.empty(m)
    for a in range(m):
        inv_mass[a] = 1.0 / mass[a]
    q = np.zeros((m, W))
    ref = np.zeros((m, W))
    v = np.zeros((m, W))
    far = np.zeros(W, dtype=np.bool_)
    f = np.zeros((m, W))
    k = np.ones((n, W))
    cpair = np.zeros((max(npairs, 1), W))
    st = np.zeros((7, W))
    cpair_one = np.zeros(cap)
    f_one = np.zeros(m)
    genome = np.full(W, -1, dtype=np.int64)
    steps = np.zeros(W, dtype=np.int64)
    p = np.zeros(W)
    dt = np.zeros(W)
    reset = np.zeros(W, dtype=np.bool_)
    keep = np.ones(W)
    mix = np.zeros(W)
    has_force = np.zeros(W, dtype=np.bool_)
    vx = np.zeros(W)
    vy = np.zeros(W)
    fx2 = np.zeros(W)
    fy2 = np.zeros(W)
    rx = np.zeros(W)
    ry = np.zeros(W)
    px = np.zeros(W)
    py = np.zeros(W)
    moved = np.zeros(W, dtype=np.bool_)
    # idle lanes sit at the touching lattice with a zero step, so they compute finite nothing
    for lane in range(W):
        for a in range(m):
            q[a, lane] = q0[a]
    w = m - 1
    following = 0
    while True:
        for lane in range(W):
            while genome[lane] < 0 and following < n_gen:
                g = following
                following += 1
                res0 = _load_lane(lane, g, q0, kmat, radius, active, pairs, npairs, width, fext, f_in, dt0, q, ref, v,
                                  k, cpair, st, f, cpair_one, f_one)
                if res0 < tol_abs:
                    _record(g, lane, q, v, ref, st, np.int64(0), res0, q_out, v_out, ref_out, st_out, status_out,
                            steps_out, res_out)   # np.int64: a constant would compile a version of its own
                else:
                    genome[lane] = g
                    steps[lane] = 0
                    p[lane] = 0.0
        if np.all(genome < 0):
            return
        for lane in range(W):
            if genome[lane] < 0:
                dt[lane] = 0.0
                reset[lane] = False
                continue
            d = st[ST_DT, lane]
            reset[lane] = False
            if p[lane] > 0.0:
                st[ST_NPOS, lane] += 1.0
                st[ST_NNEG, lane] = 0.0
                if st[ST_NPOS, lane] > N_DELAY:
                    d = min(d * F_INC, st[ST_DTMAX, lane])
                    st[ST_ALPHA, lane] *= F_ALPHA
            else:
                st[ST_NPOS, lane] = 0.0
                st[ST_NNEG, lane] += 1.0
                if st[ST_STEP, lane] >= N_DELAY:
                    if d * F_DEC >= st[ST_DTMIN, lane]:
                        d *= F_DEC
                    st[ST_ALPHA, lane] = ALPHA0
                reset[lane] = True
            st[ST_DT, lane] = d
            dt[lane] = d
        for a in range(m):
            for lane in range(W):
                if reset[lane]:
                    q[a, lane] -= 0.5 * dt[lane] * v[a, lane]
                    v[a, lane] = 0.0
        for lane in range(W):
            vx[lane] = 0.0
            vy[lane] = 0.0
            fx2[lane] = 0.0
            fy2[lane] = 0.0
        for i in range(n):
            a = 2 * i
            for lane in range(W):
                va = v[a, lane] + dt[lane] * f[a, lane] * inv_mass[a]
                vb = v[a + 1, lane] + dt[lane] * f[a + 1, lane] * inv_mass[a + 1]
                v[a, lane] = va
                v[a + 1, lane] = vb
                vx[lane] += va * va
                vy[lane] += vb * vb
                fx2[lane] += f[a, lane] * f[a, lane]
                fy2[lane] += f[a + 1, lane] * f[a + 1, lane]
        for lane in range(W):
            v[w, lane] += dt[lane] * f[w, lane] * inv_mass[w]
            vn = vx[lane] + vy[lane] + v[w, lane] * v[w, lane]
            fn = fx2[lane] + fy2[lane] + f[w, lane] * f[w, lane]
            alpha = st[ST_ALPHA, lane]
            has_force[lane] = fn > 0.0 and genome[lane] >= 0
            mix[lane] = alpha * np.sqrt(vn / fn) if has_force[lane] else 0.0
            keep[lane] = 1.0 - alpha
            if genome[lane] >= 0:
                st[ST_STEP, lane] += 1.0
        for a in range(m):
            for lane in range(W):
                if has_force[lane]:
                    v[a, lane] = keep[lane] * v[a, lane] + mix[lane] * f[a, lane]
                q[a, lane] += dt[lane] * v[a, lane]
        forces_lanes(q, k, radius, pairs, cpair, npairs, walls, nwalls, width, fext, f)
        for lane in range(W):
            rx[lane] = 0.0
            ry[lane] = 0.0
            px[lane] = 0.0
            py[lane] = 0.0
            moved[lane] = False
            far[lane] = (q[w, lane] - q0[w]) ** 2 > wall_limit2
        for i in range(n):
            a = 2 * i
            for lane in range(W):
                fa = f[a, lane]
                fb = f[a + 1, lane]
                rx[lane] = max(rx[lane], abs(fa))
                ry[lane] = max(ry[lane], abs(fb))
                px[lane] += fa * v[a, lane]
                py[lane] += fb * v[a + 1, lane]
                dx = q[a, lane] - ref[a, lane]
                dy = q[a + 1, lane] - ref[a + 1, lane]
                moved[lane] = moved[lane] or dx * dx + dy * dy > limit2
                dx = q[a, lane] - q0[a]
                dy = q[a + 1, lane] - q0[a + 1]
                far[lane] = far[lane] or dx * dx + dy * dy > wall_limit2
        for lane in range(W):
            g = genome[lane]
            if g < 0:
                continue
            steps[lane] += 1
            res = max(rx[lane], ry[lane], abs(f[w, lane]))
            p[lane] = px[lane] + py[lane] + f[w, lane] * v[w, lane]
            # beyond the wall list's reach, or off the path fire_relax takes without a new list
            failed = far[lane] or (not np.isfinite(res)) or st[ST_NNEG, lane] > N_NEG_MAX or (
                res >= tol_abs and steps[lane] >= max_steps)
            if not failed and res >= tol_abs and moved[lane]:
                # fire_relax builds a new list here; the lane goes on where that list is the
                # shared one, and restarts the power sum as _fire_steps does
                count = build_pairs(q[:, lane].copy(), radius, active, SKIN, pairs_new, ref_new)
                failed = not same_pairs(pairs, npairs, pairs_new, count)
                if not failed:
                    pw = 0.0
                    for a in range(m):
                        ref[a, lane] = ref_new[a]
                        pw += f[a, lane] * v[a, lane]
                    p[lane] = pw
            if res < tol_abs and not failed:
                _record(g, lane, q, v, ref, st, steps[lane], res, q_out, v_out, ref_out, st_out, status_out, steps_out,
                        res_out)
            elif not failed:
                continue
            genome[lane] = -1
            for a in range(m):
                q[a, lane] = q0[a]
                v[a, lane] = 0.0
                f[a, lane] = 0.0
