"""qs_newton's iteration at the size of a lab's packing: the Jacobian sparse, factored by LU.

The dense Newton (qs_newton) looks at every pair of disks and solves a (3n + 1)^2 system in its
band. A disordered packing's band stays wide whatever its numbering (about 150 unknowns at
1,000 disks, docs/scenes.md), so that a dense iteration there costs about 1e8 flops. Here the
residual and the Jacobian come from the candidate list alone (qs_kernel.assemble_sparse, the
same contact law term by term) and each iteration's matrix is factored by SuperLU
(``scipy.sparse.linalg.splu``): the matrix is not symmetric (torques at R - d/2, slips at R), so
a Cholesky or LDL^T does not apply. Its pattern is (a contact couples both disks both ways), and
its diagonal dominates a column where a disk is held, so SuperLU's symmetric mode (a minimum
degree order of A + A^T, the diagonal as pivot unless it is under a hundredth of its column)
factors it in 7 ms at 1,000 disks against COLAMD's 13 ms, with 44% less fill.

The iteration is qs_newton's, step for step: the same regularisation (J - lam s I, an empty row
-s), move bound, backtracking, forced steps and patience, with the same constants, so that the
two give the same increment to the tolerance. It runs in Python around the compiled assembly:
its cost is the factorisation's, not the loop's.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from granforce.dem.friction.qs_kernel import assemble_sparse, triplet_capacity
from granforce.dem.friction.qs_newton import FORCED, HALVINGS, LAM0, LAM_MAX, LAM_MIN, PATIENCE
from granforce.dem.status import CONVERGED, MAX_STEPS, NON_FINITE, STALLED

SUPERLU = dict(permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.01, options=dict(SymmetricMode=True))


class _Increment:
    """One increment's residual and Jacobian on a fixed candidate list."""

    def __init__(self, z0, k, radius, active, width, fext, mu, mu_wall, kt_ratio, mindlin, pairs, count, xi0, xiw0,
                 soft):
        n = radius.size
        self.args = (z0, k, radius, active, width, fext, mu, mu_wall, kt_ratio, mindlin, pairs, int(count), xi0, xiw0)
        self.soft = float(soft)
        self.m = z0.size
        cap = triplet_capacity(int(count), n)
        self.rows = np.empty(cap, np.int64)
        self.cols = np.empty(cap, np.int64)
        self.vals = np.empty(cap)
        self.xi = np.zeros(int(count))
        self.xiw = np.zeros((n, 4))
        self.nnz = 0

    def residual(self, z, want_jac: bool):
        """r at z (the springs at z into self.xi, self.xiw; the triplets where want_jac), and the
        contacts at the Coulomb limit."""
        r = np.empty(self.m)
        sliding, nnz = assemble_sparse(z, *self.args, self.xi, self.xiw, r, self.rows, self.cols, self.vals, want_jac,
                                       self.soft)
        if want_jac:
            self.nnz = int(nnz)
        return r, int(sliding)

    def jacobian(self):
        """The last want_jac call's J (CSC, duplicates summed), its scale max |J_aa| and the
        rows with no entry (a disk touching nothing)."""
        rows, cols, vals = self.rows[:self.nnz], self.cols[:self.nnz], self.vals[:self.nnz]
        jac = sp.csc_matrix((vals, (rows, cols)), shape=(self.m, self.m))
        scale = float(np.abs(jac.diagonal()).max()) if self.nnz else 0.0
        empty = np.bincount(rows[vals != 0.0], minlength=self.m) == 0
        return jac, scale, empty


def solve_increment_sparse(z, z0, k, radius, active, width, fext, mu, mu_wall, kt_ratio, mindlin, pairs, count, xi0,
                           xiw0, tol_abs, max_iter, max_move, soft):
    """qs_newton.solve_increment on the candidate list ``pairs[:count]`` (springs ``xi0``, one a
    pair): Newton in place on z. Returns (status, iterations, residual, sliding, xi (count,),
    xiw (n, 4)), the springs at the result."""
    inc = _Increment(z0, k, radius, active, width, fext, mu, mu_wall, kt_ratio, mindlin, pairs, count, xi0, xiw0, soft)
    lam = LAM0
    forced = 0
    best = np.inf
    it_best = 0
    r, sliding = inc.residual(z, True)
    res = float(np.abs(r).max())
    norm = float(np.linalg.norm(r))
    it = 0
    while it < max_iter:
        if not np.isfinite(res):
            return NON_FINITE, it, res, sliding, inc.xi, inc.xiw
        if res < tol_abs:
            return CONVERGED, it, res, sliding, inc.xi, inc.xiw
        it += 1
        jac, scale, empty = inc.jacobian()
        accepted = False
        while not accepted:
            shift = np.where(empty, -scale, -lam * scale)
            try:
                step = splu((jac + sp.diags(shift, format="csc")).tocsc(), **SUPERLU).solve(-r)
            except RuntimeError:   # an exactly singular factor: the band LU's zero pivot
                return STALLED, it, res, sliding, inc.xi, inc.xiw
            big = float(np.abs(step).max())
            full = 1.0 if big <= max_move else max_move / big
            t = full
            for h in range(HALVINGS + 1):
                zt = z + t * step
                rt, _ = inc.residual(zt, False)
                if np.linalg.norm(rt) < (1.0 - 1e-4 * t) * norm:
                    accepted = True
                    break
                t *= 0.5
            if accepted:
                if h == 0:
                    lam = max(lam * 0.1, LAM_MIN)
            elif forced < FORCED:
                # the kink of a contact's stick or slip inside the step (qs_newton)
                forced += 1
                zt = z + full * step
                accepted = True
            else:
                lam *= 10.0
                if lam > LAM_MAX:
                    return STALLED, it, res, sliding, inc.xi, inc.xiw
        z[:] = zt
        r, sliding = inc.residual(z, True)
        res = float(np.abs(r).max())
        norm = float(np.linalg.norm(r))
        if norm < 0.5 * best:
            best = norm
            it_best = it
        elif it - it_best >= PATIENCE:
            return STALLED, it, res, sliding, inc.xi, inc.xiw
    return (CONVERGED if res < tol_abs else MAX_STEPS), it, res, sliding, inc.xi, inc.xiw
