"""Sparse factorisation of a packing's Hessian, and the positive-definiteness test it gives.

Two backends, one interface (``factor`` then ``solve``), both keeping the fill-reducing order
and the symbolic factorisation while the pattern is (one candidate list), so that a Newton
iteration pays only the numeric part:

* ``qdldl`` (always installed, Apache-2.0): QDLDL's up-looking LDL^T with an AMD order. Without
  pivoting, Sylvester's law of inertia makes D's signs the Hessian's, so all pivots positive is
  positive definite, as the band's failed pivot is.
* ``cholmod`` (the ``granforce[cholmod]`` extra, cvxopt's CHOLMOD): a supernodal Cholesky, BLAS
  on dense blocks; a matrix that is not positive definite raises, which is the same test.
  It is an extra and not a dependency because CHOLMOD's supernodal module and cvxopt are
  GPL-3, and granforce is MIT: whoever installs it makes that choice.

Measured (``python benchmarks/sparse_factor.py --huge``, one core, 2026-12-23): a numeric
refactorisation of a 15,939-disk Hessian takes CHOLMOD 50 ms against QDLDL's 207 ms, the band
Cholesky in genome order 332 ms (its cost N b^2, the band b ~ sqrt N) and scipy's splu 231 ms;
at 4,001 disks 8.7, 19 and 17 ms; below that the three are within 2x. Where cvxopt is importable it is used; ``GRANFORCE_SPARSE=qdldl`` forces QDLDL. The two
give the same states to round-off (tests/test_sparse_newton.py).
"""
from __future__ import annotations

import os
import threading

import numpy as np

from granforce.dem.linalg.sparse_hessian import HessianPattern, shift_diagonal


_IMPORT = threading.Lock()


def _cholmod():
    if os.environ.get("GRANFORCE_SPARSE", "") == "qdldl":
        return None
    # the large path's threads (granforce.dem.solve) reach here together: two first imports of
    # cvxopt.cholmod side by side fail as a circular import
    with _IMPORT:
        try:
            import cvxopt
            import cvxopt.cholmod
        except ImportError:
            return None
        cvxopt.cholmod.options["supernodal"] = 2
    return cvxopt


def backend() -> str:
    """The backend in use: 'cholmod' or 'qdldl'."""
    return "qdldl" if _cholmod() is None else "cholmod"


class SparseLDL:
    """One pattern's factorisation, refactored in place for new values."""

    def __init__(self, pattern: HessianPattern):
        self.pattern = pattern
        cvx = _cholmod()
        self._impl = _QDLDL(pattern) if cvx is None else _CHOLMOD(pattern, cvx)

    def factor(self, data: np.ndarray, shift: float = 0.0, pivot_floor: float = 0.0, check: bool = True) -> bool:
        """Factor the matrix ``data`` (+ shift I); True when it is positive definite with every
        pivot above pivot_floor. ``check=False`` skips reading the pivots back (QDLDL's copy of
        L costs a third of a refactorisation), where the caller has another test of the step."""
        if shift != 0.0:
            data = data.copy()
            shift_diagonal(self.pattern.size, self.pattern.slot, data, shift)
        return self._impl.factor(data, pivot_floor, check)

    def solve(self, b: np.ndarray) -> np.ndarray:
        return self._impl.solve(b)


class _QDLDL:
    def __init__(self, pattern):
        self.pattern = pattern
        self._solver = None
        with _IMPORT:
            import qdldl
        self._qdldl = qdldl

    def factor(self, data, pivot_floor, check) -> bool:
        qdldl = self._qdldl
        matrix = self.pattern.matrix(data)
        try:
            if self._solver is None:
                self._solver = qdldl.Solver(matrix, upper=True)
            else:
                self._solver.update(matrix, upper=True)
        except (ValueError, RuntimeError):   # an exactly zero pivot (qdldl 0.1.9 raises RuntimeError)
            self._solver = None
            return False
        if not check:
            return True
        return bool(np.all(self._solver.factors()[1] > pivot_floor))

    def solve(self, b):
        return self._solver.solve(b)


class _CHOLMOD:
    def __init__(self, pattern, cvx):
        self.cvx = cvx
        n = pattern.size
        self.size = n
        self.rows = cvx.matrix(pattern.indices.astype(np.int64))
        self.cols = cvx.matrix(np.repeat(np.arange(n, dtype=np.int64), np.diff(pattern.indptr)))
        self._matrix = None
        self._symbolic = None
        self._ok = False

    def factor(self, data, pivot_floor, check) -> bool:
        cvx = self.cvx
        # CSC order with sorted rows is cvxopt's own, so the values go in as they are; the matrix
        # is built from its triplets once a pattern and refilled after, the same values bit for
        # bit: building it each time cost half a numeric refactorisation at 1,000 disks
        if self._matrix is None:
            self._matrix = cvx.spmatrix(cvx.matrix(data), self.rows, self.cols, (self.size, self.size))
        else:
            self._matrix.V = cvx.matrix(data)
        matrix = self._matrix
        if self._symbolic is None:
            self._symbolic = cvx.cholmod.symbolic(matrix, uplo="U")
        try:
            cvx.cholmod.numeric(matrix, self._symbolic)
        except ArithmeticError:    # not positive definite
            self._ok = False
            return False
        self._ok = True
        if not check or pivot_floor <= 0.0:
            return True
        diag = np.asarray(cvx.cholmod.diag(self._symbolic)).ravel()   # L's diagonal: sqrt of the pivots
        return bool(np.all(diag * diag > pivot_floor))

    def solve(self, b):
        x = self.cvx.matrix(np.ascontiguousarray(b, dtype=float))
        self.cvx.cholmod.solve(self._symbolic, x)
        return np.asarray(x).ravel()
