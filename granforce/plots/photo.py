"""Figures of the photoelastic fit: measured, fitted and residual images side by side."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from granforce.plots.base import pyplot
from granforce.experiments.photo.model import render


def fit_panel(path: str | Path, image: np.ndarray, fit, opt, title: str = "", series=None) -> None:
    """Measured | fitted | residual of one frame (grey where the fit ignores the image);
    ``series`` (frames x contacts of f) adds a panel of f through a video."""
    from granforce.experiments.photo.fit import fit_mask

    plt = pyplot()
    surface = opt.surface
    model = render(image.shape, fit.params, surface)
    resid = np.where(fit_mask(image.shape, fit, opt), image - model, np.nan)
    n = 4 if series is not None and len(series) > 1 else 3
    aspect = image.shape[0] / image.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(7.5, n * (7.5 * aspect + 0.6) + 0.3))
    vmax = float(max(image.max(), model.max()))
    for ax, data, name in zip(axes, (image, model, resid), ("measured", "fitted", "residual")):
        if name == "residual":
            lim = float(np.nanpercentile(np.abs(resid), 99.9)) if np.isfinite(resid).any() else 1.0
            cmap = plt.get_cmap("RdBu_r").with_extremes(bad="0.75")
            im = ax.imshow(data, cmap=cmap, vmin=-lim, vmax=lim, interpolation="nearest")
            fig.colorbar(im, ax=ax, fraction=0.025, pad=0.01)
            ax.set_title(f"residual (rms {fit.residual_rms:.4f}; grey: not fitted)", fontsize=9)
        else:
            ax.imshow(data, cmap="gray", vmin=0, vmax=vmax, interpolation="nearest")
            ax.set_title(name, fontsize=9)
        ax.axhline(surface, color="tab:orange", lw=0.6)
        ax.plot(fit.params.x, np.full(fit.params.n_contacts, surface), "v", color="tab:orange", ms=4)
        ax.set_xticks([])
        ax.set_yticks([])
    for k, (x, fr) in enumerate(zip(fit.params.x, fit.fractions)):
        axes[1].text(x, image.shape[0] - 4, f"F/F$_i$ = {fr:.3f}", color="tab:orange", ha="center", va="bottom", fontsize=7)
    if n == 4:
        ax = axes[3]
        series = np.asarray(series)
        for k in range(series.shape[1]):
            ax.plot(np.arange(len(series)), series[:, k], marker=".", label=f"contact {k + 1}")
        ax.set_xlabel("frame")
        ax.set_ylabel("f (px)")
        ax.legend(fontsize=7, ncol=series.shape[1])
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def fringe_figure(path: str | Path, f: float = 400.0, angles_deg=(0.0, 20.0), orders: int = 4) -> None:
    """Single contacts with the fringe circles of the intensity law drawn over the rendered
    image: dark fringes (solid) of diameter f/(n pi), bright ones (dashed) of f/((n - 1/2) pi),
    each through the contact with its diameter along the force."""
    from granforce.experiments.photo.model import PhotoParams

    plt = pyplot()
    h, w = 150, 300
    fig, axes = plt.subplots(1, len(angles_deg), figsize=(4.2 * len(angles_deg), 2.5))
    t = np.linspace(0, 2 * np.pi, 400)
    for ax, a in zip(np.atleast_1d(axes), angles_deg):
        phi = np.deg2rad(a)
        x0, y0 = w / 2, 8.0
        img = render((h, w), PhotoParams([f], [x0], phi, 1.0, 0.0), y0, supersample=3)
        ax.imshow(img, cmap="gray", interpolation="nearest")
        for n in range(1, orders + 1):
            for order, style, color in ((n, "-", "tab:red"), (n - 0.5, "--", "tab:cyan")):
                D = f / (order * np.pi)
                cx, cy = x0 + D / 2 * np.sin(phi), y0 + D / 2 * np.cos(phi)
                xs, ys = cx + D / 2 * np.cos(t), cy + D / 2 * np.sin(t)
                keep = ys > y0
                ax.plot(np.where(keep, xs, np.nan), np.where(keep, ys, np.nan), style, color=color, lw=0.7)
        ax.set_xlim(0, w - 1)
        ax.set_ylim(h - 1, 0)
        ax.set_title(f"f = {f:g} px, force at {a:g}° from the normal", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
