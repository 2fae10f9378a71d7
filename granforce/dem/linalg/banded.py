"""Banded Cholesky: the stiffness matrix of a packing is banded over the particles in genome
order, and the top wall (the last dof) couples only to the top row, inside that band.
A failed factorisation (a non-positive pivot) is the stability test: the equilibrium is a
minimum only if the Hessian is positive definite.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.jit import inlined_kernel, kernel

# The band of a triangular lattice with rows of 5 and 4 (the paper's scene): a disk's farthest
# listed neighbour is 5 disks on, 11 dofs. Passed as a constant to the inlined elimination,
# that reach lets its loops unroll, and the factorisation takes about half the time; the
# arithmetic, and so every bit of the result, is the same as for a reach known at run time.
LATTICE_REACH = 11


@inlined_kernel
def _eliminate(U, j, reach):
    """Scale row j by its pivot and subtract it from the ``reach`` rows below."""
    inv = 1.0 / U[j, 0]
    for t in range(1, reach + 1):
        U[j, t] *= inv
    for c in range(1, reach + 1):
        u = U[j, c]
        for t in range(0, reach - c + 1):
            U[j + c, t] -= u * U[j, c + t]


@kernel
def band_cholesky(U, shift, pivot_floor):
    """Factor (A + shift I) = U^T U in place. Upper band storage, U[c, t] = A[c, c + t]: a row
    holds its entries right of the diagonal, so every update below is a contiguous axpy.
    Returns the index of the first pivot that is not above ``pivot_floor``, or -1."""
    m = U.shape[0]
    w = U.shape[1] - 1
    if shift != 0.0:
        for a in range(m):
            U[a, 0] += shift
    for j in range(m):
        d = U[j, 0]
        if not d > pivot_floor:
            return j
        U[j, 0] = np.sqrt(d)
        reach = min(w, m - 1 - j)
        if reach == LATTICE_REACH:
            _eliminate(U, j, LATTICE_REACH)
        else:
            _eliminate(U, j, reach)
    return -1


@kernel
def band_solve(U, b):
    """Solve U^T U x = b in place on b."""
    m = U.shape[0]
    w = U.shape[1] - 1
    for j in range(m):
        x = b[j] / U[j, 0]
        b[j] = x
        reach = min(w, m - 1 - j)
        for t in range(1, reach + 1):
            b[j + t] -= U[j, t] * x
    for j in range(m - 1, -1, -1):
        s = b[j]
        reach = min(w, m - 1 - j)
        for t in range(1, reach + 1):
            s -= U[j, t] * b[j + t]
        b[j] = s / U[j, 0]


@kernel
def pin_dofs(band, pinned_dof):
    """Replace the rows and columns of pinned dofs by the identity (rattlers, vacancies)."""
    m = band.shape[0]
    w = band.shape[1] - 1
    for a in range(m):
        if pinned_dof[a]:
            for off in range(w + 1):
                band[a, off] = 0.0
                if a - off >= 0:
                    band[a - off, off] = 0.0
            band[a, 0] = 1.0


@kernel
def factor(band, work, shift, pivot_floor):
    """work = Cholesky factor of band + shift I; True when positive definite."""
    for a in range(band.shape[0]):
        for off in range(band.shape[1]):
            work[a, off] = band[a, off]
    return band_cholesky(work, shift, pivot_floor) < 0
