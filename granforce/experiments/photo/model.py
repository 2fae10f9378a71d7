"""Forward model of the photoelastic boundary: Flamant point forces on an elastic half-plane,
superposed as stress tensors and seen between crossed circular polarisers.

Image coordinates: ``col`` grows to the right, ``row`` grows downwards, the material fills the
rows below ``surface`` (``v = row - surface > 0``). A contact at column ``x`` presses with a force
at angle ``phi`` from the surface normal (positive: towards larger columns).

Everything is in the "phase" units of the intensity law: for a single contact the retardation
is ``f |sin(theta + phi)| / r`` with ``f = 2 t K F / lambda`` (a length, here in pixels), so the
stress tensor of contact c is ``s = -f_c (n . d_c) / r n n^T`` with ``n`` the unit vector from the
contact and ``d_c = (sin phi, cos phi)`` the force direction. Superposing tensors (not the scalar
retardations) is what makes overlapping fringe patterns right.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit


@dataclass(frozen=True)
class PhotoParams:
    """Parameters of one image: per contact ``f`` (px), ``phi`` (rad), ``x`` (column), and the
    shared fringe amplitude ``i0`` (the I0^2 of the intensity law) and ``background``."""

    f: np.ndarray
    x: np.ndarray
    phi: np.ndarray = field(default=None)
    i0: float = 1.0
    background: float = 0.0

    def __post_init__(self):
        f = np.atleast_1d(np.asarray(self.f, float))
        object.__setattr__(self, "f", f)
        object.__setattr__(self, "x", np.broadcast_to(np.asarray(self.x, float), f.shape).copy())
        phi = np.zeros_like(f) if self.phi is None else np.broadcast_to(np.asarray(self.phi, float), f.shape).copy()
        object.__setattr__(self, "phi", phi)

    @property
    def n_contacts(self) -> int:
        return self.f.size


def _geometry(cols, rows, x, surface):
    """u (c, m), v (m,), 1/r^4 (c, m) of every pixel seen from every contact."""
    u = cols[None, :] - x[:, None]
    v = rows - surface
    r2 = u * u + v * v
    with np.errstate(divide="ignore"):
        w = np.where(r2 > 0, 1.0 / (r2 * r2), 0.0)
    return u, v, r2, w


def stress(cols, rows, params: PhotoParams, surface: float):
    """Scaled stress tensor (s_xx, s_yy, s_xy) at pixel centres (flat arrays), in phase units."""
    cols = np.asarray(cols, float)
    rows = np.asarray(rows, float)
    u, v, _, w = _geometry(cols, rows, params.x, surface)
    g = u * np.sin(params.phi)[:, None] + v * np.cos(params.phi)[:, None]
    k = -params.f[:, None] * g * w
    return (k * u * u).sum(0), (k * v * v).sum(0), (k * u * v).sum(0)


def retardation(cols, rows, params: PhotoParams, surface: float) -> np.ndarray:
    """Principal stress difference in phase units: the argument of sin^2 in the intensity law."""
    sxx, syy, sxy = stress(cols, rows, params, surface)
    return np.sqrt((sxx - syy) ** 2 + 4.0 * sxy * sxy)


def intensity(cols, rows, params: PhotoParams, surface: float) -> np.ndarray:
    """I = i0 sin^2(Delta) + background inside the material, background above its surface."""
    rows = np.asarray(rows, float)
    delta = retardation(cols, rows, params, surface)
    inside = rows > surface
    return params.background + params.i0 * np.where(inside, np.sin(delta) ** 2, 0.0)


def render(shape: tuple[int, int], params: PhotoParams, surface: float, supersample: int = 1) -> np.ndarray:
    """Model image of ``shape`` (rows, cols); ``supersample`` > 1 averages sub-pixel samples, as a
    camera pixel integrates light over its area."""
    h, w = shape
    s = int(supersample)
    offs = (np.arange(s) + 0.5) / s - 0.5
    rr = (np.arange(h)[:, None] + offs[None, :]).ravel()
    cc = (np.arange(w)[:, None] + offs[None, :]).ravel()
    R, C = np.meshgrid(rr, cc, indexing="ij")
    img = intensity(C.ravel(), R.ravel(), params, surface).reshape(h * s, w * s)
    return img.reshape(h, s, w, s).mean(axis=(1, 3))


def fringe_diameter(f: float, order: float) -> float:
    """Diameter of the fringe circle of one contact where the retardation is ``order * pi``:
    dark fringes at order 1, 2, ...; bright ones at 1/2, 3/2, ... (r = f sin(theta + phi)/(order pi))."""
    return f / (order * np.pi)


def model_and_jacobian(cols, rows, f, phi, x, i0, background, surface, want=("f", "phi", "x")):
    """Intensity at pixel centres and its derivatives with respect to f, phi and x of every
    contact (each (c, m)) and to i0 and background (each (m,)). Analytic, because finite
    differences would cost one model evaluation per parameter per iteration."""
    u, v, r2, w = _geometry(cols, rows, x, surface)
    sp = np.sin(phi)[:, None]
    cp = np.cos(phi)[:, None]
    g = u * sp + v * cp
    P = u * u - v * v
    Q = u * v
    ga = -g * w * P  # d a_c / d f_c
    gb = -g * w * Q
    a = (f[:, None] * ga).sum(0)
    b = (f[:, None] * gb).sum(0)
    delta = np.sqrt(a * a + 4.0 * b * b)
    sin_d = np.sin(delta)
    model = background + i0 * sin_d * sin_d
    # dI/dp = i0 sin(2 delta)/delta (a da/dp + 4 b db/dp); sin(2x)/x -> 2 at x = 0
    pref = i0 * 2.0 * np.sinc(2.0 * delta / np.pi)
    out = {"model": model, "i0": sin_d * sin_d, "background": np.ones_like(model)}
    if "f" in want:
        out["f"] = pref * (a * ga + 4.0 * b * gb)
    if "phi" in want:
        h = u * cp - v * sp
        fw = f[:, None] * w
        out["phi"] = pref * (a * (-fw * h * P) + 4.0 * b * (-fw * h * Q))
    if "x" in want:
        fw = f[:, None] * w
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_r2 = np.where(r2 > 0, 1.0 / r2, 0.0)
        da_du = -fw * (sp * P + 2.0 * g * u - 4.0 * g * P * u * inv_r2)
        db_du = -fw * (sp * Q + g * v - 4.0 * g * Q * u * inv_r2)
        out["x"] = -pref * (a * da_du + 4.0 * b * db_du)  # d/dx = -d/du
    return out


@njit(cache=True)
def model_jacobian_kernel(cols, rows, f, phi, x, i0, background, surface, fit_angles, fit_positions,
                           fit_intensity, model, jac):
    """The same derivatives as ``model_and_jacobian`` in one pass over the pixels, written
    straight into the Jacobian's final column layout: f | phi | x | i0, background."""
    m = cols.size
    c = f.size
    sp = np.sin(phi)
    cp = np.cos(phi)
    ga = np.empty(c)
    gb = np.empty(c)
    pa = np.empty(c)
    pb = np.empty(c)
    xa = np.empty(c)
    xb = np.empty(c)
    for p in range(m):
        v = rows[p] - surface
        a = 0.0
        b = 0.0
        for k in range(c):
            u = cols[p] - x[k]
            r2 = u * u + v * v
            if r2 <= 0.0:
                ga[k] = gb[k] = pa[k] = pb[k] = xa[k] = xb[k] = 0.0
                continue
            w = 1.0 / (r2 * r2)
            g = u * sp[k] + v * cp[k]
            P = u * u - v * v
            Q = u * v
            ga[k] = -g * w * P
            gb[k] = -g * w * Q
            a += f[k] * ga[k]
            b += f[k] * gb[k]
            fw = f[k] * w
            h = u * cp[k] - v * sp[k]
            pa[k] = -fw * h * P
            pb[k] = -fw * h * Q
            xa[k] = fw * (sp[k] * P + 2.0 * g * u - 4.0 * g * P * u / r2)   # d a / d x = -d a / d u
            xb[k] = fw * (sp[k] * Q + g * v - 4.0 * g * Q * u / r2)
        delta = np.sqrt(a * a + 4.0 * b * b)
        s = np.sin(delta)
        model[p] = background + i0 * s * s
        pref = i0 * 2.0 if delta < 1e-12 else i0 * np.sin(2.0 * delta) / delta
        col = 0
        for k in range(c):
            jac[p, col + k] = pref * (a * ga[k] + 4.0 * b * gb[k])
        col += c
        if fit_angles:
            for k in range(c):
                jac[p, col + k] = pref * (a * pa[k] + 4.0 * b * pb[k])
            col += c
        if fit_positions:
            for k in range(c):
                jac[p, col + k] = pref * (a * xa[k] + 4.0 * b * xb[k])
            col += c
        if fit_intensity:
            jac[p, col] = s * s
            jac[p, col + 1] = 1.0
