"""Figures drawn the way the paper draws them. Matplotlib is imported lazily, with the Agg
backend, so nothing here needs a screen."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from granforce.plots.base import pyplot, save_figure

SOFT_COLOR = "#9ecae1"
STIFF_COLOR = "#08519c"
FORCE_COLOR = "#d62728"


# above this many disks a packing is drawn for its pattern, not its particles: no numbers, thinner
# lines, and the genome (in the output file) is not the title
LABELLED_UP_TO = 100


def draw_packing(ax, scene, q, genome, network=None, outputs=(), title: str | None = None, carried=None,
                 ringed=(), vmax=None, legend: bool = True):
    """Soft and stiff shades, contact lines as wide as their force, output particles outlined.
    With ``carried`` (per particle, e.g. the summed contact force / F_i) each disk is filled by
    the load it carries (soft disks hatched) and the particles in ``ringed`` get a ring; returns
    the colour mapping then. Disks and contacts are drawn as collections, so that a packing of
    thousands of disks draws in about a second; its lines thin as the packing grows."""
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Circle, Rectangle

    cmap = norm = None
    if carried is not None:
        import matplotlib as mpl

        cmap = mpl.colormaps["magma_r"]
        norm = mpl.colors.Normalize(0.0, vmax or float(np.max(carried)) or 1.0)

    n = scene.n
    x = q[0:2 * n:2]
    y = q[1:2 * n:2]
    wall = q[2 * n]
    thin = min(1.0, float(np.sqrt(23.0 / max(n, 1))))
    genome = np.asarray(genome)
    for stiff in (False, True):
        idx = [i for i in range(n) if scene.active[i] and bool(genome[i]) == stiff]
        if not idx:
            continue
        disks = [Circle((x[i], y[i]), scene.radius[i]) for i in idx]
        if carried is None:
            col = PatchCollection(disks, facecolor=STIFF_COLOR if stiff else SOFT_COLOR, edgecolor="white",
                                  lw=0.8 * thin, alpha=0.85)
        else:
            col = PatchCollection(disks, facecolor=[cmap(norm(carried[i])) for i in idx],
                                  edgecolor=STIFF_COLOR if stiff else SOFT_COLOR, lw=2.0 * thin,
                                  hatch=None if stiff else "...")
        ax.add_collection(col)
    if carried is not None and n <= LABELLED_UP_TO:
        from matplotlib import patheffects

        # white on a black outline reads on every fill of the colour map, on the soft disks'
        # dots and over the force lines, which is why it is drawn above them
        outline = [patheffects.withStroke(linewidth=2.2, foreground="black")]
        for i in np.flatnonzero(scene.active):
            ax.text(x[i], y[i] + 0.42 * scene.radius[i], str(i + 1), ha="center", va="center", fontsize=7,
                    color="white", fontweight="bold", path_effects=outline, zorder=9)
    for group, scale, color, lw, z in ((ringed, 1.12, "#2ca02c", 2.4, 7), (outputs, 0.97, "black", 2.2, 6)):
        rings = [Circle((x[i], y[i]), scene.radius[i] * scale) for i in group if scene.active[i]]
        if rings:
            ax.add_collection(PatchCollection(rings, facecolor="none", edgecolor=color, lw=lw * max(thin, 0.3),
                                              zorder=z))
    if network is not None and network.force.size:
        fmax = network.force.max()
        ends = np.where((network.j >= 0)[:, None], np.column_stack([x[np.maximum(network.j, 0)],
                                                                      y[np.maximum(network.j, 0)]]), network.point)
        segments = np.stack([np.column_stack([x[network.i], y[network.i]]), ends], axis=1)
        ax.add_collection(LineCollection(segments, colors=FORCE_COLOR, linewidths=(0.5 + 6.0 * network.force / fmax)
                                         * thin, capstyle="round", zorder=5))
    ax.add_patch(Rectangle((0, wall), scene.width, 0.12, color="0.3"))
    ax.plot([0, scene.width], [0, 0], color="k", lw=2)
    ax.plot([0, 0], [0, wall + 0.12], color="k", lw=2)
    ax.plot([scene.width, scene.width], [0, wall + 0.12], color="k", lw=2)
    ax.set_xlim(-0.1, scene.width + 0.1)
    ax.set_ylim(-0.1, wall + 0.3)
    ax.set_aspect("equal")
    ax.axis("off")
    if title:
        if len(title) > 60:
            title = f"{n} disks ({int(np.count_nonzero(genome[scene.active]))} stiff)"
        ax.set_title(title, fontsize=10)
    if legend:
        _packing_legend(ax, bool(len(outputs)), network is not None and network.force.size > 0, carried is not None,
                        bool(len(ringed)))
    return None if cmap is None else (cmap, norm)


def _packing_legend(ax, outputs: bool, forces: bool, by_load: bool = False, ringed: bool = False) -> None:
    """What the shades, the rings and the line widths mean, below the packing."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if by_load:
        handles = [Patch(facecolor="white", edgecolor=SOFT_COLOR, hatch="...", label="soft"),
                   Patch(facecolor="white", edgecolor=STIFF_COLOR, lw=2, label="stiff")]
    else:
        handles = [Patch(facecolor=SOFT_COLOR, label="soft"), Patch(facecolor=STIFF_COLOR, label="stiff")]
    if outputs:
        handles.append(Line2D([], [], ls="none", marker="o", ms=9, mfc="none", mec="black", mew=2,
                              label="output particle"))
    if ringed:
        handles.append(Line2D([], [], ls="none", marker="o", ms=10, mfc="none", mec="#2ca02c", mew=2.4,
                              label="objective's particle"))
    if forces:
        handles.append(Line2D([], [], color=FORCE_COLOR, lw=3, label="contact force (width ~ force)"))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=len(handles), fontsize=7,
              frameon=False, handlelength=1.5, columnspacing=1.0)


