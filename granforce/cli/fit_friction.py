"""granforce fit-friction: one friction coefficient for the three Fig. 4 packings."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np
import typer

from granforce.cli.app import app
from granforce.cli.common import emit_json, err_console, out_console
from granforce.errors import UserError

DEFAULT_EXPERIMENTS = Path("../shared/reference/experiments")


@app.command("fit-friction")
def fit_friction_cmd(
    config: Path = typer.Argument(..., help="YAML with scene.friction and the ramp (configs/friction_ramp.yaml)."),
    experiments: Path = typer.Option(DEFAULT_EXPERIMENTS, "--experiments", help="Folder with fig4_configs.csv and the Fig. 4E tables."),
    scale: bool = typer.Option(False, "--scale", help="Fit a common modulus scale too."),
    threshold: float = typer.Option(4.0, "--threshold", help="Fit the measured points above this input force (N)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
):
    """Fit mu (disks and walls alike; and a common modulus scale with --scale) to the measured
    F_o,3 against F_i of all three Fig. 4 packings by weighted least squares on the ramp."""
    from granforce.experiments.compare_friction import fit_friction
    from granforce.config import load_config, scene_from_config
    from granforce.config.build import refuse_unused_keys

    cfg, _ = load_config(config)
    if cfg.scene.friction is None:
        raise UserError(f"{config}: fit-friction needs scene.friction (its tangential model and kt_ratio; mu is "
                        "fitted): see configs/friction_ramp.yaml")
    refuse_unused_keys(cfg, "fit-friction", config)
    if len(cfg.scene.loads()) < 3:
        raise UserError(f"{config}: fit-friction fits along the ramp: give scene.load as {{start, stop, count}}")
    if not experiments.is_dir():
        raise UserError(f"{experiments}: no such folder (--experiments)")
    if not threshold >= 0:
        raise UserError(f"--threshold {threshold}: must be >= 0")
    if not json_out:
        err_console.print("fit-friction: each evaluation runs up to three ramps (about a second); expect 1-2 minutes")
    try:
        fit = fit_friction(experiments, scene_from_config(cfg), cfg.scene.friction.law(), cfg.scene.loads(),
                           cfg.scene.ramp_steps, cfg.solver.tol, cfg.solver.max_steps, cfg.scene.units, threshold,
                           scale)
    except KeyboardInterrupt:
        from granforce.errors import Interrupted

        raise Interrupted("interrupted during the fit; nothing was kept") from None
    payload = {
        "mu": fit.mu, "mu_err": fit.mu_err, "start_mu": fit.start_mu,
        "modulus_scale": fit.scale if scale else None,
        "modulus_scale_err": (None if not np.isfinite(fit.scale_err) else fit.scale_err) if scale else None,
        "modulus_scale_range": list(fit.scale_range) if scale else None,
        "rms_N": fit.rms_N, "chi2": fit.chi2,
        "best_mu_alone": {k: {"mu": v.mu, "chi2": v.chi2, "rms_N": v.rms_N, "grid_mu": v.grid_mu,
                              "grid_chi2": v.grid_chi2, "at_scan_edge": v.at_scan_edge}
                          for k, v in fit.best_mu_alone.items()},
        "unexplained": fit.unexplained, "scan": list(fit.scan), "ramp_mu_values": fit.evaluations,
        "config_mu": {"mu": fit.config.mu, "mu_wall": fit.config.mu_wall, "chi2": fit.config.chi2,
                      "rms_N": fit.config.rms_N},
        "threshold_N": threshold,
    }
    if json_out:
        emit_json(payload)
        return
    _print_fit(fit, scale)


def _print_fit(fit, scale: bool) -> None:
    from rich.table import Table

    from granforce.experiments.compare_friction import EXPLAINED_CHI2

    title = f"granforce fit-friction: mu = {fit.mu:.3f} ± {fit.mu_err:.3f}"
    if scale:
        title += f", modulus x {fit.scale:.2f} ± {fit.scale_err:.2f}"
        if not fit.scale_range[0] * 1.001 < fit.scale < fit.scale_range[1] / 1.001:
            title += f" (at a bound of the scales the ramp covers, {fit.scale_range[0]:.2f}-{fit.scale_range[1]:.2f})"
    t = Table(title=title)
    for col in ("packing", "RMS (N)", "chi2 / point", "best mu alone", "its chi2 / point", "its RMS (N)"):
        t.add_column(col, justify="left" if col == "packing" else "right")
    for name in fit.rms_N:
        a = fit.best_mu_alone[name]
        t.add_row(name, f"{fit.rms_N[name]:.3f}", f"{fit.chi2[name]:.1f}",
                  f"{a.mu:.3f} (scan: {a.grid_mu:g}{', its end' if a.at_scan_edge else ''})", f"{a.chi2:.2f}",
                  f"{a.rms_N:.3f}")
    out_console.print(t)
    c = fit.config
    out_console.print(f"config mu {c.mu:g} (mu_wall {c.mu_wall:g})" + (" at the fitted scale" if scale else "")
                      + ": " + ", ".join(f"{n} chi2 / point {c.chi2[n]:.1f}, RMS {c.rms_N[n]:.3f} N" for n in c.chi2))
    scan = ", ".join(f"{m:g}" for m in fit.scan)
    out_console.print(f"best mu alone: the scan's ({scan}) mu of lowest chi2 per point, refined between its "
                      "neighbours; 'its end': the lowest chi2 may lie beyond the scan")
    if fit.unexplained:
        worst = ", ".join(f"{n} {fit.best_mu_alone[n].chi2:.1f}" for n in fit.unexplained)
        out_console.print(f"no mu of {scan}, nor a refined one beside the best, brings {', '.join(fit.unexplained)} "
                          f"within twice its error bars (lowest chi2 per point > {EXPLAINED_CHI2:g}: {worst})")
    else:
        out_console.print(f"every packing has a mu of its own within twice its error bars (chi2 per point <= "
                          f"{EXPLAINED_CHI2:g})")
