"""An independent, slow solver of a frictionless static scene for the tests: the energy written
out in numpy over every pair and wall (no candidate list, no kernels of granforce), its
gradient by hand, minimised by scipy (L-BFGS, then a root of the gradient to round-off).

Laws (granforce.dem.laws.normal's documented forms, written again here from the formulas):
hertz E = (2/5) c d^2.5 with c = k_eff sqrt(R_eff) (pair) or k_i sqrt(R_i) (wall); harmonic
E = 0.5 k (d / D)^2 (pair, D = R_i + R_j) or 0.5 k (d / R)^2 (wall); linear E = 0.5 k d^2.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import minimize, root


def _pair_k(k, rule, key):
    kij = k[:, None] * k[None, :] / (k[:, None] + k[None, :])
    if rule == "equal_same":
        kij = np.where(key[:, None] == key[None, :], k[:, None] * np.ones_like(kij), kij)
    return kij


def _law(law, d, kk, rr_pair, scale_len):
    """energy and dE/dd of contacts at overlaps d (>0 where in contact)."""
    d = np.where(d > 0, d, 0.0)
    if law == "hertz":
        c = kk * np.sqrt(rr_pair)
        return 0.4 * c * d ** 2.5, c * d ** 1.5
    if law == "harmonic":
        kd = kk / scale_len ** 2
        return 0.5 * kd * d * d, kd * d
    return 0.5 * kk * d * d, kk * d


def energy_and_gradient(q, *, radius, k, law, rule="series", key=None, periodic=False, width, height=None,
                        load=0.0, points=None):
    """E(q) and dE/dq, q = (x0, y0, ..., [top wall y under a free top])."""
    n = radius.size
    key = k if key is None else key
    x = q[0:2 * n:2]
    y = q[1:2 * n:2]
    free = height is None
    top = q[2 * n] if free else height
    dx = x[None, :] - x[:, None]
    if periodic:
        dx = dx - np.rint(dx / width) * width
    dy = y[None, :] - y[:, None]
    r = np.sqrt(dx * dx + dy * dy) + np.eye(n)
    s = radius[:, None] + radius[None, :]
    iu = np.triu(np.ones((n, n), dtype=bool), 1)
    d = np.where(iu, s - r, 0.0)
    reduced = radius[:, None] * radius[None, :] / s
    e_pair, f_pair = _law(law, d, _pair_k(k, rule, key), reduced, s)
    grad = np.zeros_like(q)
    # dE/dx_j = dE/dd * dd/dr * dr/dx_j = f (-1) dx / r (for j the second of the pair)
    gx = -f_pair * dx / r
    gy = -f_pair * dy / r
    grad[0:2 * n:2] += gx.sum(axis=0) - gx.sum(axis=1)
    grad[1:2 * n:2] += gy.sum(axis=0) - gy.sum(axis=1)
    energy = e_pair.sum()
    walls = [(radius - y, 1, -1.0)]   # (overlap, coordinate, d(overlap)/d coordinate)
    walls.append((y + radius - top, 1, 1.0))
    if not periodic:
        walls += [(radius - x, 0, -1.0), (x + radius - width, 0, 1.0)]
    for w, (dw, axis, sign) in enumerate(walls):
        e, f = _law(law, dw, k, radius, radius)
        energy += e.sum()
        grad[axis:2 * n:2] += sign * f
        if free and w == 1:
            grad[2 * n] -= f.sum()
    if free:
        energy += load * top
        grad[2 * n] += load
    if points is not None:
        energy -= float(np.sum(points.reshape(-1) * q[:2 * n]))
        grad[:2 * n] -= points.reshape(-1)
    return energy, grad


def minimise(q0, **scene):
    """The energy minimum reached from q0: L-BFGS, then the gradient's root (hybr) from there.
    Returns (q, max |gradient|)."""
    fun = lambda q: energy_and_gradient(q, **scene)   # noqa: E731
    first = minimize(fun, q0, jac=True, method="L-BFGS-B", options={"maxiter": 100000, "gtol": 1e-13, "ftol": 0})
    polished = root(lambda q: fun(q)[1], first.x, method="hybr", options={"xtol": 1e-15})
    q = polished.x if np.max(np.abs(fun(polished.x)[1])) < np.max(np.abs(fun(first.x)[1])) else first.x
    return q, float(np.max(np.abs(fun(q)[1])))


def wall_force(q, radius, k, law, wall, *, width=None, height=None):
    """Each disk's force on the bottom (wall 'bottom') of a solved state."""
    n = radius.size
    y = q[1:2 * n:2]
    assert wall == "bottom"
    d = radius - y
    return _law(law, d, k, radius, radius)[1]
