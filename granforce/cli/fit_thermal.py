"""granforce fit-thermal: the heat model's constants from temperature logs (docs/thermal.md)."""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import numpy as np
import typer
from rich.table import Table

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console, resolve_genome_arg
from granforce.errors import UserError


@app.command("fit-thermal")
def fit_thermal_cmd(
    logs: List[Path] = typer.Argument(..., help="Temperature logs: CSV with time_s, T<p>_C and P<p>_W columns."),
    config: Optional[Path] = typer.Option(None, "--config", help="The scene and the starting constants (thermal:); default: the defaults."),
    genome: Optional[str] = typer.Option(None, "--genome", help="With --config: the logged packing's pattern; its solved contacts conduct. Without it the logged particles touch nothing."),
    fit: Optional[str] = typer.Option(None, "--fit", help="Which constants to fit, comma-separated (default: loss_W_per_K, heat_capacity_J_per_K, latent_J, and contact_scale where particles touch)."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG of the logs against the fitted model."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing --plot."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
):
    """Fit the loss, heat capacity, latent heat (and contact conductance) to temperature logs."""
    from granforce.config import load_config, thermal_params
    from granforce.thermal.fit import FIT_KEYS, fit_logs
    from granforce.thermal.logs import read_log
    from granforce.thermal.network import isolated

    if genome is not None and config is None:
        raise UserError("--genome needs --config (the scene the pattern is solved in)")
    cfg, _ = load_config(config)
    params = thermal_params(cfg)
    keys = None
    if fit is not None:
        keys = [k.strip() for k in fit.split(",") if k.strip()]
        for k in keys:
            if k not in FIT_KEYS:
                raise UserError(f"--fit {fit!r}: {k!r} is not one of {', '.join(FIT_KEYS)}")
        if not keys or len(set(keys)) != len(keys):
            raise UserError(f"--fit {fit!r}: name each constant once")
    plot = check_new_output(plot, overwrite, figure=True)
    n = cfg.scene.n_particles if genome is not None else None
    read = [read_log(p, n) for p in logs]
    if genome is not None:
        # here, not at the top: `import granforce.cli.thermal` imports cli.app, and so this
        # module, before cli.thermal has defined solved_network
        from granforce.cli.thermal import solved_network

        network = solved_network(cfg, resolve_genome_arg(genome, cfg.scene.n_particles))[3]
        networks = [network] * len(read)
    else:
        size = max(log.powers_W.shape[1] for log in read)
        read = [_widen(log, size) for log in read]
        networks = [isolated(params, size)] * len(read)
        if keys and "contact_scale" in keys:
            raise UserError("--fit contact_scale: the logged particles touch nothing without --config and --genome")
    for log in read:
        if not log.powers_W.any():
            raise UserError(f"{log.source}: every heater is off throughout; a log needs a known heating to fit")
    result = fit_logs(read, networks, params, keys)
    payload = {
        "fitted": {k: {"value": result.values[k], "error": result.errors[k]} for k in result.keys},
        "rms_C": result.rms_C,
        "logs": {str(k): v for k, v in result.residual_C.items()},
        "evaluations": result.evaluations,
        "fixed": {"ambient_C": params.ambient_C, "melt_C": params.melt_C},
    }
    if plot is not None:
        from granforce.plots.thermal import fit_figure

        fit_figure(plot, result, read)
    if json_out:
        emit_json(payload)
        return

    t = Table(title=f"granforce fit-thermal: {len(read)} log(s), rms residual {result.rms_C:.4f} C")
    for col in ("constant", "fitted", "+/- 1 sigma", "started from"):
        t.add_column(col, justify="right")
    from granforce.thermal.fit import constant_value

    for k in result.keys:
        t.add_row(k, f"{result.values[k]:.6g}", f"{result.errors[k]:.2g}", f"{constant_value(params, k):.6g}")
    out_console.print(t)
    out_console.print("put the fitted values in the config's thermal: section to use them")


def _widen(log, size: int):
    """A log of a packing without contacts, with a heater column for each of ``size`` particles."""
    from granforce.thermal.fit import ThermalLog

    if log.powers_W.shape[1] == size:
        return log
    powers = np.zeros((log.times_s.size, size))
    powers[:, :log.powers_W.shape[1]] = log.powers_W
    return ThermalLog(log.source, log.times_s, log.logged, log.temperatures_C, powers)
