"""Newton on one static increment of the frictional law (granforce.dem.friction.qs_kernel).

The residual is piecewise smooth: a contact's spring is capped where it slides. Newton takes
each iteration's stick or slip from the return map at its own iterate (a semismooth Newton,
the return-mapping scheme of computational plasticity) with the consistent tangent, so that
once the contacts' states stop changing it converges as fast as on a smooth law.

Near a slip the tangent can be all but singular (a disk whose every contact slides has nothing
against its turn), so each step is guarded three ways:

* regularised: the Newton matrix is J - lam s I, s the largest |J_aa|, lam a
  Levenberg-Marquardt parameter that starts at ``LAM0`` and is divided by 10 after every accepted
  full step and multiplied by 10 after every rejected one (never below ``LAM_MIN``, so a singular
  direction costs a step of at most about 1 / (LAM_MIN s) per unit of residual, and a residual
  with no component along it leaves it alone); a row with no entry at all (a disk out of contact
  with everything) gets -s;
* bounded: no unknown moves more than ``max_move`` (D) in one iteration;
* backtracked: the step is halved (up to ``HALVINGS`` times) until the residual's norm falls; if
  no halving makes it fall, the full (bounded) step is taken anyway, up to ``FORCED`` times an
  increment (the merit function has a kink where a contact changes between stick and slip, and
  the next tangent knows the new state), and after that lam is raised and the step solved again.

The sliding contacts' tangent is kept at ``soft`` k_t (qs_kernel), which keeps the matrix regular
where a disk's every contact slides. The linear solve is a banded LU with partial pivoting
(``band_lu_solve``): a disk couples only to its neighbours.

Returns STALLED where lam passes ``LAM_MAX`` without a descent or the residual's norm has not
halved in ``PATIENCE`` iterations (the stick or slip of a few contacts cycling), MAX_STEPS at
``max_iter``: the caller (granforce.dem.friction.ramp) then tries smaller increments and finally md.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.jit import kernel
from granforce.dem.friction.qs_kernel import assemble
from granforce.dem.status import CONVERGED, MAX_STEPS, NON_FINITE, STALLED

LAM0 = 1e-10
LAM_MIN = 1e-12
LAM_MAX = 1e2
HALVINGS = 6
FORCED = 4
PATIENCE = 10


@kernel
def _max_abs(r):
    out = 0.0
    for a in range(r.size):
        if abs(r[a]) > out:
            out = abs(r[a])
    return out


@kernel
def _norm(r):
    out = 0.0
    for a in range(r.size):
        out += r[a] * r[a]
    return np.sqrt(out)


@kernel
def band_lu_solve(a, b, kl, ku, x):
    """x = a^-1 b by Gaussian elimination with partial pivoting restricted to a's band (kl
    below the diagonal, ku above; pivoting widens U's to kl + ku), as LAPACK's dgbsv; a and b
    are overwritten. A disk couples only to its neighbours, a few rows of the lattice away in
    the numbering, so the band is a fraction of the matrix and this is several times cheaper
    than a dense solve. Returns False where a pivot is zero."""
    m = b.size
    for c in range(m):
        last = min(m - 1, c + kl)
        p = c
        big = abs(a[c, c])
        for row in range(c + 1, last + 1):
            if abs(a[row, c]) > big:
                big = abs(a[row, c])
                p = row
        if big == 0.0:
            return False
        right = min(m - 1, c + kl + ku)
        if p != c:
            for col in range(c, right + 1):
                tmp = a[c, col]
                a[c, col] = a[p, col]
                a[p, col] = tmp
            tmp = b[c]
            b[c] = b[p]
            b[p] = tmp
        inv = 1.0 / a[c, c]
        for row in range(c + 1, last + 1):
            f = a[row, c] * inv
            if f == 0.0:
                continue
            for col in range(c + 1, right + 1):
                a[row, col] -= f * a[c, col]
            b[row] -= f * b[c]
    for c in range(m - 1, -1, -1):
        acc = b[c]
        for col in range(c + 1, min(m - 1, c + kl + ku) + 1):
            acc -= a[c, col] * x[col]
        x[c] = acc / a[c, c]
    return True


@kernel
def solve_increment(z, z0, k, radius, active, width, fext, mu, mu_wall, kt_ratio, mindlin, xi0, xiw0, xi, xiw,
                    tol_abs, max_iter, max_move, soft):
    """Newton in place on z from its present value; xi, xiw receive the springs at the result.
    Returns (status, iterations, residual, contacts at the Coulomb limit)."""
    m = z.size
    r = np.empty(m)
    rt = np.empty(m)
    jac = np.empty((m, m))
    a_mat = np.empty((m, m))
    dummy = np.empty((1, 1))
    zt = np.empty(m)
    rhs = np.empty(m)
    step = np.empty(m)
    empty = np.zeros(m, np.bool_)
    lam = LAM0
    forced = 0
    best = np.inf
    it_best = 0
    # np.bool_: a constant would compile assemble once per value (qs_kernel.assemble's note)
    sliding = assemble(z, z0, k, radius, active, width, fext, mu, mu_wall, kt_ratio, mindlin, xi0, xiw0, xi, xiw,
                       r, jac, np.bool_(True), soft)
    res = _max_abs(r)
    norm = _norm(r)
    it = 0
    while it < max_iter:
        if not np.isfinite(res):
            return NON_FINITE, it, res, sliding
        if res < tol_abs:
            return CONVERGED, it, res, sliding
        it += 1
        scale = 0.0
        for a in range(m):
            scale = max(scale, abs(jac[a, a]))
        kl = 0
        ku = 0
        for a in range(m):
            empty[a] = True
            for b in range(m):
                if jac[a, b] != 0.0:
                    empty[a] = False
                    if a - b > kl:
                        kl = a - b
                    if b - a > ku:
                        ku = b - a
        accepted = False
        while not accepted:
            for a in range(m):
                for b in range(m):
                    a_mat[a, b] = jac[a, b]
                a_mat[a, a] -= scale if empty[a] else lam * scale
            for a in range(m):
                rhs[a] = -r[a]
            if not band_lu_solve(a_mat, rhs, kl, ku, step):
                return STALLED, it, res, sliding
            big = _max_abs(step)
            t = 1.0 if big <= max_move else max_move / big
            for h in range(HALVINGS + 1):
                for a in range(m):
                    zt[a] = z[a] + t * step[a]
                assemble(zt, z0, k, radius, active, width, fext, mu, mu_wall, kt_ratio, mindlin, xi0, xiw0, xi, xiw,
                         rt, dummy, np.bool_(False), soft)
                norm_t = _norm(rt)
                if norm_t < (1.0 - 1e-4 * t) * norm:
                    accepted = True
                    break
                t *= 0.5
            if accepted:
                if h == 0:
                    lam = max(lam * 0.1, LAM_MIN)
            elif forced < FORCED:
                # no descent along the step: the stick or slip of a contact has changed inside it
                # and the merit function has a kink there. Take the full (bounded) step anyway,
                # a few times per increment: Newton's next tangent knows the new stick or slip
                forced += 1
                t = 1.0 if big <= max_move else max_move / big
                for a in range(m):
                    zt[a] = z[a] + t * step[a]
                accepted = True
            else:
                lam *= 10.0
                if lam > LAM_MAX:
                    return STALLED, it, res, sliding
        for a in range(m):
            z[a] = zt[a]
        sliding = assemble(z, z0, k, radius, active, width, fext, mu, mu_wall, kt_ratio, mindlin, xi0, xiw0, xi,
                           xiw, r, jac, np.bool_(True), soft)
        res = _max_abs(r)
        norm = _norm(r)
        if norm < 0.5 * best:
            best = norm
            it_best = it
        elif it - it_best >= PATIENCE:
            # cycling among the stick or slip of a few contacts: a smaller increment (the
            # caller's substeps) will do better than more of these
            return STALLED, it, res, sliding
    if res < tol_abs:
        return CONVERGED, it, res, sliding
    return MAX_STEPS, it, res, sliding
