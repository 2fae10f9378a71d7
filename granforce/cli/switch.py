"""granforce switch: the plan that reconfigures a packing (docs/switching.md).

Runs the bi-objective search (force up, flips down) from the start genome, or reuses a finished
run, picks one solution of the archive front by TOPSIS and reports which particles to heat and
to let cool, the forces before and after from the simulator, and the energy estimate
(granforce.pipeline.switch does the work).
"""
from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Optional

import typer
from rich.table import Table

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console, parse_weights, resolve_genome_arg
from granforce.cli.runs import progress_bar, show_generation
from granforce.errors import Interrupted, UserError
from granforce.genome import genome_to_str


@app.command("switch")
def switch_cmd(
    config: Path = typer.Argument(..., help="YAML case definition with a force and a flips objective (configs/case3.yaml)."),
    from_: Optional[str] = typer.Option(None, "--from", help="Start genome (23 bits) or name (C*, C1*, C1*m, C2*); "
                                        "default: the flips objective's start."),
    to: Optional[str] = typer.Option(None, "--to", help="Target genome or name; default: the TOPSIS pick of the front."),
    in_place: bool = typer.Option(False, "--in-place", help="Also switch in place: from the start's state under "
                                  "load, the stiffnesses stepped to the target's, each step a static solve."),
    steps: Optional[int] = typer.Option(None, "--steps", help="Steps of the switch in place (default 50)."),
    schedule: Optional[str] = typer.Option(None, "--schedule", help="Stiffness schedule in place: linear (default) "
                                           "or thermal (each core's k follows the heat model's molten fraction)."),
    cycles: Optional[int] = typer.Option(None, "--cycles", help="Switch in place A to B to A this many times."),
    weights: Optional[str] = typer.Option(None, "--weights", help="W_FLIPS,W_FORCE for TOPSIS (default: switch.weights, 0.5,0.5)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, help="Seed of the search (default: afpo.seed)."),
    population: Optional[int] = typer.Option(None, "--population", min=2, help="Population of the search (default: afpo.population)."),
    generations: Optional[int] = typer.Option(None, "--generations", min=1, help="Generations of the search (default: afpo.generations)."),
    run: Optional[Path] = typer.Option(None, "--run", help="Reuse the archive front of a finished run instead of searching."),
    out: Optional[Path] = typer.Option(None, "--out", help="HDF5 file with the plan, the ranking and the fronts."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG of the packings before and after; with --in-place, "
                                        "of the output forces along the switch in place."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace existing output files."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
    threads: Optional[int] = typer.Option(None, "--threads", min=1, help="Numba threads (default: all cores)."),
):
    """Pick a target packing by TOPSIS (or name it, --to) and print the switching plan from the start to it;
    with --in-place, also switch it in place under load."""
    from granforce.config import check_one_load, load_config, start_genome
    from granforce.config.build import refuse_unused_keys
    from granforce.io.switch_h5 import write_switch
    from granforce.pipeline.in_place import check_in_place_config, draw_in_place, in_place_from_config
    from granforce.pipeline.switch import (check_switch_request, draw_switch, heat_plot_path, switch_objectives,
                                           switch_payload)

    cfg, text = load_config(config)
    check_in_place_config(cfg, config, in_place=in_place, schedule=schedule)
    if cfg.scene.friction is not None:
        unused = {"--weights": weights, "--run": run, "--seed": seed, "--population": population,
                  "--generations": generations, "--threads": threads}
        if in_place:
            return _friction_in_place(cfg, text, config, from_, to, steps, schedule, cycles, (out, plot), overwrite,
                                      json_out, unused)
        return _friction_plan(cfg, text, config, from_, to, (out, plot), overwrite, json_out, unused,
                              {"steps": steps, "schedule": schedule, "cycles": cycles})
    refuse_unused_keys(cfg, "switch", config)
    check_one_load(cfg, "switch", config)
    _, flips_obj = switch_objectives(cfg, config)
    if cfg.scene.is_composed:
        _refuse_composed(cfg, config, in_place, plot)
    n = cfg.scene.n_particles
    if from_ is not None:
        start = resolve_genome_arg(from_, n, "--from")
    else:
        start = genome_to_str(start_genome(flips_obj, n))
    target = None if to is None else resolve_genome_arg(to, n, "--to")
    check_switch_request(start, target, in_place=in_place, steps=steps, schedule=schedule, out=out, cycles=cycles,
                         chooser={"--weights": weights, "--run": run, "--seed": seed, "--population": population,
                                  "--generations": generations})
    w = parse_weights(weights) if weights is not None else tuple(float(v) for v in cfg.switch.weights)
    _refuse_search_with_run(run, seed, population, generations)
    out = check_new_output(out, overwrite)
    plot = check_new_output(plot, overwrite, figure=True)
    if plot is not None and not in_place:
        check_new_output(heat_plot_path(plot), overwrite, figure=True)
    if out is not None and plot is not None and out.resolve() == plot.resolve():
        raise UserError(f"--out and --plot are the same file {out}")

    summary, fronts, used_seed, cfg, text = _plan(cfg, text, config, start, target, w, run, seed, population,
                                                  generations, threads, json_out, from_ is not None)
    moved = in_place_from_config(cfg, summary, steps, schedule, cycles) if in_place else None
    payload = switch_payload(summary, cfg, run, used_seed, population, generations, moved)
    if out is not None:
        write_switch(out, payload, summary.ranking, fronts, text, used_seed)
    if plot is not None:
        draw_in_place(plot, summary, moved) if moved is not None else draw_switch(plot, summary)
    if json_out:
        emit_json(payload)
        return
    _print(payload)


def _refuse_composed(cfg, config, in_place: bool, plot) -> None:
    """What the plan of a composed scene does not serve, refused before any search or solve: the
    plan's figure (the paper solver's packings and network; the switch in place draws its own)."""
    from granforce.config.build import refuse_static_gate
    from granforce.pipeline.composed.thermal import refuse_plot

    refuse_static_gate(cfg)
    if not in_place:
        refuse_plot(cfg, plot, "switch")


def _friction_in_place(cfg, text, config, from_, to, steps, schedule, cycles, files, overwrite, json_out,
                       unused: dict) -> None:
    """switch --in-place of a friction scene: no search (a friction scene has no flips
    objective), the start and the target named, the switch followed with its springs; the
    thermal schedule's heat plan is made on the two frictional states' contact networks."""
    from granforce.cli.gates import refuse_flags
    from granforce.config.build import refuse_unused_keys
    from granforce.pipeline.in_place import draw_in_place_legs, friction_in_place_from_config, friction_in_place_json
    from granforce.pipeline.switch import check_switch_request

    refuse_unused_keys(cfg, "switch --in-place of a friction scene", config)
    refuse_flags(unused, "switch --in-place of a friction scene (docs/switching.md)")
    start, target = _named_ends(cfg, config, from_, to, "a switch in place")
    check_switch_request(start, target, in_place=True, steps=steps, schedule=schedule, out=None, cycles=cycles,
                         chooser={})
    out, plot = check_new_output(files[0], overwrite), check_new_output(files[1], overwrite, figure=True)
    if out is not None and plot is not None and out.resolve() == plot.resolve():
        raise UserError(f"--out and --plot are the same file {out}")
    moved, heat = friction_in_place_from_config(cfg, start, target, steps, cycles, schedule)
    payload = {"start": start, "target": target, "in_place": friction_in_place_json(moved),
               **_composed_keys(cfg)}
    if heat is not None:
        from granforce.pipeline.switch import heat_json

        payload["heat"] = heat_json(heat)
    if out is not None:
        from granforce.io.switch_h5 import write_in_place_only

        write_in_place_only(out, payload, text)
    if plot is not None:
        draw_in_place_legs(plot, moved, outputs=())
    if json_out:
        emit_json(payload)
        return
    out_console.print(f"switch in place {start} -> {target} with friction (mu {cfg.scene.friction.mu:g})")
    _print_in_place(payload["in_place"], payload.get("units", "F_i"))
    if heat is not None:
        h = payload["heat"]
        out_console.print(f"heat model on the frictional states: {h['duration_s']:.0f} s, {h['energy_J']:.0f} J")


def _composed_keys(cfg) -> dict:
    """A composed scene's name and force unit for the JSON (its forces in a box are in the law's
    units, not over F_i); nothing for the paper's scene."""
    if not cfg.scene.is_composed:
        return {}
    from granforce.config.composed import composed_scene_from_config
    from granforce.pipeline.composed.thermal import scene_keys

    return scene_keys(composed_scene_from_config(cfg))


def _named_ends(cfg, config, from_, to, what: str) -> tuple[str, str]:
    """A friction scene's start and target, which it needs named: TOPSIS picks a target only for
    the plan, from a force-against-flips search's front."""
    for flag, value in (("--from", from_), ("--to", to)):
        if value is None:
            raise UserError(f"{flag}: with scene.friction of {config} {what} needs its start and target named "
                            "(TOPSIS picks a target only for the plan, from the front of a force and a flips "
                            "objective)")
    n = cfg.scene.n_particles
    return resolve_genome_arg(from_, n, "--from"), resolve_genome_arg(to, n, "--to")


def _friction_plan(cfg, text, config, from_, to, files, overwrite, json_out, unused: dict,
                   in_place_options: dict) -> None:
    """The plan of a friction scene (granforce.pipeline.friction.switch): both packings relaxed
    fresh along the scene's ramp, their forces and objectives, and the heat model's schedule; the
    target named, or on a composed scene the TOPSIS pick of a force-against-flips search's front."""
    from granforce.cli.gates import refuse_flags
    from granforce.config.build import refuse_unused_keys
    from granforce.pipeline.friction.switch import friction_switch_plan
    from granforce.pipeline.switch import check_switch_request

    refuse_unused_keys(cfg, "switch of a friction scene", config)
    out, plot = files
    if plot is not None:
        raise UserError(f"--plot {plot}: the plan's figure draws the frictionless solver's packings; a friction "
                        "scene's plan writes its file (--out) and JSON, and --in-place draws its switch")
    out = check_new_output(out, overwrite)
    if to is not None or not any(o.kind == "flips" for o in cfg.objectives):
        start, target = _named_ends(cfg, config, from_, to, "the switch plan")
        refuse_flags(unused, "the switch plan of a friction scene with its target named (docs/switching.md)")
        check_switch_request(start, target, in_place=False, chooser={}, out=None, **in_place_options)
        payload = friction_switch_plan(cfg, start, target, config)
    else:
        refuse_flags({"--threads": unused.pop("--threads")}, "the switch plan of a friction scene")
        check_switch_request("", None, in_place=False, chooser={}, out=None, **in_place_options)
        payload = _friction_topsis(cfg, text, config, from_, unused, json_out)
    if out is not None:
        from granforce.io.switch_h5 import write_friction_plan

        write_friction_plan(out, payload, text)
    if json_out:
        emit_json(payload)
        return
    _print_friction_plan(payload, cfg.scene.friction.mu)


def _friction_topsis(cfg, text, config, from_, chosen: dict, quiet: bool) -> dict:
    """A friction scene's plan to the TOPSIS pick of the force-against-flips front: of a fresh
    search (its seed, population, generations) or of a finished run (--run)."""
    from granforce.cli.common import parse_weights
    from granforce.config import start_genome
    from granforce.pipeline.friction.switch import friction_switch_from_front
    from granforce.pipeline.switch import switch_objectives

    _, flips_obj = switch_objectives(cfg, config)
    n = cfg.scene.n_particles
    start = resolve_genome_arg(from_, n, "--from") if from_ is not None else genome_to_str(start_genome(flips_obj, n))
    weights, run = chosen["--weights"], chosen["--run"]
    w = parse_weights(weights) if weights is not None else tuple(float(v) for v in cfg.switch.weights)
    _refuse_search_with_run(run, chosen["--seed"], chosen["--population"], chosen["--generations"])
    fronts, seed, cfg, _ = _fronts(cfg, text, config, start, run, chosen["--seed"], chosen["--population"],
                                   chosen["--generations"], None, quiet, from_ is not None)
    return {**friction_switch_from_front(cfg, fronts["archive"], start, w, config),
            "run": None if run is None else str(run), "seed": None if run is not None else seed}


def _print_friction_plan(p: dict, mu: float) -> None:
    unit = p.get("units", "F_i")
    out_console.print(f"switch {p['from']} -> {p['to']} with friction (mu {mu:g}), each packing relaxed fresh "
                      f"along the scene's ramp: heat {p['heat'] or '-'}, let cool {p['cool'] or '-'}")
    t = Table()
    for col in ("", *[f"F_o,{b + 1} / {unit}" for b in range(len(p["forces_before"]))], *p["objectives_before"]):
        t.add_column(col)
    for label, forces, objectives in (("before", p["forces_before"], p["objectives_before"]),
                                      ("after", p["forces_after"], p["objectives_after"])):
        t.add_row(label, *[f"{f:.4f}" for f in forces],
                  *["-" if v is None else f"{v:.6g}" for v in objectives.values()])
    out_console.print(t)
    if p["thermal_feasible"]:
        out_console.print(f"heat model on the frictional states: {p['duration_s']:.0f} s, {p['energy_J']:.0f} J")
    else:
        out_console.print(f"heat model: {p['thermal_reason']}")


def _plan(cfg, text, config, start, target, w, run, seed, population, generations, threads, quiet, from_given):
    """(summary, fronts, seed, config, text) of the plan to the target: named by --to, or the
    TOPSIS pick of a finished run's front or of a fresh search's (the config then its start)."""
    from granforce.pipeline.switch import switch_from_front, switch_to

    if target is not None:
        return switch_to(cfg, start, target, threads, config), None, None, cfg, text
    fronts, used_seed, cfg, text = _fronts(cfg, text, config, start, run, seed, population, generations, threads,
                                           quiet, from_given)
    return switch_from_front(cfg, fronts["archive"], start, w, threads, config), fronts, used_seed, cfg, text


def _fronts(cfg, text, config, start, run, seed, population, generations, threads, quiet, from_given):
    """(fronts, seed, config, text) TOPSIS picks from: a finished run's (its start and force
    objective checked against the config's) or a fresh search's from ``start``."""
    from granforce.pipeline.switch import run_fronts, switch_objectives, with_start

    force_obj, flips_obj = switch_objectives(cfg, config)
    if run is not None:
        origin = "--from" if from_given else f"{config}: objective {flips_obj.name} start"
        fronts = run_fronts(run, start, force_obj.name, origin, config)
        return fronts, fronts["archive"].seed, cfg, text
    used_seed = cfg.afpo.seed if seed is None else seed
    cfg, text = with_start(cfg, text, flips_obj, start, str(config))
    return _search(cfg, text, used_seed, threads, population, generations, quiet=quiet), used_seed, cfg, text


def _refuse_search_with_run(run, seed, population, generations) -> None:
    for flag, value in (("--seed", seed), ("--population", population), ("--generations", generations)):
        if run is not None and value is not None:
            raise UserError(f"{flag} {value}: a new search takes it; --run {run} reuses a finished one")


def _search(cfg, text: str, seed: int, threads, population=None, generations=None, quiet=False) -> dict:
    """The fronts of a fresh search (granforce.pipeline.switch.search_fronts), on a progress bar."""
    from granforce.pipeline.switch import search_fronts

    bar = None if quiet else progress_bar()
    with bar if bar is not None else contextlib.nullcontext():
        task = None if bar is None else bar.add_task(f"search, seed {seed}", total=generations or cfg.afpo.generations,
                                                     best="-", mean="-", rate="-")
        done = [0]

        def progress(p):
            done[0] = p.generation + 1
            if bar is not None:
                show_generation(bar, task, p)

        try:
            return search_fronts(cfg, text, seed, threads, population, generations, progress)
        except KeyboardInterrupt:
            raise Interrupted(f"interrupted after {done[0]} of {generations or cfg.afpo.generations} generations of "
                              f"the search (seed {seed}), which keeps no run file; nothing was written. To keep one: "
                              "granforce evolve CONFIG --out RUN.h5, then switch --run RUN.h5") from None


def _print(p: dict) -> None:
    from granforce.pipeline.switch import genome_name

    picked = "target named by --to" if p["weights"] is None else \
        f"W = [{p['weights'][0]:g}, {p['weights'][1]:g}] ({p['normalize']})"
    t = Table(title=f"switching plan  {picked}" + (f"  ({p['scene']})" if "scene" in p else ""))
    t.add_column("")
    t.add_column("before", justify="right")
    t.add_column("after", justify="right")
    t.add_row("genome", genome_name(p["from"]), genome_name(p["to"]))
    # a composed scene's forces in a box are in the law's units (p["units"]), else over F_i
    unit = p.get("units", "F_i")
    for i, (a, b) in enumerate(zip(p["forces_before"], p["forces_after"])):
        t.add_row(f"F_o,{i + 1} / F_i" if unit == "F_i" else f"F_o,{i + 1} ({unit})", f"{a:.6f}", f"{b:.6f}")
    t.add_row(p["objective"], f"{p['value_before']:.6f}", f"{p['value_after']:.6f}")
    out_console.print(t)
    heat = ", ".join(map(str, p["heat"])) or "none"
    cool = ", ".join(map(str, p["cool"])) or "none"
    out_console.print(f"heat (stiff -> soft): {heat}")
    out_console.print(f"let cool (soft -> stiff): {cool}")
    out_console.print(f"changes: {p['changes']}" + ("" if p["score"] is None else f"   TOPSIS score: {p['score']:.6f}"))
    if "in_place" in p:
        _print_in_place(p["in_place"], p.get("units", "F_i"))
    if not p["thermal_feasible"]:
        out_console.print(f"the heat model cannot make this switch: {p['thermal_reason']}")
        return
    steps = "; ".join(f"heat {', '.join(map(str, g['heat']))} at {g['power_W']:g} W" for g in p["schedule"])
    out_console.print(f"schedule: {steps or 'nothing to heat'}; then hold the target "
                      f"({p['holding_W_after']:.2f} W, was {p['holding_W_before']:.2f} W)")
    peak = max(p["peak_stiff_C"].values(), default=None)
    out_console.print(f"time: {p['duration_s']:.0f} s (molten after {p['molten_s']:.0f} s, solid after "
                      f"{p['solidified_s']:.0f} s)   energy: {p['energy_J']:.0f} J   hottest stiff particle: "
                      + ("-" if peak is None else f"{peak:.1f} C"))


def _print_in_place(m: dict, unit: str = "F_i") -> None:
    end = " ".join(f"{v:.6f}" for v in m["forces_end"])
    fresh = " ".join(f"{v:.6f}" for v in m["forces_fresh"])
    span = "" if m["path"][-1]["time_s"] is None else f" over {m['path'][-1]['time_s']:.1f} s"
    out_console.print(f"in place ({m['steps']} {m['schedule']} steps{span}): F_o,p {'/ F_i' if unit == 'F_i' else f'({unit})'} at the end {end}; "
                      f"the target assembled fresh {fresh}")
    verdict = "the same state as" if m["same_state"] else "not the same state as"
    out_console.print(f"in place ends on {verdict} the target assembled fresh (largest contact force difference "
                      f"{m['max_difference']:.3g} {unit})")
    for what, key in (("contact network changed at", "rearranged"), ("split at", "split"),
                      ("taken by md at", "md_steps"), ("ended on no minimum at", "failed")):
        if m.get(key):
            out_console.print(f"steps {what}: {', '.join(map(str, m[key]))}")
    if m.get("slid"):
        out_console.print("contacts at the Coulomb limit: " + ", ".join(f"{c} at step {s}" for s, c in m["slid"]))
    for leg in m["cycles"] or ():
        away = "drift from the start's own state" if leg["leg"] % 2 == 0 else "off the target assembled fresh"
        out_console.print(f"cycle {(leg['leg'] + 1) // 2}, at {'the start' if leg['leg'] % 2 == 0 else 'the target'}:"
                          f" F_o,p / F_i {' '.join(f'{v:.6f}' for v in leg['forces_end'])} ({away} "
                          f"{leg['max_difference']:.3g} F_i)")
