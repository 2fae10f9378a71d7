"""The photoelastic forward model against theory: fringe circles of the intensity law, Flamant's
equilibrium and free surface, and an independent slow superposition of rotated stress tensors."""
from __future__ import annotations

import numpy as np
import pytest

from granforce.experiments.photo.model import PhotoParams, model_jacobian_kernel, intensity, render, retardation, stress


def _minima(profile: np.ndarray) -> list[float]:
    """Sub-pixel positions of the interior local minima (parabola through three samples)."""
    out = []
    for i in range(1, profile.size - 1):
        a, b, c = profile[i - 1], profile[i], profile[i + 1]
        if b < a and b <= c:
            out.append(i + 0.5 * (a - c) / (a - 2 * b + c))
    return out


def test_dark_and_bright_fringes_have_the_diameters_of_the_intensity_law():
    # I = i0 sin^2(f sin(theta)/r): the n-th dark fringe is a circle tangent to the surface at
    # the contact with diameter f/(n pi); the n-th bright one has diameter f/((n - 1/2) pi).
    # (f large enough that the fringes measured span many pixels)
    f, x0 = 1000.0, 2.0
    img = render((400, 5), PhotoParams([f], [x0], 0.0, 1.0, 0.0), surface=0.0)
    column = img[:, int(x0)]  # straight below the contact, where the diameter is measured
    dark = sorted(_minima(column), reverse=True)[:4]
    np.testing.assert_allclose(dark, [f / (n * np.pi) for n in (1, 2, 3, 4)], atol=0.03)
    bright = sorted(_minima(-column), reverse=True)[:3]  # the first bright one (636 px) lies below the image
    np.testing.assert_allclose(bright, [f / ((n - 0.5) * np.pi) for n in (2, 3, 4)], atol=0.03)


@pytest.mark.parametrize("phi", [0.0, 0.35, -0.6])
def test_fringes_are_circles_through_the_contact_along_the_force(phi):
    # with the force tilted by phi the circle of diameter D = f/(order pi) has its centre at
    # contact + D/2 (sin phi, cos phi): dark (order n) and bright (order n - 1/2) all round it
    f, x0, y0 = 240.0, 50.0, 5.0
    p = PhotoParams([f], [x0], phi, 0.7, 0.1)
    t = np.linspace(0.05, 2 * np.pi - 0.05, 400)
    for order, expect in ((1, 0.1), (2, 0.1), (0.5, 0.8), (1.5, 0.8)):
        D = f / (order * np.pi)
        cx, cy = x0 + D / 2 * np.sin(phi), y0 + D / 2 * np.cos(phi)
        cols, rows = cx + D / 2 * np.cos(t), cy + D / 2 * np.sin(t)
        inside = rows > y0 + 1e-9
        np.testing.assert_allclose(intensity(cols[inside], rows[inside], p, y0), expect, atol=1e-9)


@pytest.mark.parametrize("phi", [0.0, 0.4])
def test_stress_balances_the_point_force(phi):
    # traction on any semicircle around the contact sums to minus the applied force; in the
    # phase units of the model the force is (pi/2) f (sin phi, cos phi)
    f, x0, y0 = 150.0, 0.0, 0.0
    p = PhotoParams([f], [x0], phi)
    for rho in (3.0, 40.0):
        th = np.linspace(0.0, np.pi, 20001)
        n = np.stack([np.cos(th), np.sin(th)])
        sxx, syy, sxy = stress(x0 + rho * n[0], y0 + rho * n[1], p, y0)
        tx = sxx * n[0] + sxy * n[1]
        ty = sxy * n[0] + syy * n[1]
        total = np.array([np.trapezoid(tx, th), np.trapezoid(ty, th)]) * rho
        np.testing.assert_allclose(total, -np.pi / 2 * f * np.array([np.sin(phi), np.cos(phi)]), atol=1e-6 * f)


