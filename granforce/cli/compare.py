"""granforce compare: the Fig. 4E experiments against the simulation."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.table import Table

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console, parse_float_list
from granforce.errors import UserError

DEFAULT_EXPERIMENTS = Path("../shared/reference/experiments")


@app.command("compare")
def compare_cmd(
    experiments: Path = typer.Option(DEFAULT_EXPERIMENTS, "--experiments", help="Folder with fig4_configs.csv and the Fig. 4E tables."),
    config: Optional[Path] = typer.Option(None, "--config", help="YAML: scene (units, k_ratio, load) and solver."),
    threshold: float = typer.Option(4.0, "--threshold", help="Fit the slopes above this input force (N)."),
    sweep: str = typer.Option("0.05,0.2,16", "--sweep", help="Load sweep START,STOP,COUNT in F_i/(k_soft D^2)."),
    no_sweep: bool = typer.Option(False, "--no-sweep", help="Skip the load sweep."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG of Fig. 4E with its O_exp-O_sim inset."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing plot."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
):
    """Fit O0_exp (slope of F_o,3 against F_i above --threshold) for each packing of
    fig4_configs.csv, simulate O0_sim at the config's small load and along a load sweep, and
    print them beside the values the paper quotes."""
    from granforce.experiments.compare import compare
    from granforce.plots.compare import compare_figure
    from granforce.config import load_config, scene_from_config, solver_settings
    from granforce.config.build import refuse_unused_keys

    cfg, _text = load_config(config)
    if not experiments.is_dir():
        raise UserError(f"{experiments}: no such folder (--experiments)")
    if cfg.scene.friction is not None:
        from granforce.cli.compare_friction import compare_friction

        compare_friction(config, cfg, experiments, threshold, plot, overwrite, json_out)
        return
    refuse_unused_keys(cfg, "compare", config)
    if len(cfg.scene.loads()) != 1:
        raise UserError(f"{config}: compare takes scene.load as one value (the small-load default); "
                        "give the sweep with --sweep")
    if not threshold >= 0:
        raise UserError(f"--threshold {threshold}: must be >= 0")
    loads = np.zeros(0)
    if not no_sweep:
        start, stop, count = parse_float_list(sweep, "--sweep", 3)
        if not (0 < start < stop) or count != int(count) or not 2 <= count <= 10_000:
            raise UserError(f"--sweep {sweep!r}: need 0 < START < STOP and an integer COUNT of 2..10000")
        loads = np.linspace(start, stop, int(count))
    plot = check_new_output(plot, overwrite, figure=True)
    scene = scene_from_config(cfg)
    units = cfg.scene.units
    rows = compare(experiments, scene, solver_settings(cfg, source=config), units, loads, threshold)
    if plot is not None:
        compare_figure(plot, rows, threshold)
    payload = {
        "threshold_N": threshold, "load": float(cfg.scene.loads()[0]),
        "load_N": float(units.force_N(cfg.scene.loads()[0])),
        "packings": [{
            "name": r.packing.name, "genome": r.packing.genome,
            "O0_exp": r.exp.slope, "O0_exp_err": r.exp.slope_err, "O0_exp_intercept_N": r.exp.intercept,
            "n_points": r.exp.n, "O0_exp_paper": r.packing.o_exp_paper,
            "O0_sim": r.o_sim, "sim_converged": r.sim_converged, "O0_sim_paper": r.packing.o_sim_paper,
            "O0_sim_sweep_slope": None if r.sweep_slope is None else r.sweep_slope.slope,
            "O0_sim_sweep_range": None if not np.isfinite(r.sweep_range[0]) else list(r.sweep_range),
            "first_rearrangement_N": None if not np.isfinite(r.first_change_N) else r.first_change_N,
            "sweep_loads_N": r.sweep_loads_N.tolist(),
            "sweep_O0": [None if not np.isfinite(v) else float(v) for v in r.sweep_fo3],
            "sweep_network_changed": r.sweep_changed.tolist(),
        } for r in rows],
    }
    if json_out:
        emit_json(payload)
        return

    t = Table(title=f"granforce compare  (Fig. 4E; slopes above {threshold:g} N; simulation at "
                    f"F_i/(k D^2) = {payload['load']:g} = {payload['load_N']:.3g} N)")
    for col in ("packing", "O0_exp", "paper exp", "O0_sim", "paper sim", f"sweep O0 > {threshold:g} N", "first change"):
        t.add_column(col, justify="left" if col == "packing" else "right")
    for r in rows:
        lo, hi = r.sweep_range
        ss = "" if not np.isfinite(lo) else f"{lo:.3f}-{hi:.3f}"
        fc = "" if not np.isfinite(r.first_change_N) else f"{r.first_change_N:.2f} N"
        t.add_row(r.packing.name, f"{r.exp.slope:.4f} ± {r.exp.slope_err:.4f}", f"{r.packing.o_exp_paper:.2f}",
                  f"{r.o_sim:.4f}" + ("" if r.sim_converged else " (NOT converged)"), f"{r.packing.o_sim_paper:.2f}",
                  ss, fc)
    out_console.print(t)
    unconverged = [r.packing.name for r in rows if r.sweep_fo3.size and not np.all(np.isfinite(r.sweep_fo3))]
    if unconverged:
        out_console.print(f"load sweep: some steps did not converge for {', '.join(unconverged)} (left out)")