def _colorbar(fig, ax, mapping, label="load carried (sum of contact forces / $F_i$)"):
    import matplotlib as mpl

    cmap, norm = mapping
    fig.colorbar(mpl.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, fraction=0.04, pad=0.02, label=label)


def packing_figure(path: str | Path, scene, q, genome, network, forces, outputs=(), title=None, carried=None,
                   ringed=()):
    """The packing beside a bar chart of F_o,p / F_i (the paper's Figs. 4D, 5D, 5H); with
    ``carried`` the disks are coloured by the load they carry and ``ringed`` ones ringed."""
    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(9.5 if carried is not None else 8.5, 4.2),
                                 gridspec_kw={"width_ratios": [1.5, 1]})
    mapping = draw_packing(ax, scene, q, genome, network, outputs, title, carried, ringed)
    if mapping is not None:
        _colorbar(fig, ax, mapping)
    colors = ["black" if p in outputs else "0.6" for p in range(len(forces))]
    if len(forces) <= 12:
        bx.bar([f"$F_{{o,{p + 1}}}$" for p in range(len(forces))], forces, color=colors)
    else:
        # a long bottom row: bars against the particle's number, ticks where they fit
        bx.bar(np.arange(1, len(forces) + 1), forces, color=colors, width=1.0)
        bx.set_xlabel("bottom particle p")
    bx.set_ylabel("$F_{o,p}/F_i$")
    bx.set_ylim(0, max(0.6, float(np.max(forces)) * 1.15))
    save_figure(fig, path)