def test_surface_is_traction_free_and_stress_is_divergence_free():
    p = PhotoParams([120.0, 60.0], [30.0, 95.0], [0.2, -0.3])
    u = np.array([5.0, 50.0, 70.0, 140.0])
    sxx, syy, sxy = stress(u, np.zeros_like(u), p, 0.0)
    np.testing.assert_allclose(syy, 0.0, atol=1e-12)
    np.testing.assert_allclose(sxy, 0.0, atol=1e-12)
    rng = np.random.default_rng(3)
    c, r = rng.uniform(0, 130, 50), rng.uniform(8, 90, 50)
    h = 1e-4

    def d(comp, dc, dr):
        plus = stress(c + dc, r + dr, p, 0.0)[comp]
        minus = stress(c - dc, r - dr, p, 0.0)[comp]
        return (plus - minus) / (2 * h)

    div_x = d(0, h, 0) + d(2, 0, h)
    div_y = d(2, h, 0) + d(1, 0, h)
    scale = np.abs(d(0, h, 0)) + np.abs(d(2, 0, h)) + np.abs(d(1, 0, h))
    assert np.max(np.abs(div_x) / scale) < 1e-5
    assert np.max(np.abs(div_y) / scale) < 1e-5


def _slow_retardation(col, row, f, x, phi, surface):
    """Independent superposition: each contact's Flamant stress diag(sigma_rr, 0) in its polar
    frame, rotated into image axes, summed, then the eigenvalue difference."""
    total = np.zeros((2, 2))
    for fk, xk, pk in zip(f, x, phi):
        u, v = col - xk, row - surface
        r = np.hypot(u, v)
        theta = np.arctan2(v, u)                     # angle from the surface
        sigma_rr = -fk * np.sin(theta + pk) / r      # the issue's |...| without the modulus
        R = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
        total += R @ np.diag([sigma_rr, 0.0]) @ R.T
    lo, hi = np.linalg.eigvalsh(total)
    return hi - lo


def test_superposition_matches_a_slow_tensor_sum():
    f = np.array([80.0, 200.0, 30.0])
    x = np.array([60.0, 170.0, 280.0])
    phi = np.array([0.1, -0.25, 0.4])
    rng = np.random.default_rng(0)
    cols, rows = rng.uniform(0, 340, 300), rng.uniform(10.5, 150, 300)
    fast = retardation(cols, rows, PhotoParams(f, x, phi), 10.0)
    slow = np.array([_slow_retardation(c, r, f, x, phi, 10.0) for c, r in zip(cols, rows)])
    np.testing.assert_allclose(fast, slow, rtol=1e-10, atol=1e-12)
    # a single contact reduces to the scalar law |f sin(theta + phi)| / r
    one = retardation(cols, rows, PhotoParams(f[:1], x[:1], phi[:1]), 10.0)
    theta = np.arctan2(rows - 10.0, cols - x[0])
    np.testing.assert_allclose(one, np.abs(f[0] * np.sin(theta + phi[0])) / np.hypot(cols - x[0], rows - 10.0),
                               rtol=1e-10)


def test_kernel_jacobian_matches_finite_differences_of_the_numpy_model():
    rng = np.random.default_rng(1)
    cols, rows = rng.uniform(0, 600, 400), rng.uniform(12, 150, 400)
    f, phi, x = np.array([100.0, 220.0, 35.0]), np.array([0.1, -0.2, 0.3]), np.array([100.0, 300.0, 450.0])
    i0, bg, surf = 0.8, 0.05, 10.0
    model = np.empty(cols.size)
    J = np.empty((cols.size, 11))
    model_jacobian_kernel(cols, rows, f, phi, x, i0, bg, surf, True, True, True, model, J)
    np.testing.assert_allclose(model, intensity(cols, rows, PhotoParams(f, x, phi, i0, bg), surf), atol=1e-12)
    theta = np.concatenate([f, phi, x, [i0, bg]])

    def numpy_model(t):
        return intensity(cols, rows, PhotoParams(t[:3], t[6:9], t[3:6], t[9], t[10]), surf)

    for k in range(theta.size):
        h = 1e-6 * max(1.0, abs(theta[k]))
        tp, tm = theta.copy(), theta.copy()
        tp[k] += h
        tm[k] -= h
        num = (numpy_model(tp) - numpy_model(tm)) / (2 * h)
        assert np.max(np.abs(num - J[:, k])) <= 1e-5 * max(np.max(np.abs(num)), 1e-3), k
