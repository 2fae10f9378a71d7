"""FIRE 2.0 (Guénolé et al., Comput. Mater. Sci. 175, 109584, 2020) with semi-implicit Euler
steps and the initial delay; state kept in a small array so a list rebuild does not reset it.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.geometry.contacts import build_pairs, move_limit2
from granforce.dem.forces import forces_energy, pair_constants
from granforce.dem.jit import kernel
from granforce.dem.status import CAPACITY, CONVERGED, MAX_STEPS, NEED_REBUILD, NON_FINITE

N_DELAY = 20
F_INC = 1.1
F_DEC = 0.5
ALPHA0 = 0.25
F_ALPHA = 0.99
N_NEG_MAX = 2000

# state slots
ST_DT, ST_ALPHA, ST_NPOS, ST_NNEG, ST_STEP, ST_DTMAX, ST_DTMIN = range(7)


@kernel
def fire_state(dt0, f_in):
    """Initial FIRE state. Hertz contacts soften as the load F_i drops (stiffness ~
    F_i^(1/3)), so the largest step grows as F_i^(-1/6) below the paper's load."""
    st = np.zeros(7)
    st[ST_DT] = dt0
    st[ST_ALPHA] = ALPHA0
    st[ST_DTMAX] = 10.0 * dt0 * max(1.0, (0.01 / f_in) ** (1.0 / 6.0))
    st[ST_DTMIN] = 0.02 * dt0
    return st


@kernel
def _fire_steps(q, v, st, mass, k, radius, active, pairs, cpair, npairs, ref, skin, width, fext, tol_abs, max_steps, f):
    m = q.size
    n = radius.size
    res = np.inf
    inv_mass = np.empty(m)
    for a in range(m):
        inv_mass[a] = 1.0 / mass[a]
    limit2 = move_limit2(radius, skin)  # list_still_valid's test, fused into the residual pass
    p = 0.0
    for a in range(m):
        p += f[a] * v[a]
    for it in range(max_steps):
        dt = st[ST_DT]
        if p > 0.0:
            st[ST_NPOS] += 1.0
            st[ST_NNEG] = 0.0
            if st[ST_NPOS] > N_DELAY:
                dt = min(dt * F_INC, st[ST_DTMAX])
                st[ST_ALPHA] *= F_ALPHA
        else:
            st[ST_NPOS] = 0.0
            st[ST_NNEG] += 1.0
            if st[ST_NNEG] > N_NEG_MAX:
                return MAX_STEPS, it, res
            if st[ST_STEP] >= N_DELAY:
                if dt * F_DEC >= st[ST_DTMIN]:
                    dt *= F_DEC
                st[ST_ALPHA] = ALPHA0
            for a in range(m):
                q[a] -= 0.5 * dt * v[a]
                v[a] = 0.0
        st[ST_DT] = dt
        # x and y components in separate accumulators: two short dependency chains per sum
        vx = 0.0
        vy = 0.0
        fx2 = 0.0
        fy2 = 0.0
        for i in range(n):
            a = 2 * i
            va = v[a] + dt * f[a] * inv_mass[a]
            vb = v[a + 1] + dt * f[a + 1] * inv_mass[a + 1]
            v[a] = va
            v[a + 1] = vb
            vx += va * va
            vy += vb * vb
            fx2 += f[a] * f[a]
            fy2 += f[a + 1] * f[a + 1]
        w = m - 1
        v[w] += dt * f[w] * inv_mass[w]
        vn = vx + vy + v[w] * v[w]
        fn = fx2 + fy2 + f[w] * f[w]
        alpha = st[ST_ALPHA]
        if fn > 0.0:
            mix = alpha * np.sqrt(vn / fn)
            keep = 1.0 - alpha
            for a in range(m):
                v[a] = keep * v[a] + mix * f[a]
                q[a] += dt * v[a]
        else:
            for a in range(m):
                q[a] += dt * v[a]
        st[ST_STEP] += 1.0
        forces_energy(q, k, radius, active, pairs, cpair, npairs, width, fext, f)
        rx = 0.0
        ry = 0.0
        px = 0.0
        py = 0.0
        moved = False
        for i in range(n):
            a = 2 * i
            fa = f[a]
            fb = f[a + 1]
            rx = max(rx, abs(fa))
            ry = max(ry, abs(fb))
            px += fa * v[a]
            py += fb * v[a + 1]
            dx = q[a] - ref[a]
            dy = q[a + 1] - ref[a + 1]
            if dx * dx + dy * dy > limit2:
                moved = True
        res = max(rx, ry, abs(f[m - 1]))
        p = px + py + f[m - 1] * v[m - 1]
        if not np.isfinite(res):
            return NON_FINITE, it + 1, res
        if res < tol_abs:
            return CONVERGED, it + 1, res
        if moved:
            return NEED_REBUILD, it + 1, res
    return MAX_STEPS, max_steps, res


@kernel
def fire_relax(q, v, st, mass, k, radius, active, pairs, cpair, npairs, ref, skin, width, fext, tol_abs, max_steps, f):
    """Continue FIRE from (q, v, st) in place. ``npairs < 0`` asks for a fresh candidate list.
    Returns (status, steps, residual, npairs)."""
    if npairs < 0:
        npairs = build_pairs(q, radius, active, skin, pairs, ref)
        if npairs < 0:
            return CAPACITY, 0, np.inf, 0
        pair_constants(k, radius, pairs, npairs, cpair)
    forces_energy(q, k, radius, active, pairs, cpair, npairs, width, fext, f)
    res = 0.0
    for a in range(q.size):
        res = max(res, abs(f[a]))
    if res < tol_abs:
        return CONVERGED, 0, res, npairs
    steps = 0
    while True:
        status, used, res = _fire_steps(q, v, st, mass, k, radius, active, pairs, cpair, npairs, ref, skin,
                                        width, fext, tol_abs, max_steps - steps, f)
        steps += used
        if status != NEED_REBUILD:
            return status, steps, res, npairs
        npairs = build_pairs(q, radius, active, skin, pairs, ref)
        if npairs < 0:
            return CAPACITY, steps, res, 0
        pair_constants(k, radius, pairs, npairs, cpair)
