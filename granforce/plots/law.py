"""Fig. 3B (force against indentation with the Hertz fits) and Fig. 3C (k against temperature)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from granforce.plots.base import pyplot
from granforce.experiments.instron.hertz import hertz_force

MELTING_C = 62.0  # Field's metal


def law_figure(path: str | Path, groups, radius_mm: float, temperatures=None, temp_groups=None,
               melting_c: float = MELTING_C) -> None:
    """``groups``: GroupFit per file. With ``temperatures`` (one per entry of ``temp_groups``,
    each a list of HertzFit) a second panel shows k against temperature."""
    plt = pyplot()
    two = temperatures is not None
    fig, axes = plt.subplots(1, 2 if two else 1, figsize=(10.5 if two else 5.6, 4.2))
    ax = axes[0] if two else axes
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    R = radius_mm * 1e-3
    for g, group in enumerate(groups):
        col = colors[g % len(colors)]
        for t, fit in enumerate(group.trials):
            ax.plot(fit.d_mm, fit.force_N, color=col, lw=0.8, alpha=0.45,
                    label=f"{group.name} ({len(group.trials)} trials)" if t == 0 else None)
        dmax = max(float(f.d_mm.max()) for f in group.trials)
        d = np.linspace(0, dmax, 200)
        ax.plot(d, hertz_force(d * 1e-3, group.k_mean_MPa * 1e6, R), color=col, lw=2.0, ls="--",
                label=f"Hertz fit k = {group.k_mean_MPa:.3f} ± {group.k_std_MPa:.3f} MPa")
    lo, hi = groups[0].trials[0].window
    ax.axhspan(lo, hi, color="0.9", zorder=0, label=f"fit window {lo:g}-{hi:g} N")
    ax.set_xlabel("indentation per contact d (mm) = crosshead travel / 2")
    ax.set_ylabel("force F (N)")
    ax.legend(fontsize=7)
    ax.set_title("$F = \\frac{4}{3} k \\sqrt{R}\\, d^{3/2}$, R = %g mm" % radius_mm, fontsize=9)
    if two:
        bx = axes[1]
        means = [np.mean([f.k_MPa for f in grp]) for grp in temp_groups]
        stds = [np.std([f.k_MPa for f in grp], ddof=1) if len(grp) > 1 else 0.0 for grp in temp_groups]
        for T, grp in zip(temperatures, temp_groups):
            bx.plot([T] * len(grp), [f.k_MPa for f in grp], ".", color="0.6")
        bx.errorbar(temperatures, means, yerr=stds, fmt="o-", color="k", capsize=3, label="mean ± std")
        bx.axvline(melting_c, color="tab:red", ls=":", label=f"melting point {melting_c:g} °C")
        bx.set_xlabel("temperature (°C)")
        bx.set_ylabel("k (MPa)")
        bx.set_ylim(0, max(means) * 1.3)
        bx.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
