"""Figures of the experiments against the simulation: the paper's Fig. 4E (compare) and the
same along the experiment's ramp with friction (compare --config)."""
from __future__ import annotations

import numpy as np

from granforce.plots.base import pyplot, save_figure


def compare_figure(path, rows: list[PackingComparison], threshold: float) -> None:
    """Fig. 4E: F_o,3 against F_i, measured (with error bands) and simulated; inset O_exp
    against O_sim with the identity line."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.0, 5.2))
    colors = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e"]
    for k, r in enumerate(rows):
        col = colors[k % len(colors)]
        c = r.curve
        ax.fill_between(c.fi, c.fo - c.err, c.fo + c.err, color=col, alpha=0.18, lw=0)
        ax.plot(c.fi, c.fo, "o", ms=3, color=col, label=f"{r.packing.name}: experiment")
        xs = np.linspace(threshold, c.fi.max(), 20)
        ax.plot(xs, r.exp.slope * xs + r.exp.intercept, "-", color=col, lw=1.2)
        if r.sweep_fo3.size:
            ok = np.isfinite(r.sweep_fo3)
            ax.plot(r.sweep_loads_N[ok], r.sweep_fo3[ok] * r.sweep_loads_N[ok], "--", color=col, lw=1.2,
                    label=f"{r.packing.name}: simulation (load sweep)")
            ch = r.sweep_changed & ok
            ax.plot(r.sweep_loads_N[ch], r.sweep_fo3[ch] * r.sweep_loads_N[ch], "x", color=col, ms=6)
        xs = np.linspace(0, c.fi.max(), 2)
        ax.plot(xs, r.o_sim * xs, ":", color=col, lw=1.0)
    ax.axvline(threshold, color="0.6", lw=0.8, ls="-.")
    ax.set_xlabel("input force $F_i$ (N)")
    ax.set_ylabel("middle output force $F_{o,3}$ (N)")
    ax.set_xlim(0, None)
    ax.set_ylim(0, None)
    ax.legend(fontsize=6.5, loc="lower right")
    ax.set_title("dots: experiment; solid: slope fit above %g N; dashed: load sweep (x: network change);\n"
                 "dotted: small-load O0_sim x F_i" % threshold, fontsize=7.5)
    ins = ax.inset_axes([0.09, 0.56, 0.27, 0.34])
    top = max(max(r.o_sim for r in rows), max(r.exp.slope for r in rows), max(r.packing.o_sim_paper for r in rows)) * 1.15
    ins.plot([0, top], [0, top], color="0.5", lw=0.8)
    for k, r in enumerate(rows):
        col = colors[k % len(colors)]
        ins.errorbar(r.o_sim, r.exp.slope, yerr=r.exp.slope_err, fmt="o", color=col, ms=4, capsize=2)
        ins.plot(r.packing.o_sim_paper, r.packing.o_exp_paper, "s", mfc="none", color=col, ms=4)
    ins.set_xlim(0, top)
    ins.set_ylim(0, top)
    ins.set_xlabel("$O_{sim}$", fontsize=7, labelpad=1)
    ins.set_ylabel("$O_{exp}$", fontsize=7, labelpad=1)
    ins.tick_params(labelsize=6)
    ins.set_title("O0: filled granforce, open paper", fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def friction_compare_figure(path, rows, mu: float, threshold: float, travel_N=(4.0, 10.0)):
    """Left: the measured F_o,3 against F_i (error bands) and the simulated ramps without and
    with friction. Right: force against travel from the lower travel load, the Instron runs'
    crosshead beside the simulated top wall."""
    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.6))
    colors = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e"]
    lo, hi = travel_N
    for k, r in enumerate(rows):
        col = colors[k % len(colors)]
        c = r.curve
        ax.fill_between(c.fi, c.fo - c.err, c.fo + c.err, color=col, alpha=0.18, lw=0)
        ax.plot(c.fi, c.fo, "o", ms=3, color=col, label=f"{r.packing.name}: experiment")
        for m, style in ((0.0, ":"), (mu, "-")):
            fo = r.fo3[m] * r.loads_N
            ax.plot(r.loads_N, fo, style, color=col, lw=1.3 if m else 1.0,
                    label=f"{r.packing.name}: ramp, mu {m:g}")
        for run in r.instron:
            sel = run.force_N >= lo
            if sel.any():
                x0 = run.displacement_mm[np.argmax(sel)]
                bx.plot(run.displacement_mm[sel] - x0, run.force_N[sel], "-", color=col, lw=0.6, alpha=0.6)
        top = r.top_mm[mu]
        ok = np.isfinite(top) & (r.loads_N >= lo)
        if ok.any():
            y0 = np.interp(lo, r.loads_N[np.isfinite(top)], top[np.isfinite(top)])
            bx.plot(y0 - top[ok], r.loads_N[ok], "--", color=col, lw=1.6, label=f"{r.packing.name}: top wall, mu {mu:g}")
    ax.axvline(threshold, color="0.6", lw=0.8, ls="-.")
    ax.set_xlabel("input force $F_i$ (N)")
    ax.set_ylabel("middle output force $F_{o,3}$ (N)")
    ax.set_xlim(0, None)
    ax.set_ylim(0, None)
    ax.legend(fontsize=6, loc="upper left")
    ax.set_title(f"Fig. 4E against the Instron ramp (dotted: no friction; solid: mu {mu:g})", fontsize=8)
    bx.set_xlabel(f"travel from {lo:g} N (mm)")
    bx.set_ylabel("force (N)")
    bx.set_ylim(lo, hi * 1.02)
    bx.set_xlim(0, None)
    bx.legend(fontsize=6, loc="lower right")
    bx.set_title("thin: Instron crosshead; dashed: simulated top wall", fontsize=8)
    save_figure(fig, path)
