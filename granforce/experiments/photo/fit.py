"""Least-squares fit of the photoelastic model to one image: per contact f (and optionally the
force angle and the contact column), plus the fringe amplitude and background.

The intensity is periodic in f, so a local fit needs a start inside the right basin. A cold
start scans f contact by contact on a coarse grid (the amplitude and background solved linearly
for every candidate), then the joint fit polishes all parameters. Pixels closer to a contact
than where the fringes get denser than ``min_fringe_period`` are masked: there the camera
averages fringes the point-sampled model cannot follow (and real contacts are not points).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from granforce.experiments.photo.model import PhotoParams, model_jacobian_kernel, retardation, stress


@dataclass(frozen=True)
class FitOptions:
    surface: float
    contacts: tuple[float, ...]          # start (or fixed) contact columns
    fit_angles: bool = False
    fit_positions: bool = True
    fit_intensity: bool = True
    i0: float = 1.0                      # start (or fixed) amplitude, image units (0..1)
    background: float = 0.0
    depth: float | None = None           # rows below the surface used (default: to the image bottom)
    mask_radius: float = 4.0             # px, always masked around each contact
    min_fringe_period: float = 4.0       # px
    f_max: float = 600.0                 # px, top of the start grid
    free_min_f: float = 8.0              # px: below this a contact's angle and column stay fixed
    position_range: float = 10.0         # px: a fitted column further from its start fails the fit


@dataclass(frozen=True)
class PhotoFit:
    params: PhotoParams
    f_err: np.ndarray
    phi_err: np.ndarray
    x_err: np.ndarray
    i0_err: float
    background_err: float
    fractions: np.ndarray        # F_c / F_i: f_c over the sum of the vertical parts f cos(phi)
    fractions_err: np.ndarray
    residual_rms: float
    n_pixels: int
    success: bool
    message: str
    nfev: int
    warm: bool

    def forces(self, input_force: float) -> np.ndarray:
        return self.fractions * input_force


def mask_radius(f, opt: FitOptions) -> np.ndarray:
    """Radius around each contact inside which the fit ignores the image: a contact of strength
    f has fringes of period pi r^2 / f at distance r, finer than ``min_fringe_period`` inside."""
    return np.maximum(opt.mask_radius, np.sqrt(opt.min_fringe_period * np.maximum(np.asarray(f, float), 0.0) / np.pi))


def fit_mask(shape, fit: "PhotoFit", opt: FitOptions) -> np.ndarray:
    """Boolean image of the pixels the fit used (material rows within the depth, outside the masks)."""
    h, w = shape
    rows, cols = np.mgrid[0:h, 0:w].astype(float)
    keep = rows > np.floor(opt.surface)
    if opt.depth is not None:
        keep &= rows <= np.floor(opt.surface + opt.depth)
    for x, r in zip(fit.params.x, mask_radius(fit.params.f, opt)):
        keep &= (cols - x) ** 2 + (rows - opt.surface) ** 2 > r * r
    return keep


class _PhotoFitProblem:
    """Pixel set and parameter packing of one fit."""

    def __init__(self, image: np.ndarray, opt: FitOptions):
        self.opt = opt
        h, w = image.shape
        top = int(np.floor(opt.surface)) + 1
        bottom = h if opt.depth is None else min(h, int(np.floor(opt.surface + opt.depth)) + 1)
        rows, cols = np.mgrid[top:bottom, 0:w]
        self.rows_all = rows.ravel().astype(float)
        self.cols_all = cols.ravel().astype(float)
        self.y_all = image[top:bottom, :].ravel().astype(float)
        self.c = len(opt.contacts)
        self.x_start = np.asarray(opt.contacts, float)

    def select(self, x, f, stride: int = 1):
        """Pixels kept: not too close to any contact, optionally every ``stride``-th row/column."""
        opt = self.opt
        radius = mask_radius(f, opt)
        keep = np.ones(self.rows_all.size, bool)
        if stride > 1:
            keep &= (self.rows_all.astype(int) % stride == 0) & (self.cols_all.astype(int) % stride == 0)
        v = self.rows_all - opt.surface
        for k in range(self.c):
            keep &= (self.cols_all - x[k]) ** 2 + v ** 2 > radius[k] ** 2
        return keep, radius

    def free_set(self, f) -> np.ndarray:
        """Indices into the full vector f (c) | phi (c) | x (c) | i0, background that are fitted.
        A contact too weak to show fringes has no measurable angle or column: those stay put."""
        c, opt = self.c, self.opt
        strong = np.flatnonzero(np.asarray(f) >= opt.free_min_f)
        idx = [np.arange(c)]
        if opt.fit_angles:
            idx.append(c + strong)
        if opt.fit_positions:
            idx.append(2 * c + strong)
        if opt.fit_intensity:
            idx.append(np.array([3 * c, 3 * c + 1]))
        return np.concatenate(idx).astype(np.int64)

    def split(self, full):
        c = self.c
        return full[:c], full[c:2 * c], full[2 * c:3 * c], float(full[3 * c]), float(full[3 * c + 1])


def _linear_amplitude(s: np.ndarray, y: np.ndarray):
    """Best i0 >= 0 and background of y ~ background + i0 s for each row of s; and their SSR."""
    m = y.size
    sm = s.mean(-1, keepdims=True)
    ym = y.mean()
    ds = s - sm
    var = (ds * ds).sum(-1)
    cov = (ds * (y - ym)).sum(-1)
    syy = ((y - ym) ** 2).sum()
    ok = (var > 1e-12 * m) & (cov > 0)
    amp = np.where(ok, cov / np.where(ok, var, 1.0), 0.0)
    ssr = np.where(ok, syy - cov * amp, syy)
    return amp, ym - amp * sm[..., 0], ssr


def _pixel_mean_sin2(delta, grad):
    """sin^2(delta) averaged over a pixel across which delta changes by ``grad`` (per pixel):
    1/2 - 1/2 cos(2 delta) sinc. Where fringes are finer than the pixels this tends to the mean
    grey a camera records, so candidates with many fringes cannot fit noise by aliasing."""
    return 0.5 - 0.5 * np.cos(2.0 * delta) * np.sinc(grad / np.pi)


def grid_grid(f_max: float) -> np.ndarray:
    """Candidate f values; the spacing grows like sqrt(f) because a contact of force f is seen
    down to a radius ~ sqrt(f), where the intensity is periodic in f with period ~ pi r."""
    out = [0.0]
    while out[-1] < f_max:
        out.append(out[-1] + max(1.0, 0.8 * np.sqrt(out[-1])))
    return np.array(out)


def _grid_start(prob: _PhotoFitProblem, phi: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Coordinate descent over a grid of f on every other pixel, three sweeps, the brightest
    contact first so that its fringe tails are modelled before a weak neighbour's window is
    scanned. The amplitude and background start from the image's extreme percentiles and are
    re-solved after each sweep."""
    opt = prob.opt
    x = prob.x_start
    c = prob.c
    f = np.zeros(c)
    keep, _ = prob.select(x, np.zeros(c), stride=2)
    cols, rows, y = prob.cols_all[keep], prob.rows_all[keep], prob.y_all[keep]
    order = np.argsort(x)
    edges = np.concatenate([[-np.inf], (x[order][1:] + x[order][:-1]) / 2, [np.inf]])
    grid = grid_grid(opt.f_max)
    v_all = rows - opt.surface
    r2_all = (cols[None, :] - x[:, None]) ** 2 + v_all[None, :] ** 2   # (c, m)
    windows = {k: (cols > edges[rank]) & (cols <= edges[rank + 1]) for rank, k in enumerate(order)}
    by_contrast = sorted(range(c), key=lambda k: -float(np.std(y[windows[k]])) if windows[k].any() else 0.0)
    lo, hi = np.percentile(y, [0.5, 99.5])
    amp_bg = (max(hi - lo, 1e-6), lo)
    for _sweep in range(3):
        for k in by_contrast:
            win = windows[k]
            cw, rw, yw = cols[win], rows[win], y[win]
            others = PhotoParams(np.where(np.arange(c) == k, 0.0, f), x, phi)
            sxx, syy, sxy = stress(cw, rw, others, opt.surface)
            r2 = r2_all[:, win]
            grad0 = np.delete(f, k) @ np.delete(1.0 / r2, k, axis=0) if c > 1 else 0.0
            u = cw - x[k]
            v = rw - opt.surface
            wgt = 1.0 / (r2[k] * r2[k])
            g = u * np.sin(phi[k]) + v * np.cos(phi[k])
            ga, gb = -g * wgt * (u * u - v * v), -g * wgt * u * v
            a = (sxx - syy)[None, :] + grid[:, None] * ga[None, :]
            b = sxy[None, :] + grid[:, None] * gb[None, :]
            grad = grad0 + grid[:, None] / r2[k][None, :]
            s = _pixel_mean_sin2(np.sqrt(a * a + 4 * b * b), grad)
            ssr = ((yw[None, :] - amp_bg[1] - amp_bg[0] * s) ** 2).sum(-1)
            f[k] = grid[int(np.argmin(ssr))]
        # one amplitude and background for the whole image, so that a window without fringes
        # cannot trade a faint amplitude for a large force
        amp_bg = _global_amplitude(prob, cols, rows, y, f, x, phi, r2_all)
    return f, amp_bg[0], amp_bg[1]


