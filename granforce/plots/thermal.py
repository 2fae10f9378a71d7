"""Figures of the heat model: a packing coloured by its steady temperatures, temperatures
against time (a transient, a switch, the ESI S1 test), and a fit against its logs."""
from __future__ import annotations

import numpy as np

from granforce.plots.base import pyplot, save_figure
from granforce.plots.packing import STIFF_COLOR


def _limits(ax, params) -> None:
    ax.axhline(params.melt_C, color="0.2", lw=0.8, ls="--", label=f"melting point {params.melt_C:g} C")
    ax.axhspan(params.melt_C - params.margin_C, params.melt_C + params.margin_C, color="0.85", zorder=0,
               label=f"margin +/- {params.margin_C:g} C")


def hold_figure(path, scene, q, genome, held, params, title: str = "") -> None:
    """Each disk filled by its steady temperature, its heater's setting written on it."""
    import matplotlib as mpl
    from matplotlib.patches import Circle, Rectangle

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.2, 5.0))
    temps = held.temperatures_C
    norm = mpl.colors.Normalize(params.ambient_C, max(float(np.max(temps)), params.melt_C + params.margin_C))
    cmap = mpl.colormaps["inferno"]
    n = scene.n
    x, y, wall = q[0:2 * n:2], q[1:2 * n:2], q[2 * n]
    for i in range(n):
        if not scene.active[i]:
            continue
        ax.add_patch(Circle((x[i], y[i]), scene.radius[i], facecolor=cmap(norm(temps[i])),
                            edgecolor=STIFF_COLOR if genome[i] else "white", lw=2.0 if genome[i] else 0.8,
                            hatch=None if genome[i] else ".."))
        if held.heaters_W[i] > 0:
            ax.text(x[i], y[i], f"{held.heaters_W[i]:.2f} W", ha="center", va="center", fontsize=6,
                    color="white" if norm(temps[i]) < 0.6 else "black")
    if held.limiting is not None:
        p = held.limiting
        ax.add_patch(Circle((x[p], y[p]), scene.radius[p] * 1.08, fill=False, edgecolor="#2ca02c", lw=2.5))
    ax.add_patch(Rectangle((0, 0), scene.width, wall, fill=False, edgecolor="0.3", lw=1.0))
    ax.set_xlim(-0.2, scene.width + 0.2)
    ax.set_ylim(-0.2, wall + 0.3)
    ax.set_aspect("equal")
    ax.axis("off")
    sm = mpl.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=ax, fraction=0.04, pad=0.02, label="steady temperature (C)")
    state = (f"held with {held.power_W:.2f} W in all" if held.holdable
             else f"cannot be held: particle {held.limiting + 1} (ringed)")
    ax.set_title(_fitted_title(title, genome) + state, fontsize=9)
    save_figure(fig, path)


# characters of a genome title that fit across the figure at the title's size
TITLE_WIDTH = 46


def _fitted_title(title: str, genome) -> str:
    # a genome of a large scene is wider than the figure: wrapped onto a few lines, or, past
    # those, said in words (the output file holds the genome itself)
    if not title:
        return ""
    if len(title) <= TITLE_WIDTH:
        return title + "\n"
    if len(title) <= 3 * TITLE_WIDTH:
        return "\n".join(title[i:i + TITLE_WIDTH] for i in range(0, len(title), TITLE_WIDTH)) + "\n"
    stiff = int(np.count_nonzero(genome))
    return f"a pattern of {len(title)} particles, {stiff} stiff\n"


def transient_figure(path, runs, params, highlight=(), title: str = "") -> None:
    """Temperature against time of every particle, one panel per run (label, Transient);
    particles in ``highlight`` (0-based) drawn bold and named."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(runs), figsize=(4.6 * len(runs), 3.6), squeeze=False, sharey=True)
    for ax, (label, tr) in zip(axes[0], runs):
        t = tr.times_s / 60.0
        for p in range(tr.temperatures_C.shape[1]):
            if p in highlight:
                continue
            ax.plot(t, tr.temperatures_C[:, p], color="0.6", lw=0.7)
        for c, p in enumerate(highlight):
            ax.plot(t, tr.temperatures_C[:, p], lw=2.0, color=f"C{c}", label=f"particle {p + 1}")
        _limits(ax, params)
        ax.set_xlabel("time (min)")
        ax.set_title(label, fontsize=9)
    axes[0][0].set_ylabel("temperature (C)")
    axes[0][0].legend(fontsize=7, loc="lower right")
    if title:
        fig.suptitle(title, fontsize=10)
    save_figure(fig, path)


def switch_heat_figure(path, plan, params, heat, cool, stay) -> None:
    """A switch in time: the particles heated, let cool and meant to stay stiff."""
    plt = pyplot()
    tr = plan.transient
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    t = tr.times_s / 60.0
    for group, color, what in ((heat, "#d62728", "heated"), (cool, "#1f77b4", "let cool"),
                               (stay, "0.55", "stays stiff")):
        for c, p in enumerate(group):
            ax.plot(t, tr.temperatures_C[:, p], color=color, lw=1.2, label=what if c == 0 else None)
    rest = [p for p in range(tr.temperatures_C.shape[1]) if p not in (*heat, *cool, *stay)]
    for c, p in enumerate(rest):
        ax.plot(t, tr.temperatures_C[:, p], color="#ff9896", lw=0.8, ls=":", label="stays soft" if c == 0 else None)
    _limits(ax, params)
    ax.set_xlabel("time (min)")
    ax.set_ylabel("temperature (C)")
    steps = "; ".join(f"{g['heat']} at {g['power_W']:g} W" for g in plan.schedule.describe()) or "nothing to heat"
    ax.set_title(f"switch: {plan.duration_s:.0f} s, {plan.energy_J:.0f} J ({steps})", fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    save_figure(fig, path)


def fit_figure(path, fit, logs) -> None:
    """Every logged temperature (points) against the fitted model (lines), one panel per log."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(logs), figsize=(4.8 * len(logs), 3.6), squeeze=False)
    for ax, log, pred in zip(axes[0], logs, fit.predictions):
        t = log.times_s / 60.0
        for c, p in enumerate(log.logged):
            ax.plot(t, log.temperatures_C[:, c], ".", ms=2.5, color=f"C{c % 10}", alpha=0.6)
            ax.plot(t, pred[:, c], "-", lw=1.2, color=f"C{c % 10}", label=f"particle {p + 1}")
        ax.set_xlabel("time (min)")
        ax.set_ylabel("temperature (C)")
        ax.set_title(f"{log.source}: rms {fit.residual_C[log.source]:.3f} C", fontsize=8)
        ax.legend(fontsize=7)
    fig.suptitle("fit-thermal: " + ", ".join(f"{k} = {fit.values[k]:.4g} +/- {fit.errors[k]:.2g}" for k in fit.keys),
                 fontsize=8)
    save_figure(fig, path)
