"""granforce thermal: can the heaters hold a pattern, at what power (docs/thermal.md); or, with
--heat, a transient of named heaters from ambient (the paper's ESI S1)."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.table import Table

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console, parse_float_list, resolve_genome_arg
from granforce.dem.solve import solve
from granforce.errors import UserError


def _finite_list(text: str, what: str) -> list[float]:
    values = parse_float_list(text, what)
    if not values or not all(np.isfinite(v) for v in values):
        raise UserError(f"{what} {text!r}: expected finite numbers")
    return values


def _particles(text: str, n: int, what: str) -> list[int]:
    try:
        out = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UserError(f"{what} {text!r}: expected comma-separated particle numbers 1..{n}") from None
    if not out:
        raise UserError(f"{what} {text!r}: expected comma-separated particle numbers 1..{n}")
    for p in out:
        if not 1 <= p <= n:
            raise UserError(f"{what} {text!r}: particle {p} is not a particle number 1..{n}")
    if len(set(out)) != len(out):
        raise UserError(f"{what} {text!r}: a particle is named twice")
    return [p - 1 for p in out]


def solved_network(cfg, genome: str, source=None):
    """(scene, genome bits, q, thermal network) of a genome's solved packing, in the first load
    case (a power objective's default); a solve that did not converge is refused (its contacts
    would not be an equilibrium's). ``source``, the config's path, starts its refusals."""
    from granforce.config import case_scenes, solver_settings, thermal_params
    from granforce.design.heat import network_of

    settings = solver_settings(cfg, source=source)
    scene = case_scenes(cfg)[0]
    res = solve(scene, [genome], settings)
    if not res.converged[0]:
        raise UserError(f"genome {genome}: the simulator did not converge ({res.reason(0)}); its contacts are no "
                        "equilibrium's")
    bits = res.genomes[0]
    return scene, bits, res.q[0], network_of(thermal_params(cfg), scene, bits, res.q[0])


def melt_thresholds(network, params, heated: list[int]) -> list:
    """Per particle not heated: the power of every named heater above which its steady
    temperature passes the melting point (None for the heated ones)."""
    a = np.linalg.inv(network.matrix())
    reach = a[:, heated].sum(axis=1)
    rise = params.melt_C - params.ambient_C
    return [None if p in heated else float(rise / reach[p]) for p in range(network.n)]


@app.command("thermal")
def thermal_cmd(
    config: Path = typer.Argument(..., help="YAML case definition; its thermal: section holds the constants."),
    genome: str = typer.Option(..., "--genome", help="The pattern (23 bits, 1 = stiff) or a name: C*, C1*, C1*m, C2*."),
    heat: Optional[str] = typer.Option(None, "--heat", help="Instead of holding: run these heaters (particles P1,P2,...) from ambient."),
    power: Optional[str] = typer.Option(None, "--power", help="With --heat: each heater's power in W; several (W1,W2) run one transient each."),
    seconds: float = typer.Option(900.0, "--seconds", help="With --heat: how long the heaters run."),
    # named out so that the output checks take it for one (cli.common.OUTPUT_PARAMS)
    out: Optional[Path] = typer.Option(None, "--log", help="With --heat and one power: write the transient as a temperature log (fit-thermal's format)."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG: the packing by steady temperature, or the transient."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace existing output files."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
):
    """Least heater power that holds a pattern (soft cores molten, stiff ones solid), or a heating transient."""
    from granforce.config import load_config, solver_settings, thermal_params
    from granforce.config.build import check_one_state, refuse_unused_keys

    cfg, _text = load_config(config)
    refuse_unused_keys(cfg, "thermal", config)
    if cfg.scene.is_vibration:
        raise UserError(f"{config}: the heat model holds soft/stiff patterns of the paper's scene, not vibration "
                        "designs")
    check_one_state(cfg, "thermal", config)
    if cfg.scene.friction is None:
        solver_settings(cfg, source=config)
    n = cfg.scene.n_particles
    bits = resolve_genome_arg(genome, n)
    params = thermal_params(cfg)
    if heat is None:
        for flag, value in (("--power", power), ("--log", out)):
            if value is not None:
                raise UserError(f"{flag}: belongs to a transient, which --heat P1,P2,... asks for")
    else:
        heated = _particles(heat, n, "--heat")
        if power is None:
            raise UserError("--heat needs --power W (each heater's power)")
        powers = _finite_list(power, "--power")
        for w in powers:
            if not 0 < w <= params.heater_max_W:
                raise UserError(f"--power {w:g}: a heater gives more than 0 and at most thermal.heater_max_W = "
                                f"{params.heater_max_W:g} W")
        if not (np.isfinite(seconds) and seconds > 0):
            raise UserError(f"--seconds {seconds:g}: expected a finite number of seconds > 0")
        if out is not None and len(powers) != 1:
            raise UserError("--log writes one transient: give one --power")
    if cfg.scene.is_composed or cfg.scene.friction is not None:
        return _relaxed(cfg, config, params, bits, heated if heat is not None else None,
                        powers if heat is not None else None, float(seconds), out, plot, overwrite, json_out)
    log = check_new_output(out, overwrite)
    plot = check_new_output(plot, overwrite, figure=True)

    scene, genome_bits, q, network = solved_network(cfg, bits, config)
    # the load case the packing was solved in, where the config has load_cases
    case = {"case": cfg.load_cases[0].name} if cfg.load_cases else {}
    if heat is None:
        _hold(cfg, params, scene, genome_bits, q, network, bits, plot, json_out, case)
        return
    _transient(params, network, bits, heated, powers, float(seconds), log, plot, json_out, case)


def _relaxed(cfg, config, params, bits: str, heated, powers, seconds: float, out, plot, overwrite: bool,
             json_out: bool) -> None:
    """thermal of a composed scene (granforce.pipeline.composed.thermal: the pattern solved by the
    composed static solver, or relaxed with its friction; the JSON names the scene), or of the
    paper's scene with friction (granforce.pipeline.friction.states: the ramp's last state; the
    JSON gives its load): the heat model on the state's contacts."""
    from granforce.pipeline.composed.thermal import composed_network, drawn_state, refuse_plot, scene_keys

    if heated is None:
        refuse_plot(cfg, plot, "thermal")   # the holding figure draws the packing; a transient's does not
    log = check_new_output(out, overwrite)
    plot = check_new_output(plot, overwrite, figure=True)
    if cfg.scene.is_composed:
        scene, genome_bits, q, network = composed_network(cfg, bits, config)
        label = {"scene": scene_keys(scene)["scene"], **({"case": cfg.load_cases[0].name} if cfg.load_cases else {})}
        q = drawn_state(scene, q)
    else:
        from granforce.pipeline.friction.states import frictional_network

        scene, genome_bits, q, network = frictional_network(cfg, bits)
        label = {"load": float(scene.load), "friction": cfg.scene.friction.law().mu,
                 **({"case": cfg.load_cases[0].name} if cfg.load_cases else {})}
    if heated is None:
        _hold(cfg, params, scene, genome_bits, q, network, bits, plot, json_out, label)
        return
    _transient(params, network, bits, heated, powers, seconds, log, plot, json_out, label)