def _global_amplitude(prob, cols, rows, y, f, x, phi, r2_all):
    delta = retardation(cols, rows, PhotoParams(f, x, phi), prob.opt.surface)
    s = _pixel_mean_sin2(delta, f @ (1.0 / r2_all))
    amp, bg, _ = _linear_amplitude(s[None, :], y)
    if amp[0] > 0:
        return float(amp[0]), float(bg[0])
    return prob.opt.i0, prob.opt.background


def _least_squares(prob: _PhotoFitProblem, full0: np.ndarray):
    """Levenberg-Marquardt (MINPACK) on the free parameters. Bounds are not needed, and MINPACK
    does its own QR: the LAPACK SVD of the bounded solvers is slow when BLAS threads compete."""
    opt = prob.opt
    f0, _, x0, _, _ = prob.split(full0)
    free = prob.free_set(f0)
    keep, radius = prob.select(x0, f0)
    cols, rows, y = prob.cols_all[keep], prob.rows_all[keep], prob.y_all[keep]
    c = prob.c
    cache = {}

    def evaluate(theta):
        key = theta.tobytes()
        if key not in cache:
            cache.clear()
            full = full0.copy()
            full[free] = theta
            model = np.empty(y.size)
            J = np.empty((y.size, 3 * c + 2))
            model_jacobian_kernel(cols, rows, full[:c].copy(), full[c:2 * c].copy(), full[2 * c:3 * c].copy(),
                                   full[3 * c], full[3 * c + 1], float(opt.surface), True, True, True, model, J)
            cache[key] = (model - y, J[:, free])
        return cache[key]

    res = least_squares(lambda t: evaluate(t)[0], full0[free], jac=lambda t: evaluate(t)[1], method="lm",
                        x_scale="jac", xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=100)
    full = full0.copy()
    full[free] = res.x
    return res, full, free, int(keep.sum()), radius


