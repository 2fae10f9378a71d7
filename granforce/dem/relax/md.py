"""The paper's reference relaxer: damped velocity-Verlet from the exactly touching lattice.

m a = F - B v, with the velocity-dependent force corrected implicitly at each half step, as in
the authors' code; it stops when every force component (the top wall's included) is below the
tolerance.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.geometry.contacts import build_pairs, list_still_valid
from granforce.dem.forces import forces_energy, pair_constants
from granforce.dem.jit import kernel
from granforce.dem.status import CAPACITY, CONVERGED, MAX_STEPS, NEED_REBUILD, NON_FINITE

DRAG = 0.5


def md_timestep(k_ratio: float) -> float:
    return float(np.pi / np.sqrt(k_ratio) / 10.0)


@kernel
def _md_steps(q, v, a_old, mass, k, radius, active, pairs, cpair, npairs, ref, skin, width, fext,
              dt, drag, tol_abs, max_steps, f):
    m = q.size
    half = 0.5 * dt
    sq_half = 0.5 * dt * dt
    rsc = 1.0 + drag * half
    res = np.inf
    for step in range(max_steps):
        for a in range(m):
            q[a] += v[a] * dt + a_old[a] * sq_half
        forces_energy(q, k, radius, active, pairs, cpair, npairs, width, fext, f)
        res = 0.0
        for a in range(m):
            if abs(f[a]) > res:
                res = abs(f[a])
        if not np.isfinite(res):
            return NON_FINITE, step + 1, res
        if res < tol_abs:
            return CONVERGED, step + 1, res
        for a in range(m):
            acc = (f[a] / mass[a] - drag * (v[a] + a_old[a] * half)) / rsc
            v[a] += (a_old[a] + acc) * half
            a_old[a] = acc
        if not list_still_valid(q, ref, radius, skin):
            return NEED_REBUILD, step + 1, res
    return MAX_STEPS, max_steps, res


@kernel
def md_relax(q, mass, k, radius, active, pairs, cpair, ref, skin, width, fext, dt, drag, tol_abs, max_steps, f):
    """Relax q in place from rest. Returns (status, steps, residual, npairs)."""
    m = q.size
    v = np.zeros(m)
    a_old = np.empty(m)
    npairs = build_pairs(q, radius, active, skin, pairs, ref)
    if npairs < 0:
        return CAPACITY, 0, np.inf, 0
    pair_constants(k, radius, pairs, npairs, cpair)
    forces_energy(q, k, radius, active, pairs, cpair, npairs, width, fext, f)
    for a in range(m):
        a_old[a] = f[a] / mass[a]
    steps = 0
    while True:
        status, used, res = _md_steps(q, v, a_old, mass, k, radius, active, pairs, cpair, npairs, ref, skin,
                                      width, fext, dt, drag, tol_abs, max_steps - steps, f)
        steps += used
        if status != NEED_REBUILD:
            return status, steps, res, npairs
        npairs = build_pairs(q, radius, active, skin, pairs, ref)
        if npairs < 0:
            return CAPACITY, steps, res, 0
        pair_constants(k, radius, pairs, npairs, cpair)