def sweep_figure(path, sweep, units=None):
    """F_o,p against F_i with the network changes marked (the paper's ESI S3)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    fi = sweep.loads
    for p in range(sweep.forces.shape[1]):
        ax.plot(fi, sweep.forces[:, p] * fi, marker=".", label=f"$F_{{o,{p + 1}}}$")
    for s in sweep.network_changed.nonzero()[0]:
        ax.axvline(fi[s], color="0.5", ls=":", lw=1)
    ax.set_xlabel("$F_i/(k_{soft} D^2)$")
    ax.set_ylabel("$F_{o,p}/(k_{soft} D^2)$")
    ax.legend(fontsize=8)
    ax.set_title(f"load sweep {sweep.genome} (dotted: contact network changed)", fontsize=9)
    save_figure(fig, path)


def ramp_figure(path, ramp, units=None):
    """F_o,p against F_i along a frictional ramp, in newtons where ``units`` are given, with
    the steps whose state has rearranged marked."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    scale = 1.0 if units is None else units.force_N(1.0)
    fi = ramp.loads * scale
    for p in range(ramp.forces.shape[1]):
        ax.plot(fi, ramp.forces[:, p] * fi, marker=".", label=f"$F_{{o,{p + 1}}}$")
    for s in np.flatnonzero(ramp.rearranged):
        ax.axvline(fi[s], color="0.5", ls=":", lw=1)
    unit = "N" if units is not None else "$k_{soft} D^2$"
    ax.set_xlabel(f"$F_i$ ({unit})")
    ax.set_ylabel(f"$F_{{o,p}}$ ({unit})")
    ax.legend(fontsize=8)
    fr = ramp.friction
    ax.set_title(f"ramp {ramp.genome}, mu {fr.mu:g}, mu_wall {fr.mu_wall:g} ({fr.tangential})"
                 " (dotted: rearranged)", fontsize=9)
    save_figure(fig, path)


def bench_figure(path, report):
    """Time per solve against error, log-log, one point per relaxer and tolerance."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.2))
    markers = {"newton": "o", "fire": "s", "md": "^", "static": "x"}
    for method in dict.fromkeys(r.method for r in report.rows):
        rows = [r for r in report.rows if r.method == method]
        ax.plot([max(r.max_error, 1e-16) for r in rows], [r.median_us for r in rows], marker=markers.get(method, "."),
                label=method)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("max |dF_o/F_i| against md (flagged patterns excluded)")
    ax.set_ylabel("median us per solve, one core")
    ax.legend()
    ax.set_title(f"speed against error, {report.n} genomes", fontsize=9)
    fig.tight_layout()   # the labels are placed in the final layout's display coordinates
    placed: list = []
    for (x, y), text in _tolerance_labels(report.rows):
        _place_label(fig, ax, x, y, text, placed)
    save_figure(fig, path)


def _tolerance_labels(rows) -> list:
    """One label per point: a relaxer's tolerances that land on the same spot (within 20% on
    both log axes, e.g. Newton's at its round-off floor) share it ("1e-10, 1e-12")."""
    labels: dict = {}
    for r in rows:
        x, y = max(r.max_error, 1e-16), r.median_us
        near = next((k for k in labels if k[2] == r.method and abs(np.log(k[0] / x)) < 0.18
                     and abs(np.log(k[1] / y)) < 0.18), None)
        labels.setdefault(near or (x, y, r.method), []).append(f"{r.tol:.0e}")
    return [(k[:2], ", ".join(v)) for k, v in labels.items()]


def _place_label(fig, ax, x, y, text, placed) -> None:
    """Beside its point, on the first side where it overlaps no label placed before."""
    renderer = fig.canvas.get_renderer()
    offsets = [(5, 4), (5, -10), (-5, 4), (-5, -10), (5, 12), (5, -18), (-5, 12), (-5, -18), (12, -3), (-12, -3)]
    for k, (dx, dy) in enumerate(offsets):
        ann = ax.annotate(text, (x, y), xytext=(dx, dy), textcoords="offset points", fontsize=6, alpha=0.8,
                          ha="left" if dx > 0 else "right")
        box = ann.get_window_extent(renderer)
        if not any(box.overlaps(b) for b in placed) or k == len(offsets) - 1:
            placed.append(box)
            return
        ann.remove()


def enumeration_histogram(path, enum, specs, certificates):
    """Each force objective over every pattern, the certified optimum marked (the paper's
    random-search histograms made exact)."""
    from granforce.design.exhaustive import objective_values

    values_histogram(path, [objective_values(spec, enum) for spec in specs], [s.name for s in specs], certificates,
                     f"all {enum.forces.shape[0]:,} patterns")


