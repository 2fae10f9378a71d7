"""A frictional load step as a static increment (qs_kernel, qs_newton), on md's state.

Converts between frictional_md's FrictionalState (q interleaved x, y per disk then the top wall,
springs per candidate pair) and the increment's unknowns (x, y, phi = R theta per disk, then the
top wall; springs per pair in an (n, n) table), and runs one load step: Newton on the increment
from the state before to the new load, the springs of the step's start carried, in ``substeps``
equal parts of the load change where asked (the point loads' change with it, where a load
case's step raises them too).
"""
from __future__ import annotations

import numpy as np

from granforce.dem.geometry.contacts import SKIN, build_pairs
from granforce.dem.friction.md import FrictionalState, contact_forces, inertia
from granforce.dem.jit import kernel
from granforce.dem.friction.qs_newton import solve_increment
from granforce.dem.status import CONVERGED

QS_MAX_ITER = 60
QS_MAX_MOVE = 2e-2    # D: the most any unknown moves in one Newton iteration
QS_SOFT = 1e-3        # a sliding contact's tangent in the Newton matrix: QS_SOFT k_t (qs_kernel)


@kernel
def _increments(q, pairs, count, xi_list, xiw0_in, fext_q0, fext_q, load0, load, substeps, k, radius, active, width, mu,
                mu_wall, kt_ratio, mindlin, tol_abs, max_iter, max_move, soft, guess, z, xi, xiw):
    n = radius.size
    m = 3 * n + 1
    for i in range(n):
        z[3 * i] = q[2 * i]
        z[3 * i + 1] = q[2 * i + 1]
        z[3 * i + 2] = 0.0
    z[3 * n] = q[2 * n]
    xi0 = np.zeros((n, n))
    for c in range(count):
        xi0[pairs[c, 0], pairs[c, 1]] = xi_list[c]
    xiw0 = xiw0_in.copy()
    fext = np.zeros(m)
    z0 = np.empty(m)
    iters = 0
    status = CONVERGED
    res = 0.0
    sliding = 0
    for s in range(1, substeps + 1):
        fext[3 * n] = -(load0 + (load - load0) * s / substeps)
        for i in range(n):
            # the point loads from the step's start to its end with the top wall's (the same bits
            # where they do not change)
            fext[3 * i] = fext_q0[2 * i] + (fext_q[2 * i] - fext_q0[2 * i]) * s / substeps
            fext[3 * i + 1] = fext_q0[2 * i + 1] + (fext_q[2 * i + 1] - fext_q0[2 * i + 1]) * s / substeps
        for i in range(n):
            z[3 * i + 2] = 0.0
        for a in range(m):
            z0[a] = z[a]
        if guess.size == m:
            # Newton starts from z0 + guess (the caller's predictor), z0 stays the increment's start
            for a in range(m):
                z[a] += guess[a] / substeps
        status, it, res, sliding = solve_increment(z, z0, k, radius, active, width, fext, mu, mu_wall, kt_ratio,
                                                   mindlin, xi0, xiw0, xi, xiw, tol_abs, max_iter, max_move, soft)
        iters += it
        if status != CONVERGED:
            break
        for a in range(n):
            for b in range(n):
                xi0[a, b] = xi[a, b]
        for a in range(n):
            for w in range(4):
                xiw0[a, w] = xiw[a, w]
    return status, iters, res, sliding


def qs_step(scene, k, friction, state: FrictionalState, load: float, tol_abs: float, substeps: int = 1,
            max_iter: int = QS_MAX_ITER, max_move: float = QS_MAX_MOVE, soft: float = QS_SOFT,
            guess: np.ndarray | None = None, points: np.ndarray | None = None):
    """One load step from ``state`` (at rest, in equilibrium at its own load) to ``load``, in
    ``substeps`` equal increments of the load; the point loads go from state.fext's to
    ``points`` ((2n,) or (2n+1,), interleaved like q) with it (None: the scene's, unchanged).
    Returns (status, iterations, residual, sliding, z, xi, xiw); ``state`` is not touched."""
    n = scene.n
    z = np.empty(3 * n + 1)
    xi = np.zeros((n, n))
    xiw = np.zeros((n, 4))
    status, iters, res, sliding = _increments(
        state.q, state.pairs, int(state.counts[0]), state.xi, state.xiw, scene.fext if points is None else state.fext,
        scene.fext if points is None else np.ascontiguousarray(points, dtype=float), state.load, float(load),
        int(substeps), k, scene.radius, scene.active, scene.width, friction.mu, friction.mu_wall, friction.kt_ratio,
        friction.mindlin, float(tol_abs), int(max_iter), float(max_move), float(soft),
        np.zeros(0) if guess is None else np.ascontiguousarray(guess, dtype=float), z, xi, xiw)
    return int(status), int(iters), float(res), int(sliding), z, xi, xiw


@kernel
def _store(z, xi, xiw, q, v, w, a_old, alpha_old, pairs, counts, ref, xi_list, xiw_state, fext, mass, inertia_,
           k, radius, active, width, mu, mu_wall, kt_ratio, mindlin):
    n = radius.size
    for i in range(n):
        q[2 * i] = z[3 * i]
        q[2 * i + 1] = z[3 * i + 1]
        w[i] = 0.0
    q[2 * n] = z[3 * n]
    for a in range(q.size):
        v[a] = 0.0
    count = build_pairs(q, radius, active, SKIN, pairs, ref)
    counts[0] = count
    for c in range(xi_list.size):
        xi_list[c] = 0.0
    for c in range(count):
        xi_list[c] = xi[pairs[c, 0], pairs[c, 1]]
    for i in range(n):
        for b in range(4):
            xiw_state[i, b] = xiw[i, b]
    f = np.empty(q.size)
    tau = np.empty(n)
    contact_forces(q, v, w, k, radius, active, pairs, count, width, fext, mu, mu_wall, kt_ratio, mindlin,
                   xi_list.copy(), xiw_state.copy(), 0.0, f, tau)
    for a in range(q.size):
        a_old[a] = f[a] / mass[a]
    for i in range(n):
        alpha_old[i] = tau[i] / inertia_[i]
    return count


def store(scene, k, friction, state: FrictionalState, z: np.ndarray, xi: np.ndarray, xiw: np.ndarray,
          inertia_: np.ndarray | None = None) -> None:
    """z and its springs into ``state``, at rest (v = w = 0), the candidate list rebuilt there and
    the accelerations md's next step starts from (state.fext must hold the load already)."""
    if inertia_ is None:
        inertia_ = inertia(scene)
    count = _store(z, xi, xiw, state.q, state.v, state.w, state.a_old, state.alpha_old, state.pairs, state.counts,
                   state.ref, state.xi, state.xiw, state.fext, scene.mass, inertia_, k, scene.radius, scene.active,
                   scene.width, friction.mu, friction.mu_wall, friction.kt_ratio, friction.mindlin)
    if count < 0:
        raise RuntimeError("candidate list overflowed storing a quasi-static state")
