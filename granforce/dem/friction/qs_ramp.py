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
from granforce.dem.friction.qs_sparse import solve_increment_sparse
from granforce.dem.status import CONVERGED, STALLED

QS_MAX_ITER = 60
QS_MAX_MOVE = 2e-2    # D: the most any unknown moves in one Newton iteration
# from SPARSE_FROM disks: a soft packing's top wall travels up to a diameter in a load step, which
# 0.02 D an iteration made the first ten or so iterations of a step (the 1,000-disk ramp: 1,768
# iterations at 0.05 D for 2,165 at 0.02, the same rearrangements, 13% less CPU)
QS_MAX_MOVE_LARGE = 5e-2
QS_SOFT = 1e-3        # a sliding contact's tangent in the Newton matrix: QS_SOFT k_t (qs_kernel)
# from this many disks the increment's Newton is the sparse one (qs_sparse) on md's candidate
# list: the dense one's every-pair assembly and (3n + 1)^2 matrix grow as n^2. The two cross
# near 150 (the 100-disk file's 8-step ramp: dense 0.34 s, sparse 0.64 s; 250 disks, 6 steps:
# 4.1 s and 2.9 s, md's share included, the same steps and states to 6e-10 F_i)
SPARSE_FROM = 150
LIST_REBUILDS = 4   # an increment's candidate list rebuilt at most this often (_sparse_step)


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
            max_iter: int = QS_MAX_ITER, max_move: float | None = None, soft: float = QS_SOFT,
            guess: np.ndarray | None = None, points: np.ndarray | None = None):
    """One load step from ``state`` (at rest, in equilibrium at its own load) to ``load``, in
    ``substeps`` equal increments of the load; the point loads go from state.fext's to
    ``points`` ((2n,) or (2n+1,), interleaved like q) with it (None: the scene's, unchanged).
    Returns (status, iterations, residual, sliding, z, xi, xiw); ``state`` is not touched."""
    n = scene.n
    if max_move is None:
        max_move = QS_MAX_MOVE if n < SPARSE_FROM else QS_MAX_MOVE_LARGE
    if n >= SPARSE_FROM:
        return _sparse_step(scene, k, friction, state, load, tol_abs, substeps, max_iter, max_move, soft, guess, points)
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


def _positions(z: np.ndarray, n: int) -> np.ndarray:
    """The increment's unknowns as md's q (x, y per disk, then the top wall)."""
    q = np.empty(2 * n + 1)
    q[0:2 * n:2] = z[0:3 * n:3]
    q[1:2 * n:2] = z[1:3 * n:3]
    q[2 * n] = z[3 * n]
    return q


def _candidates(scene, q: np.ndarray, skin: float, capacity: int) -> np.ndarray:
    pairs = np.empty((capacity, 2), np.int64)
    count = build_pairs(q, scene.radius, scene.active, skin, pairs, np.empty_like(q))
    if count < 0:
        raise RuntimeError("candidate list overflowed in a quasi-static increment")
    return pairs[:count]


def _keys(pairs: np.ndarray, n: int) -> np.ndarray:
    return pairs[:, 0] * n + pairs[:, 1]


def _sparse_step(scene, k, friction, state: FrictionalState, load, tol_abs, substeps, max_iter, max_move, soft,
                 guess, points):
    """_increments with the sparse Newton on a candidate list: the same unknowns, the same
    substeps of the load and the point loads, the same predictor. The list starts as md's
    (every pair within (R_i + R_j)(1 + SKIN)). A soft packing can travel further in one load
    step than that list covers, so each converged substep is checked for a touching pair the
    list lacks; where there is one, the list is rebuilt at the result (a new pair's spring 0,
    as it was open at the increment's start) and Newton continues from there."""
    n = scene.n
    m = 3 * n + 1
    capacity = state.pairs.shape[0]
    pairs = state.pairs[:int(state.counts[0])].copy()
    xi0 = state.xi[:pairs.shape[0]].copy()
    xiw0 = state.xiw.copy()
    z = np.empty(m)
    z[0:3 * n:3] = state.q[0:2 * n:2]
    z[1:3 * n:3] = state.q[1:2 * n:2]
    z[3 * n] = state.q[2 * n]
    fext_start = scene.fext if points is None else state.fext
    fext_end = scene.fext if points is None else np.ascontiguousarray(points, dtype=float)
    fext = np.zeros(m)
    iters, status, res, sliding = 0, CONVERGED, 0.0, 0
    xi, xiw = xi0, xiw0
    for s in range(1, int(substeps) + 1):
        frac = s / substeps
        fext[3 * n] = -(state.load + (float(load) - state.load) * frac)
        fext[0:3 * n:3] = fext_start[0:2 * n:2] + (fext_end[0:2 * n:2] - fext_start[0:2 * n:2]) * frac
        fext[1:3 * n:3] = fext_start[1:2 * n:2] + (fext_end[1:2 * n:2] - fext_start[1:2 * n:2]) * frac
        z[2:3 * n:3] = 0.0
        z0 = z.copy()
        if guess is not None:
            z += np.asarray(guess, dtype=float) / substeps
        for _ in range(LIST_REBUILDS + 1):
            solved = pairs   # the list xi belongs to
            status, it, res, sliding, xi, xiw = solve_increment_sparse(
                z, z0, k, scene.radius, scene.active, scene.width, fext, friction.mu, friction.mu_wall,
                friction.kt_ratio, friction.mindlin, pairs, pairs.shape[0], xi0, xiw0, float(tol_abs),
                int(max_iter), float(max_move), float(soft))
            iters += it
            if status != CONVERGED:
                break
            q = _positions(z, n)
            listed = _keys(pairs, n)   # sorted: build_pairs lists (i, j) in order
            if np.isin(_keys(_candidates(scene, q, 0.0, capacity), n), listed).all():
                break
            # a pair the list lacks touches at the result: the list of the result, and on
            fresh = _candidates(scene, q, SKIN, capacity)
            wanted = _keys(fresh, n)
            where = np.minimum(np.searchsorted(listed, wanted), pairs.shape[0] - 1)
            known = listed[where] == wanted
            xi0 = np.where(known, xi0[where], 0.0)
            pairs = fresh
            status = STALLED
        if status != CONVERGED:
            break
        xi0, xiw0 = xi.copy(), xiw.copy()
    table = np.zeros((n, n))
    table[solved[:, 0], solved[:, 1]] = xi
    return int(status), int(iters), float(res), int(sliding), z, table, np.ascontiguousarray(xiw)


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