def _constants(params) -> dict:
    return {"loss_W_per_K": params.loss, "heat_capacity_J_per_K": params.capacity, "latent_J": params.latent,
            "melt_C": params.melt_C, "margin_C": params.margin_C, "ambient_C": params.ambient_C,
            "heater_max_W": params.heater_max_W, "conductance": params.conductance}


def _hold(cfg, params, scene, genome_bits, q, network, bits, plot, json_out, case: dict) -> None:
    from granforce.thermal.steady import hold

    held = hold(network, params, genome_bits == 0)
    payload = {
        "genome": bits,
        "holdable": held.holdable,
        "power_W": float(held.power_W) if held.holdable else None,
        "heaters_W": held.heaters_W.tolist(),
        "temperatures_C": held.temperatures_C.tolist(),
        "limiting": None if held.limiting is None else held.limiting + 1,
        "reason": held.reason,
        "soft": int(np.count_nonzero(genome_bits == 0)),
        "contacts": int(network.pairs.shape[0]),
        "constants": _constants(params),
        **case,
    }
    if plot is not None:
        from granforce.plots.thermal import hold_figure

        hold_figure(plot, scene, q, genome_bits, held, params, title=bits)
    if json_out:
        emit_json(payload)
        return

    t = Table(title=f"granforce thermal: holding {bits}")
    for col in ("particle", "state", "heater (W)", "steady (C)"):
        t.add_column(col, justify="right")
    for p in range(scene.n):
        t.add_row(str(p + 1), "stiff" if genome_bits[p] else "soft", f"{held.heaters_W[p]:.3f}",
                  f"{held.temperatures_C[p]:.2f}")
    out_console.print(t)
    if held.holdable:
        out_console.print(f"holdable: {held.power_W:.3f} W in all for {payload['soft']} soft particles "
                          f"(soft >= {params.melt_C + params.margin_C:g} C, stiff <= "
                          f"{params.melt_C - params.margin_C:g} C)")
    else:
        out_console.print(f"cannot be held: {held.reason}")


