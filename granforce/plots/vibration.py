"""Figures of the vibration scene: gains against frequency with the clamped-drive modes
marked (GECCO 2023 Fig. 7), and the packing coloured by gain in each case (their Fig. 8)."""
from __future__ import annotations

import numpy as np

from granforce.plots.base import pyplot

CASE_LABELS = ("00", "01", "10", "11")


def gains_vs_frequency(path, vib, output_index: int = 0, published=None) -> None:
    """g_ab(w) at one output; modes as vertical ticks. ``published``: optional (omegas, (F, 4))."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:red")
    for c in range(4):
        ax.plot(vib.omegas, vib.gains[:, output_index, c], "-o", ms=3, color=colors[c], label=f"in = {CASE_LABELS[c]}")
        if published is not None:
            ax.plot(published[0], published[1][:, c], "x", color=colors[c], ms=5)
    top = np.nanmax(vib.gains[:, output_index, :]) if np.isfinite(vib.gains).any() else 1.0
    for w in vib.modes:
        if vib.omegas.min() <= w <= vib.omegas.max():
            ax.axvline(w, color="grey", lw=0.6, alpha=0.5, zorder=0)
    ax.set_xlabel(r"drive frequency $\omega$")
    ax.set_ylabel("gain |X_out| / sum |X_drive|")
    ax.set_ylim(0, 1.1 * top)
    title = f"output {vib.outputs[output_index] + 1}, {vib.method}; grey: modes with the drives clamped"
    if published is not None:
        title += "; x: published"
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8, ncol=4)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def packing_by_gain(path, scene, vib, omega_index: int = 0) -> None:
    """Four panels (cases 00..11): every output disk coloured by its gain, drives marked."""
    plt = pyplot()
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    q = vib.state.q
    x, y = q[0::2] % scene.lx, q[1::2]
    r = scene.diameter / 2
    g = vib.gains[omega_index]
    vmax = float(np.nanmax(g)) if np.isfinite(g).any() else 1.0
    fig, axes = plt.subplots(1, 4, figsize=(12, 2.9), layout="constrained")
    cmap = plt.get_cmap("viridis")
    d = vib.drives
    for c, ax in enumerate(axes):
        value = {int(o): g[j, c] for j, o in enumerate(vib.outputs)}
        patches, colors = [], []
        for i in range(scene.n):
            patches.append(Circle((x[i], y[i]), r))
            colors.append(cmap(value[i] / vmax) if i in value else (0.85, 0.85, 0.85, 1.0))
        ax.add_collection(PatchCollection(patches, facecolors=colors, edgecolors="k", linewidths=0.5))
        bits = (0, 0) if c == 0 else ((0, 1) if c == 1 else ((1, 0) if c == 2 else (1, 1)))
        for p, label in ((d.source, "S"), (d.in1, f"A={bits[0]}"), (d.in2, f"B={bits[1]}")):
            ax.text(x[p], y[p], label, ha="center", va="center", fontsize=7, color="k")
        ax.set_xlim(-r, scene.lx + r)
        ax.set_ylim(0, scene.ly)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"case {CASE_LABELS[c]}, $\\omega$ = {vib.omegas[omega_index]:g}", fontsize=9)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, vmax))
    fig.colorbar(sm, ax=axes, shrink=0.9, label=f"gain ({vib.method})")
    fig.savefig(path, dpi=130)
    plt.close(fig)
