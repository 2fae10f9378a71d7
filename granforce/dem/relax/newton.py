"""Static equilibrium by a safeguarded Newton iteration on the force balance.

The Jacobian is the analytic Hessian of the Hertz energy (banded, the top wall included).
Safeguards: a shift that makes the matrix positive definite where it is not (so every step
descends in energy, which steers away from saddles), a step cap, and a backtracking line search
on the energy (on the residual once energy changes are below round-off). Dofs with no
stiffness at all (vacancies, rattlers without contacts) are pinned.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.geometry.contacts import list_still_valid
from granforce.dem.forces import assemble_stiffness, forces_energy_stiffness, max_abs
from granforce.dem.jit import kernel
from granforce.dem.linalg.banded import band_solve, factor, pin_dofs
from granforce.dem.status import AT_REFERENCE, CONVERGED, MAX_STEPS, NEED_REBUILD, NEED_WIDER, NON_FINITE, STALLED


# lowest Hessian eigenvalue / mean diagonal under which a state counts as soft (docs/solver.md)
SOFT_MODE = 0.012


@kernel
def _pin_free_particles(band, active, pinned, f):
    """Pin every dof with no stiffness and no force: a vacancy, a particle with no contact, or
    one whose only contacts are walls across that dof (a rattler touching the top wall, say).
    A dof with no stiffness that a point load pulls on is not pinned: it has no equilibrium,
    and its force must stay in the residual."""
    n = active.size
    for i in range(n):
        for a in (2 * i, 2 * i + 1):
            pinned[a] = (not active[i]) or (band[a, 0] == 0.0 and f[a] == 0.0)
    pinned[2 * n] = False


# A particle whose diagonal stiffness is below RATTLER times the mean diagonal touches its
# neighbours or a wall with forces some 1e-9 of a typical contact's or less (Hertz stiffness
# grows as F^(1/3)): a rattler held at the residual's level, free in at least one direction.
# Its zero mode is not an instability of the packing, so the stability test pins it as it pins
# a particle with no contact at all. The paper's scene has no rattlers; point loads make them
# (a pressed particle can lift the top wall off its neighbours).
RATTLER = 1e-3


@kernel
def _pin_rattlers(band, active, pinned, mean):
    n = active.size
    for i in range(n):
        if active[i] and band[2 * i, 0] + band[2 * i + 1, 0] < RATTLER * mean:
            pinned[2 * i] = True
            pinned[2 * i + 1] = True


@kernel
def _max_diagonal(band):
    big = 0.0
    for a in range(band.shape[0]):
        if band[a, 0] > big:
            big = band[a, 0]
    return big


@kernel
def stiffness_check(q, k, radius, active, pairs, cpair, npairs, width, band, work, pinned):
    """Factor the Hessian: (positive definite?, softest eigenvalue / mean diagonal, or 1.0
    when that is known to be above SOFT_MODE). A band too narrow for the wall's contacts
    answers (False, -need)."""
    need = assemble_stiffness(q, k, radius, active, pairs, cpair, npairs, width, band)
    if need:
        return False, -float(need)
    _pin_free_particles(band, active, pinned, np.zeros(band.shape[0]))  # a converged state's forces
    _pin_rattlers(band, active, pinned, _mean_diagonal(band, pinned))
    pin_dofs(band, pinned)
    floor = 1e-13 * _max_diagonal(band)
    mean = _mean_diagonal(band, pinned)
    # Sylvester: K - s I positive definite means every eigenvalue is above s, and so K is
    # positive definite too; only the softer states need a second factorisation
    if factor(band, work, -SOFT_MODE * mean, floor):
        return True, 1.0
    if not factor(band, work, 0.0, floor):
        return False, 0.0
    return True, _lowest_eigenvalue(work, pinned) / mean


@kernel
def _mean_diagonal(band, pinned):
    total = 0.0
    count = 0
    for a in range(band.shape[0]):
        if not pinned[a]:
            total += band[a, 0]
            count += 1
    return total / count


@kernel
def _lowest_eigenvalue(work, pinned):
    """Inverse iteration on the factorised Hessian: the softest mode's eigenvalue. A soft
    mode is where a second equilibrium can hide (see granforce.dem.relax.protocol)."""
    m = work.shape[0]
    x = np.ones(m)
    y = np.empty(m)
    for a in range(m):
        if pinned[a]:
            x[a] = 0.0
    norm = np.sqrt(np.sum(x * x))
    lam = 0.0
    for it in range(8):
        for a in range(m):
            x[a] /= norm
            y[a] = x[a]
        band_solve(work, y)
        for a in range(m):
            if pinned[a]:
                y[a] = 0.0
        rq = 0.0
        for a in range(m):
            rq += x[a] * y[a]
        lam_new = 1.0 / rq
        norm = np.sqrt(np.sum(y * y))
        for a in range(m):
            x[a] = y[a]
        # a screen, not a measurement: two digits decide whether to probe
        if it > 1 and abs(lam_new - lam) <= 1e-2 * lam_new:
            return lam_new
        lam = lam_new
    return lam


@kernel
def _within(q, q_near, near):
    for a in range(q.size):
        if abs(q[a] - q_near[a]) > near:
            return False
    return True


@kernel
def newton_relax(q, k, radius, active, pairs, cpair, npairs, ref, skin, width, fext, tol_abs, max_iter, max_step,
                 band, work, pinned, f, ftrial, qtrial, dq, q_near, near):
    """Newton in place on q. Returns (status, iterations, residual); NEED_WIDER asks for a
    wider band (its width in the residual slot). With ``near`` > 0, AT_REFERENCE as soon as
    no coordinate is further than ``near`` from ``q_near`` (a probe heading for the state it
    checks: that close to a stable minimum Newton can only converge to it)."""
    m = q.size
    # band always holds the Hessian at the last point whose forces were evaluated: the
    # accepted trial of a line search is the next iteration's point
    e, need = forces_energy_stiffness(q, k, radius, active, pairs, cpair, npairs, width, fext, f, band)
    for it in range(max_iter):
        if need:
            return NEED_WIDER, it, float(need)
        _pin_free_particles(band, active, pinned, f)
        res = max_abs(f, pinned)
        if not np.isfinite(res):
            return NON_FINITE, it, res
        if res <= tol_abs:
            return CONVERGED, it, res
        if near > 0.0 and _within(q, q_near, near):
            return AT_REFERENCE, it, res
        pin_dofs(band, pinned)
        maxdiag = _max_diagonal(band)
        floor = 1e-14 * maxdiag
        shift = 0.0
        ok = False
        for attempt in range(60):
            ok = factor(band, work, shift, floor)
            if ok:
                break
            # indefinite: a shift of a few per mille of the stiffest dof usually suffices
            shift = max(8.0 * shift, 2e-3 * maxdiag)
        if not ok:
            return STALLED, it, res
        for a in range(m):
            dq[a] = 0.0 if pinned[a] else f[a]
        band_solve(work, dq)
        big = 0.0
        for a in range(m):
            big = max(big, abs(dq[a]))
        alpha = 1.0 if big <= max_step else max_step / big
        slope = 0.0
        for a in range(m):
            if not pinned[a]:
                slope += f[a] * dq[a]
        accepted = False
        for ls in range(40):
            for a in range(m):
                qtrial[a] = q[a] + alpha * dq[a]
            et, need = forces_energy_stiffness(qtrial, k, radius, active, pairs, cpair, npairs, width, fext, ftrial,
                                               band)
            rt = max_abs(ftrial, pinned)
            roundoff = 1e-13 * (abs(e) + abs(et))
            if et <= e - 1e-4 * alpha * slope or (abs(et - e) <= roundoff and rt < res):
                accepted = True
                break
            alpha *= 0.5
        if not accepted:
            return STALLED, it, res
        for a in range(m):
            q[a] = qtrial[a]
            f[a] = ftrial[a]
        e = et
        if not list_still_valid(q, ref, radius, skin):
            return NEED_REBUILD, it + 1, rt
    need = assemble_stiffness(q, k, radius, active, pairs, cpair, npairs, width, band)
    _pin_free_particles(band, active, pinned, f)
    res = max_abs(f, pinned)
    return (CONVERGED if res <= tol_abs else MAX_STEPS), max_iter, res
