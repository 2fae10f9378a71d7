"""The static state of a vibration scene (the harmonic, periodic x, fixed top specialisation
of the one core, :mod:`granforce.dem.periodic.kernels`), held to the default solver's bar: a FIRE
relaxation from the lattice (the GECCO authors' FIRE and parameters) to a hand-over residual,
Newton polish to a tight one on the shared banded Cholesky (:mod:`granforce.dem.linalg.banded`), and a
stability check.

Its FIRE is not the force scene's (FIRE 2.0, :mod:`granforce.dem.relax.fire`): each scene relaxes
with its paper's protocol, and the state it reaches from the lattice is that protocol's.

The periodic box makes a uniform x translation a zero mode of the Hessian. It is pinned, not
mistaken for a saddle: with the x of disk 0 held, the Hessian is positive definite exactly when
the state is a minimum up to that translation. Newton's steps are then re-centred so that the
mean x stays where FIRE (whose net x force is zero) keeps it: at the lattice's.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.dem.periodic import kernels as kn
from granforce.dem import status as st
from granforce.dem.core import require
from granforce.dem.jit import kernel
from granforce.dem.linalg.banded import band_cholesky, band_solve, pin_dofs
from granforce.dem.periodic.scene import VibScene

TOL = 1e-11            # max |F| of a converged state (force units k / d0; forces are O(1))
# FIRE hands over to Newton below this max |F| (about a fifth of a typical contact force).
# On 1,000 seeded random designs every state so found is, to 4e-13, the one the authors' FIRE
# reaches at 1e-11; hand-overs of 1e-1 and 1e-4 find the same states with 2 to 5 times the steps.
HANDOVER = 1.0
MAX_FIRE = 1_000_000   # the authors' cap
MAX_NEWTON = 30
MAX_PAIRS = 512
PIVOT_FLOOR = 1e-10


@dataclass(frozen=True, eq=False)
class StaticState(st.HasStatus):
    q: np.ndarray          # (2n,) positions
    status: int            # granforce.dem.status code
    residual: float        # max |F| at q
    contacts: int
    fire_steps: int
    newton_steps: int



@kernel
def _max_abs(f):
    m = 0.0
    for a in range(f.shape[0]):
        v = abs(f[a])
        if v > m:
            m = v
    return m


@kernel
def _fire(q, n, diameter, lx, ly, k, tenths, rule, pairs, q_list, stop, max_steps):
    """FIRE with unit masses and the authors' parameters, from q at rest, until max |F| < stop.
    Returns (steps, n_pairs, status)."""
    dt_md = 0.01 * diameter * np.sqrt(10.0 / 11.0)
    n_delay = 20
    n_neg_max = 2000
    dt_max = 10.0 * dt_md
    dt_min = 0.05 * dt_md
    a_start = 0.15
    m = 2 * n
    v = np.zeros(m)
    f = np.empty(m)
    n_pairs = kn.build_list(q, n, diameter, lx, pairs)
    q_list[:] = q
    if n_pairs > pairs.shape[0]:
        return 0, n_pairs, st.CAPACITY
    kn.forces(q, f, n, diameter, lx, ly, k, tenths, rule, pairs, n_pairs)
    if _max_abs(f) < stop:
        return 0, n_pairs, st.CONVERGED
    alpha = a_start
    dt = dt_md
    n_pos = 0
    n_neg = 0
    for step in range(max_steps):
        power = 0.0
        for a in range(m):
            power += v[a] * f[a]
        if power > 0.0:
            n_pos += 1
            n_neg = 0
            if n_pos > n_delay:
                dt = min(1.1 * dt, dt_max)
                alpha *= 0.99
        else:
            n_pos = 0
            n_neg += 1
            if n_neg > n_neg_max:
                return step, n_pairs, st.STALLED
            if step >= n_delay:
                if 0.5 * dt > dt_min:
                    dt *= 0.5
                alpha = a_start
                for a in range(m):
                    q[a] -= 0.5 * dt * v[a]
                    v[a] = 0.0
        vv = 0.0
        ff = 0.0
        for a in range(m):
            v[a] += 0.5 * dt * f[a]
            vv += v[a] * v[a]
            ff += f[a] * f[a]
        mix = alpha * np.sqrt(vv) / np.sqrt(ff)
        for a in range(m):
            v[a] = (1.0 - alpha) * v[a] + mix * f[a]
            q[a] += dt * v[a]
        if kn.list_stale(q, q_list, n, diameter, lx):
            n_pairs = kn.build_list(q, n, diameter, lx, pairs)
            q_list[:] = q
            if n_pairs > pairs.shape[0]:
                return step, n_pairs, st.CAPACITY
        kn.forces(q, f, n, diameter, lx, ly, k, tenths, rule, pairs, n_pairs)
        res = _max_abs(f)
        if not np.isfinite(res):
            return step + 1, n_pairs, st.NON_FINITE
        if res < stop:
            return step + 1, n_pairs, st.CONVERGED
        for a in range(m):
            v[a] += 0.5 * dt * f[a]
    return max_steps, n_pairs, st.MAX_STEPS


@kernel
def _newton(q, n, diameter, lx, ly, k, tenths, rule, pairs, q_list, n_pairs, band, work, tol, max_iter, slot):
    """Newton polish with the translation pinned; residual-halving backtracking. Returns
    (iterations, n_pairs, status, residual). SADDLE when the pinned Hessian is not positive
    definite at the final state."""
    m = 2 * n
    f = np.empty(m)
    step = np.empty(m)
    trial = np.empty(m)
    pinned = np.zeros(m, dtype=np.bool_)
    pinned[2 * slot[0]] = True
    rhs = np.empty(m)
    kn.forces(q, f, n, diameter, lx, ly, k, tenths, rule, pairs, n_pairs)
    res = _max_abs(f)
    it = 0
    while it < max_iter:
        if not kn.hessian_band(q, band, n, diameter, lx, ly, k, tenths, rule, pairs, n_pairs, slot):
            return it, n_pairs, st.CAPACITY, res
        pin_dofs(band, pinned)
        work[:, :] = band
        if band_cholesky(work, 0.0, PIVOT_FLOOR) >= 0:
            return it, n_pairs, st.SADDLE, res
        if res < tol:
            return it, n_pairs, st.CONVERGED, res
        for i in range(n):
            rhs[2 * slot[i]] = f[2 * i]
            rhs[2 * slot[i] + 1] = f[2 * i + 1]
        rhs[2 * slot[0]] = 0.0
        band_solve(work, rhs)
        for i in range(n):
            step[2 * i] = rhs[2 * slot[i]]
            step[2 * i + 1] = rhs[2 * slot[i] + 1]
        shift = 0.0
        for i in range(n):
            shift += step[2 * i]
        shift /= n
        for i in range(n):
            step[2 * i] -= shift
        scale = 1.0
        accepted = False
        for _ in range(30):
            for a in range(m):
                trial[a] = q[a] + scale * step[a]
            if kn.list_stale(trial, q_list, n, diameter, lx):
                n_pairs = kn.build_list(trial, n, diameter, lx, pairs)
                q_list[:] = trial
                if n_pairs > pairs.shape[0]:
                    return it, n_pairs, st.CAPACITY, res
            kn.forces(trial, f, n, diameter, lx, ly, k, tenths, rule, pairs, n_pairs)
            new_res = _max_abs(f)
            if new_res < res or new_res < tol:
                accepted = True
                break
            scale *= 0.5
        it += 1
        if not accepted:
            return it, n_pairs, st.STALLED, res
        q[:] = trial
        res = new_res
    return it, n_pairs, st.MAX_STEPS, res


@kernel
def static_kernel(q, n, diameter, lx, ly, k, tenths, rule, reach, slot, handover, tol, max_fire, max_newton):
    """FIRE to ``handover``, then Newton; if Newton does not converge on a minimum, FIRE goes on
    to the tolerance itself and Newton is tried once more from there.
    Returns (status, residual, contacts, fire_steps, newton_steps)."""
    m = 2 * n
    pairs = np.empty((MAX_PAIRS, 2), dtype=np.int64)
    q_list = np.empty(m)
    band = np.empty((m, reach + 1))
    work = np.empty((m, reach + 1))
    steps, n_pairs, status = _fire(q, n, diameter, lx, ly, k, tenths, rule, pairs, q_list, handover, max_fire)
    fire_steps = steps
    newton_steps = 0
    res = np.inf
    if status == st.CONVERGED:
        it, n_pairs, status, res = _newton(q, n, diameter, lx, ly, k, tenths, rule, pairs, q_list, n_pairs,
                                           band, work, tol, max_newton, slot)
        newton_steps = it
        if status != st.CONVERGED:
            steps, n_pairs, fire_status = _fire(q, n, diameter, lx, ly, k, tenths, rule, pairs, q_list, tol, max_fire)
            fire_steps += steps
            if fire_status != st.NON_FINITE and fire_status != st.CAPACITY:
                it, n_pairs, status, res = _newton(q, n, diameter, lx, ly, k, tenths, rule, pairs, q_list, n_pairs,
                                                   band, work, tol, max_newton, slot)
                newton_steps += it
            else:
                status = fire_status
    f = np.empty(m)
    contacts = kn.forces(q, f, n, diameter, lx, ly, k, tenths, rule, pairs, n_pairs)
    return status, _max_abs(f), contacts, fire_steps, newton_steps


def static_state(scene: VibScene, tenths: np.ndarray, *, handover: float = HANDOVER, tol: float = TOL,
                 max_fire: int = MAX_FIRE, max_newton: int = MAX_NEWTON) -> StaticState:
    """The static state of one design of a vibration scene (stiffnesses as integer tenths),
    relaxed from the lattice."""
    require(scene, kn.__name__)
    tenths = np.ascontiguousarray(tenths, dtype=np.int64)
    q = scene.q0.copy()
    status, res, contacts, nf, nn = static_kernel(q, scene.n, scene.diameter, scene.lx, scene.ly, scene.k(tenths),
                                                  tenths, scene.pair_rule, scene.reach, scene.slot, handover, tol, max_fire,
                                                  max_newton)
    return StaticState(q, int(status), float(res), int(contacts), int(nf), int(nn))