def values_histogram(path, columns, names, certificates, title: str):
    """One histogram an objective (``columns``: its value over the patterns, NaN where none),
    log scale, each certificate's optimum marked."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(columns), figsize=(4.5 * len(columns), 3.4), squeeze=False)
    for ax, v, name, cert in zip(axes[0], columns, names, certificates):
        v = v[np.isfinite(v)]
        # 200 bins for the 2^23 table; a few patterns a bin where there are only hundreds
        ax.hist(v, bins=int(np.clip(v.size // 4, 10, 200)), color="0.55")
        ax.axvline(cert.value, color="C3", lw=1.5, label=f"optimum {cert.value:.4f}")
        ax.set_yscale("log")
        ax.set_xlabel(name)
        ax.set_ylabel("patterns")
        ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=9)
    save_figure(fig, path)


def network_pair_figure(path, scene, states, titles, ringed=(), suptitle=None):
    """Force networks side by side on one colour scale (the paper's Fig. 1B-C): ``states`` is
    a list of (q, genome, network, carried)."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(states), figsize=(4.6 * len(states), 4.4), squeeze=False)
    vmax = max(float(np.max(c)) for _, _, _, c in states)
    mapping = None
    for k, (ax, (q, genome, network, carried), title) in enumerate(zip(axes[0], states, titles)):
        mapping = draw_packing(ax, scene, q, genome, network, (), title, carried, ringed, vmax=vmax, legend=k == 0)
    _colorbar(fig, list(axes[0]), mapping)
    if suptitle:
        fig.suptitle(suptitle, fontsize=10)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)


def sensitivity_figure(path, scene, q, genome, dk, objective: str, value: float, ringed=(), title: str = ""):
    """The packing, each disk coloured by dO/dk_p on a diverging scale centred on zero (stiff
    disks outlined dark, the objective's particles ringed, no derivative hatched grey). One
    collection of circles, so that thousands of disks draw as fast as a few."""
    import matplotlib as mpl
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    plt = pyplot()
    n = scene.n
    x, y, wall = q[0:2 * n:2], q[1:2 * n:2], q[2 * n]
    act = np.flatnonzero(scene.active)
    finite = np.isfinite(dk)
    top = float(np.max(np.abs(dk[finite]))) if finite.any() else 1.0
    norm = mpl.colors.TwoSlopeNorm(0.0, -top or -1.0, top or 1.0)
    cmap = mpl.colormaps["RdBu_r"]
    size = 4.0 + 4.0 * min(1.0, scene.width / 20.0)
    fig, ax = plt.subplots(figsize=(size * 1.25, size * wall / scene.width + 0.8))
    disks = PatchCollection([Circle((x[i], y[i]), scene.radius[i]) for i in act], cmap=cmap, norm=norm,
                            edgecolors=[STIFF_COLOR if genome[i] else "white" for i in act],
                            linewidths=max(0.2, 1.5 * min(1.0, 10.0 / np.sqrt(n))))
    disks.set_array(np.where(finite[act], dk[act], 0.0))
    ax.add_collection(disks)
    missing = [i for i in act if not finite[i]]
    if missing:
        ax.add_collection(PatchCollection([Circle((x[i], y[i]), scene.radius[i]) for i in missing],
                                          facecolor="0.85", hatch="///", edgecolor="0.5", linewidths=0.5))
    if len(ringed):
        ax.add_collection(PatchCollection([Circle((x[i], y[i]), scene.radius[i] * 1.1) for i in ringed],
                                          facecolor="none", edgecolor="#2ca02c", linewidths=2.0))
    ax.plot([0, scene.width, scene.width, 0, 0], [wall, wall, 0, 0, wall], color="k", lw=1.2)
    ax.set_xlim(-0.2, scene.width + 0.2)
    ax.set_ylim(-0.2, wall + 0.3)
    ax.set_aspect("equal")
    ax.axis("off")
    fig.colorbar(mpl.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, fraction=0.04, pad=0.02,
                 label=f"d{objective} / dk_p (k in units of k_soft)")
    ax.set_title((title + "\n" if title else "") + f"{objective} = {value:.6g}", fontsize=9)
    save_figure(fig, path)
