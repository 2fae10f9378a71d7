"""Figures of the switching cases: the front with the TOPSIS picks (the paper's Figs. 6A, 7A) and
the packings before and after a switch (Figs. 6B-D, 7B-D)."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from granforce.plots.base import pyplot, save_figure
from granforce.plots.packing import FORCE_COLOR, draw_packing

HEAT_COLOR = "#e6550d"
COOL_COLOR = "#3182bd"
_MARKERS = ("o", "s", "D", "^", "v", "P", "X")


def _w_label(w) -> str:
    return f"[{w[0]:g}, {w[1]:g}]"


def front_figure(path: str | Path, flips, values, picks: Sequence[tuple[tuple[float, float], int]],
                 force_name: str = "force", chosen=None, title: str | None = None,
                 others: Sequence[tuple[str, np.ndarray, np.ndarray]] = (), front_label: str = "front"):
    """Force objective against flips, with the solution TOPSIS picks for each W marked.

    ``picks`` holds (W, row) pairs; several W that pick the same row share one marker.
    ``others`` are extra fronts (label, flips, values) drawn as thin steps for comparison.
    """
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    f = np.asarray(flips)
    v = np.asarray(values)
    for k, (label, of, ov) in enumerate(others):
        o = np.argsort(of)
        ax.plot(np.asarray(of)[o], np.asarray(ov)[o], drawstyle="steps-post", lw=1, alpha=0.7,
                color=f"C{(k + 2) % 10}", label=label)
    o = np.argsort(f, kind="stable")
    ax.plot(f[o], v[o], "o", color="0.55", ms=5, label=front_label, zorder=3)
    by_row: dict[int, list] = {}
    for w, row in picks:
        ws = by_row.setdefault(row, [])
        if tuple(w) not in ws:
            ws.append(tuple(w))
    for k, (row, ws) in enumerate(sorted(by_row.items(), key=lambda kv: f[kv[0]])):
        is_chosen = chosen is not None and tuple(chosen) in ws
        ax.plot(f[row], v[row], _MARKERS[k % len(_MARKERS)], ms=12 if is_chosen else 10, mfc="none",
                mec=FORCE_COLOR if is_chosen else "black", mew=2.2 if is_chosen else 1.4, zorder=4,
                label="W = " + ", ".join(_w_label(w) for w in ws))
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("flips from the start")
    ax.set_ylabel(f"{force_name}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def pareto_figure(path: str | Path, values, names: Sequence[str], maximize: Sequence[bool],
                  picks: Sequence[tuple[tuple[float, float], int]], chosen=None, title: str | None = None):
    """A front of any two objectives, the first across and the second up, with the solution
    TOPSIS picks for each W marked (``picks``: (W, row) pairs, as in :func:`front_figure`)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    v = np.asarray(values, float)
    o = np.argsort(v[:, 0], kind="stable")
    ax.plot(v[o, 0], v[o, 1], "o", color="0.55", ms=5, label="front", zorder=3)
    by_row: dict[int, list] = {}
    for w, row in picks:
        ws = by_row.setdefault(int(row), [])
        if tuple(w) not in ws:
            ws.append(tuple(w))
    for k, (row, ws) in enumerate(sorted(by_row.items(), key=lambda kv: v[kv[0], 0])):
        is_chosen = chosen is not None and tuple(chosen) in ws
        ax.plot(v[row, 0], v[row, 1], _MARKERS[k % len(_MARKERS)], ms=12 if is_chosen else 10, mfc="none",
                mec=FORCE_COLOR if is_chosen else "black", mew=2.2 if is_chosen else 1.4, zorder=4,
                label="W = " + ", ".join(_w_label(w) for w in ws))
    ax.set_xlabel(f"{names[0]} ({'max' if maximize[0] else 'min'})")
    ax.set_ylabel(f"{names[1]} ({'max' if maximize[1] else 'min'})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _ring(ax, scene, q, particles, color):
    from matplotlib.patches import Circle

    for p in particles:
        i = p - 1
        ax.add_patch(Circle((q[2 * i], q[2 * i + 1]), scene.radius[i] * 0.8, facecolor="none", edgecolor=color,
                            lw=2.0, ls="--", zorder=6))


def switch_figure(path: str | Path, scene, plan, networks, outputs=(), titles=("before", "after")):
    """Before and after packings with the particles to heat (orange) and to cool (blue) ringed,
    and the bottom-wall forces F_o,p / F_i of both."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(12.5, 4.2), gridspec_kw={"width_ratios": [1.5, 1.5, 1.1]})
    for ax, q, genome, net, title in ((axes[0], plan.q_before, plan.start, networks[0], titles[0]),
                                      (axes[1], plan.q_after, plan.target, networks[1], titles[1])):
        g = np.frombuffer(genome.encode(), np.uint8) - ord("0")
        draw_packing(ax, scene, q, g, net, outputs, title)
    _ring(axes[0], scene, plan.q_before, plan.heat, HEAT_COLOR)
    _ring(axes[0], scene, plan.q_before, plan.cool, COOL_COLOR)
    bx = axes[2]
    nb = len(plan.forces_before)
    x = np.arange(nb)
    bx.bar(x - 0.2, plan.forces_before, 0.4, color="0.6", label="before")
    bx.bar(x + 0.2, plan.forces_after, 0.4, color="black", label="after")
    bx.set_xticks(x, [f"$F_{{o,{p + 1}}}$" for p in range(nb)])
    bx.set_ylabel("$F_{o,p}/F_i$")
    bx.set_ylim(0, max(0.6, float(np.max(np.r_[plan.forces_before, plan.forces_after])) * 1.15))
    bx.legend(fontsize=8)
    bx.set_title(f"heat {len(plan.heat)} (orange), cool {len(plan.cool)} (blue), {plan.energy_J:g} J", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _legs_end_to_end(legs):
    """(x, forces, molten, leg ends) of the legs one after the other: time where every leg has
    one (the thermal schedule), else step; a leg's step 0 is the step before's end, drawn once."""
    timed = all(leg.path[-1].time_s is not None for leg in legs)
    xs, forces, molten, ends, offset = [], [], [], [], 0.0
    for c, leg in enumerate(legs):
        path = leg.path if c == 0 else leg.path[1:]
        xs += [offset + (p.time_s if timed else p.step) for p in path]
        forces += [p.forces for p in path]
        molten += [p.molten for p in path]
        offset = xs[-1]
        ends.append(offset)
    has_molten = all(m is not None for m in molten)
    return timed, np.array(xs), np.stack(forces), np.stack(molten) if has_molten else None, ends


def in_place_figure(path: str | Path, legs, outputs=(), names: tuple | None = None):
    """F_o,p / F_i along a switch in place (granforce.design.in_place; ``legs``: one switch, or a
    cycle's legs end to end), against time where the schedule has it (thermal), else the step; the
    objective's particles (``outputs``, 0-based) bold; B assembled fresh as open circles at the
    first leg's end, so that a switch that ends elsewhere shows; dotted: the contact network
    changed, red: a step that ended on no minimum. Where the heat model gives molten fractions,
    those of the changing particles below, on the same axis. ``names``: the start's and the
    target's labels."""
    legs = tuple(legs) if isinstance(legs, (tuple, list)) else (legs,)
    first = legs[0]
    timed, x, forces, molten, ends = _legs_end_to_end(legs)
    plt = pyplot()
    rows = 2 if molten is not None else 1
    fig, axes = plt.subplots(rows, 1, figsize=(6.4, 4.2 + 2.2 * (rows - 1)), sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": [2, 1][:rows]})
    ax = axes[0, 0]
    n_first = len(first.path)
    for c, particle in enumerate(first.bottom):
        bold = int(particle) in set(outputs)
        line, = ax.plot(x, forces[:, c], marker="." if bold else None, lw=2.0 if bold else 1.0,
                        alpha=1.0 if bold or not len(outputs) else 0.55, label=f"$F_{{o,{particle + 1}}}$")
        ax.plot(x[n_first - 1], first.forces_fresh[c], "o", ms=9, mfc="none", mec=line.get_color(), mew=1.4)
    at = {}   # each leg's steps on the common axis
    for c, leg in enumerate(legs):
        base = 0 if c == 0 else n_first - 1 + sum(len(g.path) - 1 for g in legs[1:c])
        at.update({(c, p.step): x[base + p.step] for p in leg.path})
    for key, style, label in (("rearranged", dict(color="0.5", ls=":", lw=1), "contact network changed"),
                              ("failed", dict(color="red", lw=1.2), "no minimum reached")):
        spots = [at[(c, s)] for c, leg in enumerate(legs) for s in getattr(leg, key)]
        for k, s in enumerate(spots):
            ax.axvline(s, label=label if k == 0 else None, **style)
    for e in ends[:-1]:
        ax.axvline(e, color="black", lw=0.8, alpha=0.6)
    what = "time (s)" if timed else "step (stiffness moved from the start's to the target's)"
    ax.set_ylabel("$F_{o,p}/F_i$")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, title="o: target assembled fresh", title_fontsize=7, ncol=2)
    verdict = "the fresh state" if first.same_state else f"not the fresh state ({first.max_difference:.2g} $F_i$)"
    a, b = names or (first.start, first.target)
    cycles = f", {len(legs) // 2} cycles A-B-A (thin black: a leg's end)" if len(legs) > 1 else ""
    ax.set_title(f"in place {a} -> {b}\n{first.schedule} schedule{cycles}; ends on {verdict}", fontsize=8)
    if molten is not None:
        mx = axes[1, 0]
        changing = np.flatnonzero(np.ptp(molten, axis=0) > 0)
        for p in changing:
            mx.plot(x, molten[:, p], lw=1.0, label=f"{p + 1}")
        mx.set_ylabel("molten fraction")
        mx.set_ylim(-0.05, 1.05)
        mx.grid(alpha=0.3)
        if changing.size <= 12:
            mx.legend(fontsize=6, ncol=6, title="particle", title_fontsize=6)
    axes[-1, 0].set_xlabel(what)
    save_figure(fig, path)