def _covariance(res, free, n_full: int, n_pix: int) -> np.ndarray:
    """Gauss-Newton covariance s^2 (J^T J)^-1 of the free parameters, zero for the fixed ones."""
    J = res.jac
    dof = max(n_pix - J.shape[1], 1)
    cov = np.zeros((n_full, n_full))
    cov[np.ix_(free, free)] = np.linalg.pinv(J.T @ J) * (2.0 * res.cost / dof)
    return cov


def fit_image(image: np.ndarray, opt: FitOptions, start: PhotoFit | None = None) -> PhotoFit:
    """Fit one grey image (floats, 0..1). ``start``: a previous frame's fit to warm-start from."""
    image = np.asarray(image, float)
    if image.ndim != 2:
        raise ValueError(f"expected a 2-D grey image, got shape {image.shape}")
    prob = _PhotoFitProblem(image, opt)
    c = prob.c
    phi = np.zeros(c)
    x = prob.x_start.copy()
    if start is not None:
        p = start.params
        f, i0, bg = p.f.copy(), p.i0, p.background
        if opt.fit_positions:
            x = p.x.copy()
        if opt.fit_angles:
            phi = p.phi.copy()
    else:
        f, i0, bg = _grid_start(prob, phi)
    if not opt.fit_intensity:
        i0, bg = opt.i0, opt.background
    full = np.concatenate([f, phi, x, [i0, bg]])
    res, full, free, n_pix, radius = _least_squares(prob, full)
    # the mask follows the fitted forces: refit once if it should have been wider, i.e. the fit
    # used fringes finer than about 3 px (a narrower mask only wastes a few pixels)
    f, _, x, _, _ = prob.split(full)
    if np.any(mask_radius(f, opt) > 1.15 * radius + 0.5):
        res, full, free, n_pix, radius = _least_squares(prob, full)
    f, phi, x, i0, bg = prob.split(full)
    rms = float(np.sqrt(2.0 * res.cost / max(n_pix, 1)))
    cov = _covariance(res, free, full.size, n_pix)
    e_f, e_phi, e_x, e_i0, e_bg = prob.split(np.sqrt(np.clip(np.diag(cov), 0, None)))
    fractions, frac_err = _fractions(f, phi, cov)
    moved = np.abs(x - prob.x_start)
    ok = bool(res.success) and np.all(moved <= opt.position_range) and np.all(np.isfinite(full))
    message = str(res.message) if moved.max() <= opt.position_range else (
        f"contact {int(moved.argmax()) + 1} moved {moved.max():.1f} px from its start column (limit {opt.position_range:g})")
    if opt.fit_intensity and not i0 > 5.0 * e_i0:
        # no fringes stand out of the noise: f is then anything at all
        ok = False
        message = f"no fringe pattern: the fitted amplitude I0 = {i0:.3g} ± {e_i0:.2g} is not significant"
    fit = PhotoFit(PhotoParams(f.copy(), x.copy(), phi.copy(), i0, bg), e_f.copy(), e_phi.copy(), e_x.copy(),
                   e_i0, e_bg, fractions, frac_err, rms, n_pix, ok, message, int(res.nfev), start is not None)
    if start is not None and (rms > 1.3 * start.residual_rms or not ok):
        # the forces jumped out of the previous frame's basin: a cold start may do better
        cold = fit_image(image, opt, None)
        if cold.residual_rms < fit.residual_rms:
            return cold
    return fit


def _fractions(f, phi, cov):
    """F_c / F_i = f_c / sum_k f_k cos(phi_k): the vertical parts carry the input force; errors
    by linear propagation of the fit covariance."""
    c = f.size
    cosp = np.cos(phi)
    S = float((f * cosp).sum())
    if S <= 0:
        return np.full(c, np.nan), np.full(c, np.nan)
    frac = f / S
    n = cov.shape[0]
    G = np.zeros((c, n))
    G[:, :c] = np.eye(c) / S - np.outer(f, cosp) / S**2
    G[:, c:2 * c] = np.outer(f, f * np.sin(phi)) / S**2   # zero rows of cov where angles are fixed
    var = np.einsum("ij,jk,ik->i", G, cov, G)
    return frac, np.sqrt(np.clip(var, 0, None))


def fit_frames(frames, opt: FitOptions, warm: bool = True):
    """Fit a sequence of images; each warm-starts from the fit of the one before."""
    prev = None
    for img in frames:
        fit = fit_image(img, opt, prev if warm else None)
        prev = fit
        yield fit
