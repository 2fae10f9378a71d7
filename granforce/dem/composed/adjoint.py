"""The sensitivity of one contact force of a composed scene's static state to every particle's
stiffness and radius, by the adjoint of the equilibrium (docs/gates.md, "Gradient design").

At equilibrium f(q, p) = 0, so dq/dp = H^-1 df/dp and dF/dp = dF/dp|_q + lambda . df/dp|_q with
H lambda = dF/dq: one solve with the Hessian for all 2n parameters. The partial derivatives at
fixed q are central differences of the compiled force and output kernels (each a microsecond
call), h relative to the value; their error, O(h^2) ~ 1e-10 relative, is far below that of the
state's own tolerance. Rattlers and a periodic shift are left out of H as in the solve.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.composed import kernels as kn
from granforce.dem.composed.scene import ComposedScene
from granforce.dem.composed.static import ComposedState, free_dofs, pair_list, system

H_REL = 1e-6


def _output(scene, q, k, key, radius, a, b):
    return kn.output_force(q, k, key, radius, scene.law_code, scene.rule_code, scene.periodic, scene.width,
                           scene.free_top, scene.height if scene.height is not None else 0.0, a, b)


def _forces(scene, q, k, key, radius, pairs, n_pairs, fext):
    f = np.empty(q.size)
    kn.forces(q, f, k, key, radius, scene.active, pairs, n_pairs, scene.law_code, scene.rule_code, scene.periodic,
              scene.width, scene.free_top, scene.height if scene.height is not None else 0.0, fext)
    return f


def contact_sensitivity(scene: ComposedScene, state: ComposedState, k: np.ndarray, a: int, b: int,
                        key: np.ndarray | None = None) -> tuple[float, np.ndarray, np.ndarray]:
    """(F, dF/dk (n,), dF/dR (n,)) of the contact of disk ``a`` with ``b`` (a disk, or a wall's
    code -1 - w) in ``state``."""
    k = np.asarray(k, dtype=np.float64)
    key = k if key is None else np.asarray(key, dtype=np.float64)
    radius = scene.radius
    q = state.q
    pairs, n_pairs, _ = pair_list(scene, q, np.empty((max(8 * scene.n, 16), 2), dtype=np.int64))
    F = _output(scene, q, k, key, radius, a, b)
    dofs = free_dofs(scene)
    _, H, _, solve, _ = system(scene, q, k, key, pairs, n_pairs, dofs)
    idx = np.flatnonzero(solve)
    dF_dq = np.zeros(q.size)
    for i in idx:
        h = H_REL * max(1.0, abs(q[i]))
        up, down = q.copy(), q.copy()
        up[i] += h
        down[i] -= h
        dF_dq[i] = (_output(scene, up, k, key, radius, a, b) - _output(scene, down, k, key, radius, a, b)) / (2 * h)
    lam = np.zeros(q.size)
    if idx.size:
        sub = H[np.ix_(idx, idx)]
        try:
            lam[idx] = np.linalg.solve(sub, dF_dq[idx])
        except np.linalg.LinAlgError:
            # a neutrally stable state (zero_modes > 0): the response along a zero mode is not
            # set by the equilibrium; the least-norm adjoint leaves it out
            lam[idx] = np.linalg.lstsq(sub, dF_dq[idx], rcond=None)[0]
    key_follows_k = key is k
    fext = scene.fext   # built once: a property that allocates, called 4n times below

    def perturbed(which, j, h):
        if which == "k":
            kk = k.copy()
            kk[j] += h
            return kk, (kk if key_follows_k else key), radius
        rr = radius.copy()
        rr[j] += h
        return k, key, rr

    grads = []
    for which, values in (("k", k), ("radius", radius)):
        out = np.zeros(scene.n)
        for j in np.flatnonzero(scene.active):
            h = H_REL * values[j]
            up, down = perturbed(which, j, h), perturbed(which, j, -h)
            dF = (_output(scene, q, *up, a, b) - _output(scene, q, *down, a, b)) / (2 * h)
            df = (_forces(scene, q, *up, pairs, n_pairs, fext)
                  - _forces(scene, q, *down, pairs, n_pairs, fext)) / (2 * h)
            out[j] = dF + lam[idx] @ df[idx]
        grads.append(out)
    return float(F), grads[0], grads[1]
