"""Linear response of the static state to the three drives.

With the drives clamped (x and y) and moved along x, the free dofs obey
(K_ff - w^2 M + i w B M) u_f = -K_fd u_d (unit masses, drag B on every free disk). One
factorisation per frequency serves the source and both inputs; a case (a, b) superposes
them, g_ab = |u_x(out)| / (1 + a + b) per unit drive amplitude.

The matrix is complex symmetric, not Hermitian, and factored as L D L^T in band storage
without pivoting. That is safe here: -i A has the positive definite Hermitian part w B M, a
property every Schur complement inherits, so no pivot can vanish.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.periodic import kernels as kn
from granforce.dem.jit import kernel
from granforce.dem.periodic.scene import VibScene
from granforce.dem.periodic.static import MAX_PAIRS, StaticState
from granforce.vibration.drives import CASES, Drives


@kernel
def band_ldlt(U):
    """Factor the complex symmetric band U[c, t] = A[c, c + t] in place as L D L^T:
    U[j, 0] = d_j, U[j, t] = L[j + t, j]."""
    m = U.shape[0]
    w = U.shape[1] - 1
    for j in range(m):
        d = U[j, 0]
        reach = min(w, m - 1 - j)
        inv = 1.0 / d
        for c in range(1, reach + 1):
            u = U[j, c]
            if u != 0.0:
                s = u * inv
                for t in range(0, reach - c + 1):
                    U[j + c, t] -= s * U[j, c + t]
        for c in range(1, reach + 1):
            U[j, c] *= inv


@kernel
def band_ldlt_solve(U, b):
    m = U.shape[0]
    w = U.shape[1] - 1
    for j in range(m):
        x = b[j]
        reach = min(w, m - 1 - j)
        for t in range(1, reach + 1):
            b[j + t] -= U[j, t] * x
    for j in range(m):
        b[j] /= U[j, 0]
    for j in range(m - 1, -1, -1):
        s = b[j]
        reach = min(w, m - 1 - j)
        for t in range(1, reach + 1):
            s -= U[j, t] * b[j + t]
        b[j] = s


@kernel
def _h_entry(band, a, b):
    if a > b:
        a, b = b, a
    off = b - a
    if off >= band.shape[1]:
        return 0.0
    return band[a, off]


@kernel
def response_kernel(q, n, diameter, lx, ly, k, tenths, rule, reach, slot, drives, diags, outputs, gains):
    """gains[i, j, c] for frequency i, output j and case c = (0,0), (0,1), (1,0), (1,1);
    diags[i] is the frequency's mass-and-drag term, -w^2 + i w B for the continuous equations."""
    m = 2 * n
    pairs = np.empty((MAX_PAIRS, 2), dtype=np.int64)
    n_pairs = kn.build_list(q, n, diameter, lx, pairs)
    band = np.empty((m, reach + 1))
    ok = kn.hessian_band(q, band, n, diameter, lx, ly, k, tenths, rule, pairs, n_pairs, slot)
    if not ok or n_pairs > MAX_PAIRS:
        gains[:, :, :] = np.nan
        return False
    clamped = np.zeros(m, dtype=np.bool_)
    for d in range(3):
        clamped[2 * slot[drives[d]]] = True
        clamped[2 * slot[drives[d]] + 1] = True
    A = np.empty((m, reach + 1), dtype=np.complex128)
    rhs = np.empty((3, m), dtype=np.complex128)
    for d in range(3):
        col = 2 * slot[drives[d]]
        for a in range(m):
            rhs[d, a] = 0.0 if clamped[a] else -_h_entry(band, a, col)
        rhs[d, col] = 1.0
    u = np.empty(m, dtype=np.complex128)
    for i in range(diags.shape[0]):
        diag = diags[i]
        for a in range(m):
            for t in range(reach + 1):
                A[a, t] = band[a, t]
            A[a, 0] += diag
        for a in range(m):
            if clamped[a]:
                for t in range(reach + 1):
                    A[a, t] = 0.0
                    if a - t >= 0:
                        A[a - t, t] = 0.0
        for a in range(m):
            if clamped[a]:
                A[a, 0] = 1.0
        band_ldlt(A)
        us = np.empty((3, outputs.shape[0]), dtype=np.complex128)
        for d in range(3):
            u[:] = rhs[d]
            band_ldlt_solve(A, u)
            for j in range(outputs.shape[0]):
                us[d, j] = u[2 * slot[outputs[j]]]
        for j in range(outputs.shape[0]):
            gains[i, j, 0] = abs(us[0, j])
            gains[i, j, 1] = abs(us[0, j] + us[2, j]) / 2.0
            gains[i, j, 2] = abs(us[0, j] + us[1, j]) / 2.0
            gains[i, j, 3] = abs(us[0, j] + us[1, j] + us[2, j]) / 3.0
    return True