def _transient(params, network, bits, heated, powers, seconds, log, plot, json_out, case: dict) -> None:
    from granforce.thermal.transient import Stage, integrate

    thresholds = melt_thresholds(network, params, heated)
    runs = []
    for w in powers:
        p = np.zeros(network.n)
        p[heated] = w
        tr = integrate(network, params, [Stage(p, seconds)], samples_per_s=1.0)
        runs.append((w, tr))
    payloads = [{
        "power_W": w,
        "times_s": tr.times_s.tolist(),
        "temperatures_C": tr.temperatures_C.T.tolist(),
        "molten": tr.molten_s,
        "final_C": tr.temperatures_C[-1].tolist(),
        "heater_J": tr.heater_J, "stored_J": tr.stored_J, "lost_J": tr.lost_J,
    } for w, tr in runs]
    unheated = [p for p in range(network.n) if p not in heated]
    first = min(unheated, key=lambda p: thresholds[p]) if unheated else None
    summary = {"genome": bits, "heat": [p + 1 for p in heated], "seconds": seconds,
               "melt_threshold_W": thresholds,
               "first_to_melt": None if first is None else {"particle": first + 1, "above_W": thresholds[first]},
               "constants": _constants(params), **case}
    if log is not None:
        from granforce.thermal.fit import ThermalLog
        from granforce.thermal.logs import write_log

        tr = runs[0][1]
        times = np.arange(0.0, seconds + 0.5, 1.0)   # one reading a second, as a logger takes them
        temps = np.column_stack([np.interp(times, tr.times_s, tr.temperatures_C[:, p]) for p in range(network.n)])
        p = np.zeros((times.size, network.n))
        p[:, heated] = powers[0]
        write_log(log, ThermalLog(str(log), times, np.arange(network.n), temps, p))
    if plot is not None:
        from granforce.plots.thermal import transient_figure

        highlight = ([first] if first is not None else []) + heated[:1]
        transient_figure(plot, [(f"{len(heated)} heaters at {w:g} W each", tr) for w, tr in runs], params,
                         highlight=highlight, title=f"heating {', '.join(str(p + 1) for p in heated)} of {bits}")
    if json_out:
        emit_json({**summary, **payloads[0]} if len(runs) == 1 else {**summary, "runs": payloads})
        return

    t = Table(title=f"granforce thermal: heaters {', '.join(str(p + 1) for p in heated)} for {seconds:g} s")
    for col in ("power (W)", "hottest unheated", "its peak (C)", "heated molten after (s)", "heater (J)",
                "stored (J)", "lost (J)"):
        t.add_column(col, justify="right")
    for (w, tr), pl in zip(runs, payloads):
        hot = max(unheated, key=lambda p: tr.temperatures_C[:, p].max()) if unheated else None
        molten = [tr.molten_s[p] for p in heated]
        melt = "-" if any(m is None for m in molten) else f"{max(molten):.0f}"
        t.add_row(f"{w:g}", "-" if hot is None else str(hot + 1),
                  "-" if hot is None else f"{tr.temperatures_C[:, hot].max():.2f}", melt, f"{tr.heater_J:.1f}",
                  f"{tr.stored_J:.1f}", f"{tr.lost_J:.1f}")
    out_console.print(t)
    if first is not None:
        out_console.print(f"particle {first + 1} would melt in the steady state above {thresholds[first]:.3g} W per "
                          f"heater (heaters give at most {params.heater_max_W:g} W)")