def dynamic_terms(omegas: np.ndarray, drag: float, dt: float | None = None) -> np.ndarray:
    """The mass-and-drag term per unit mass at each frequency. ``dt=None``: the continuous
    equations, -w^2 + i w B. With a step dt: the exact steady state of the authors' velocity
    Verlet, whose drag acts with the velocity of the step before; with z = exp(i w dt) its
    terms are (z - 1)^2 / (z dt^2) and B (1 - z^-2) / (2 dt). They differ from the continuous
    ones at first order, by an added mass -B dt: about 0.3% at dt = D/40, B = 1, and more near
    a resonance (docs/vibration.md)."""
    if dt is None:
        return -omegas ** 2 + 1j * omegas * drag
    z = np.exp(1j * omegas * dt)
    return (z - 1) ** 2 / (z * dt * dt) + drag * (1 - z ** -2) / (2 * dt)


def linear_gains(scene: VibScene, state: StaticState, tenths: np.ndarray, drives: Drives, omegas, outputs,
                 drag: float = 1.0, dt: float | None = None) -> np.ndarray:
    """(len(omegas), len(outputs), 4) gains [g00, g01, g10, g11]; outputs are 0-based.
    ``dt``: model the authors' integrator at that step instead of the continuous equations.
    An unconverged or unstable static state gives nan: it has no response to report."""
    omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
    outputs = np.atleast_1d(np.asarray(outputs, dtype=np.int64))
    gains = np.full((omegas.size, outputs.size, 4), np.nan)
    if not state.converged:
        return gains
    tenths = np.ascontiguousarray(tenths, dtype=np.int64)
    response_kernel(state.q, scene.n, scene.diameter, scene.lx, scene.ly, scene.k(tenths), tenths,
                    scene.pair_rule, scene.reach, scene.slot, drives.indices(), dynamic_terms(omegas, float(drag), dt), outputs, gains)
    return gains


def dense_hessian(scene: VibScene, state: StaticState, tenths: np.ndarray) -> np.ndarray:
    tenths = np.ascontiguousarray(tenths, dtype=np.int64)
    m = scene.n_dof
    pairs = np.empty((MAX_PAIRS, 2), dtype=np.int64)
    n_pairs = kn.build_list(state.q, scene.n, scene.diameter, scene.lx, pairs)
    band = np.empty((m, scene.reach + 1))
    kn.hessian_band(state.q, band, scene.n, scene.diameter, scene.lx, scene.ly, scene.k(tenths), tenths,
                    scene.pair_rule, pairs, n_pairs, scene.slot)
    Hs = np.zeros((m, m))
    for t in range(scene.reach + 1):
        idx = np.arange(m - t)
        Hs[idx, idx + t] = band[idx, t]
        Hs[idx + t, idx] = band[idx, t]
    # back from slot order to particle order
    dof_slot = np.empty(m, dtype=np.int64)
    dof_slot[0::2] = 2 * scene.slot
    dof_slot[1::2] = 2 * scene.slot + 1
    return Hs[np.ix_(dof_slot, dof_slot)]


def clamped_modes(scene: VibScene, state: StaticState, tenths: np.ndarray, drives: Drives) -> np.ndarray:
    """Normal-mode angular frequencies with the three drives clamped (unit masses), ascending."""
    H = dense_hessian(scene, state, tenths)
    free = np.ones(scene.n_dof, dtype=bool)
    for d in drives.indices():
        free[2 * d] = free[2 * d + 1] = False
    lam = np.linalg.eigvalsh(H[np.ix_(free, free)])
    return np.sqrt(np.clip(lam, 0.0, None))


__all__ = ["linear_gains", "clamped_modes", "dense_hessian", "CASES"]
