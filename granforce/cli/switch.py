"""granforce switch: the plan that reconfigures a packing (docs/switching.md).

Runs the bi-objective search (force up, flips down) from the start genome, or reuses a finished
run, picks one solution of the archive front by TOPSIS and reports which particles to heat and
to let cool, the forces before and after from the simulator, and the energy estimate.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np
import typer

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console
from granforce.errors import UserError

# a front value and a fresh solve of the same genome in the same scene agree to the solver
# tolerance; a larger gap means the run was made with another scene or objective
FRONT_VALUE_TOL = 1e-6


def _objectives(cfg, source: Path):
    force = [o for o in cfg.objectives if o.kind == "force"]
    flips = [o for o in cfg.objectives if o.kind == "flips"]
    if len(force) != 1 or len(flips) != 1:
        raise UserError(f"{source}: key 'objectives': switch needs exactly one force objective and one flips "
                        f"objective, found {len(force)} and {len(flips)}")
    return force[0], flips[0]


def _with_start(cfg, text: str, flips_obj, start: str, origin: str):
    """The config (and its text, for provenance) with the flips objective's start replaced."""
    from granforce.config import config_yaml

    if start == _bits(flips_obj.start, cfg.scene.n_particles):
        return cfg, text
    objectives = [o.model_copy(update={"start": start}) if o is flips_obj else o for o in cfg.objectives]
    cfg = cfg.model_copy(update={"objectives": objectives})
    head = f"# {origin} with the start of objective {flips_obj.name} replaced by --from {start}\n"
    return cfg, head + config_yaml(cfg)


def _bits(start: str, n: int) -> str:
    from granforce.genome import genome_to_str, parse_genome
    from granforce.genome import resolve_named

    return genome_to_str(parse_genome(resolve_named(start) or start, n))


def _search(cfg, text: str, seed: int, threads, population=None, generations=None, quiet=False) -> dict:
    """Run the bi-objective AFPO (granforce.pipeline.evolve.evolve) and return its two fronts."""
    import contextlib

    from granforce.cli.evolve import _update, progress_bar
    from granforce.cli.topsis import RunFront
    from granforce.pipeline.evolve import evolve

    bar = None if quiet else progress_bar()
    with bar if bar is not None else contextlib.nullcontext():
        task = None if bar is None else bar.add_task(f"search, seed {seed}", total=generations or cfg.afpo.generations,
                                                     best="-", mean="-", rate="-")
        done = [0]

        def progress(p):
            done[0] = p.generation + 1
            if bar is not None:
                _update(bar, task, p)

        try:
            s = evolve(cfg, text, seed, out_path=None, population=population, generations=generations,
                       progress=progress, threads=threads)
        except KeyboardInterrupt:
            from granforce.errors import Interrupted

            raise Interrupted(f"interrupted after {done[0]} of {generations or cfg.afpo.generations} generations of "
                              f"the search (seed {seed}), which keeps no run file; nothing was written. To keep one: "
                              "granforce evolve CONFIG --out RUN.h5, then switch --run RUN.h5") from None
    force = next(o.name for o in cfg.objectives if o.kind == "force")
    flips = next(o.name for o in cfg.objectives if o.kind == "flips")
    fronts = {}
    for which, points in (("archive", s.front_archive), ("final", s.front_final)):
        fronts[which] = RunFront(Path(f"the search (seed {seed})"), which, [p.genome for p in points],
                                 np.array([p.flips for p in points], np.int64),
                                 np.array([p.value for p in points], float), force, flips, s.start, seed, text)
    if fronts["archive"].flips.size == 0:
        raise UserError(f"the search (seed {seed}) found no converged genome; check the config's solver settings")
    return fronts


@app.command("switch")
def switch_cmd(
    config: Path = typer.Argument(..., help="YAML case definition with a force and a flips objective (configs/case3.yaml)."),
    from_: Optional[str] = typer.Option(None, "--from", help="Start genome (23 bits) or name (C*, C1*, C1*m, C2*); "
                                        "default: the flips objective's start."),
    weights: Optional[str] = typer.Option(None, "--weights", help="W_FLIPS,W_FORCE for TOPSIS (default: switch.weights, 0.5,0.5)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, help="Seed of the search (default: afpo.seed)."),
    population: Optional[int] = typer.Option(None, "--population", min=2, help="Population of the search (default: afpo.population)."),
    generations: Optional[int] = typer.Option(None, "--generations", min=1, help="Generations of the search (default: afpo.generations)."),
    run: Optional[Path] = typer.Option(None, "--run", help="Reuse the archive front of a finished run instead of searching."),
    out: Optional[Path] = typer.Option(None, "--out", help="HDF5 file with the plan, the ranking and the fronts."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG of the packings before and after."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace existing output files."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
    threads: Optional[int] = typer.Option(None, "--threads", min=1, help="Numba threads (default: all cores)."),
):
    """Pick a target packing by TOPSIS and print the switching plan from the start to it."""
    from granforce.cli.simulate import resolve_genome_arg
    from granforce.cli.topsis import load_front, parse_weights
    from granforce.config import load_config, objective_specs, scene_from_config, solver_settings, start_genome
    from granforce.genome import genome_to_str
    from granforce.search.topsis import rank_front

    cfg, text = load_config(config)
    force_obj, flips_obj = _objectives(cfg, config)
    n = cfg.scene.n_particles
    if from_ is not None:
        start = resolve_genome_arg(from_, n, "--from")
    else:
        start = genome_to_str(start_genome(flips_obj, n))
    w = parse_weights(weights) if weights is not None else tuple(float(v) for v in cfg.switch.weights)
    for flag, value in (("--seed", seed), ("--population", population), ("--generations", generations)):
        if run is not None and value is not None:
            raise UserError(f"{flag} {value}: a new search takes it; --run {run} reuses a finished one")
    out = check_new_output(out, overwrite)
    plot = check_new_output(plot, overwrite, figure=True)
    if plot is not None:
        check_new_output(heat_plot_path(plot), overwrite, figure=True)
    if out is not None and plot is not None and out.resolve() == plot.resolve():
        raise UserError(f"--out and --plot are the same file {out}")

    if run is not None:
        fronts = {"archive": load_front(run, "archive")}
        try:
            fronts["final"] = load_front(run, "final")
        except UserError:
            pass  # the final-population front is optional here
        front = fronts["archive"]
        if front.start != start:
            origin = "--from" if from_ is not None else f"{config}: objective {flips_obj.name} start"
            raise UserError(f"{run}: its front starts from {front.start}, but {origin} is {start}")
        if front.force_objective != force_obj.name:
            raise UserError(f"{run}: its front maximises {front.force_objective}, but {config} asks for "
                            f"{force_obj.name}")
        used_seed = front.seed
    else:
        used_seed = cfg.afpo.seed if seed is None else seed
        cfg, text = _with_start(cfg, text, flips_obj, start, str(config))
        fronts = _search(cfg, text, used_seed, threads, population, generations, quiet=json_out)
        front = fronts["archive"]

    from granforce.config import thermal_params
    from granforce.design.objectives import evaluate
    from granforce.design.switching import switching_plan

    scene = scene_from_config(cfg)
    settings = solver_settings(cfg, threads)
    spec = next(s for s in objective_specs(cfg) if s.name == force_obj.name)
    genomes, flips, values = list(front.genomes), front.flips, front.values
    # Leaving the packing as it is is always an option; a search that never evaluated the start
    # itself lacks the front's 0-flip point, so it is added here.
    start_added = not np.any(flips == 0)
    if start_added:
        from granforce.design.evaluate import simulate_genomes

        sim = simulate_genomes(scene, [start], settings, [spec])
        if not sim.result.converged[0]:
            raise UserError(f"start genome {start}: the simulator did not converge ({sim.result.reason(0)})")
        genomes, flips, values = [start] + genomes, np.r_[0, flips], np.r_[sim.objectives[0, 0], values]
    ranking = rank_front(genomes, flips, values, w, cfg.switch.normalize)
    best = ranking.best
    target = ranking.genomes[best]
    plan = switching_plan(scene, start, target, settings, thermal_params(cfg))
    both = np.stack([np.frombuffer(g.encode(), np.uint8) - ord("0") for g in (plan.start, plan.target)])
    before_value, after_value = evaluate([spec], both, np.stack([plan.forces_before, plan.forces_after]))[:, 0]
    if abs(after_value - ranking.values[best]) > FRONT_VALUE_TOL:
        raise UserError(f"{front.path}: the front gives {force_obj.name} = {ranking.values[best]:.8f} for {target}, "
                        f"but {config} simulates {after_value:.8f}; was the run made with another scene?")

    payload = {
        "from": plan.start,
        "to": plan.target,
        "heat": plan.heat,
        "cool": plan.cool,
        "changes": plan.changes,
        "forces_before": plan.forces_before.tolist(),
        "forces_after": plan.forces_after.tolist(),
        "objective": force_obj.name,
        "value_before": float(before_value),
        "value_after": float(after_value),
        **_heat_payload(plan.heat_plan),
        "weights": list(w),
        "normalize": cfg.switch.normalize,
        "score": float(ranking.result.scores[best]),
        "candidates": len(genomes),
        "start_added": bool(start_added),
        "run": None if run is None else str(run),
        "seed": used_seed,
        # the search's budget (None with --run: the run file holds its own)
        "population": None if run is not None else int(population or cfg.afpo.population),
        "generations": None if run is not None else int(generations or cfg.afpo.generations),
    }
    if out is not None:
        from granforce.io.switch_h5 import write_switch

        write_switch(out, payload, ranking, fronts, text, used_seed)
    if plot is not None:
        _plot(plot, scene, plan, spec, thermal_params(cfg))
    if json_out:
        emit_json(payload)
        return
    _print(payload)


def _heat_payload(h) -> dict:
    """The switch in time and energy (granforce.thermal.schedule.SwitchHeat); None where no
    schedule can make it, with the reason."""
    ok = h.feasible
    return {
        "energy_J": float(h.energy_J) if ok else None,
        "duration_s": float(h.duration_s) if ok else None,
        "schedule": h.schedule.describe() if ok else [],
        "peak_stiff_C": {str(k): v for k, v in h.peak_stiff_C.items()},
        "molten_s": float(h.molten_s) if ok else None,
        "solidified_s": float(h.solidified_s) if ok else None,
        "holding_W_before": float(h.hold_start.power_W) if h.hold_start.holdable else None,
        "holding_W_after": float(h.hold_target.power_W) if h.hold_target.holdable else None,
        "thermal_feasible": bool(ok),
        "thermal_reason": h.reason,
    }


def _name(genome: str) -> str:
    from granforce.genome import NAMED_GENOMES

    names = [k for k, v in NAMED_GENOMES.items() if v == genome]
    return f"{genome} ({names[0]})" if names else genome


def _plot(path: Path, scene, plan, spec, params) -> None:
    from granforce.dem.geometry.contacts import contact_network
    from granforce.plots.switching import switch_figure

    nets = []
    for q, g in ((plan.q_before, plan.start), (plan.q_after, plan.target)):
        k = scene.stiffness(np.frombuffer(g.encode(), np.uint8) - ord("0"))
        nets.append(contact_network(q, k, scene.radius, scene.active, scene.width))
    switch_figure(path, scene, plan, nets, outputs=spec.particles,
                  titles=(f"before: {_name(plan.start)}", f"after: {_name(plan.target)}"))
    if plan.heat_plan.feasible:
        from granforce.plots.thermal import switch_heat_figure

        a = np.frombuffer(plan.start.encode(), np.uint8) - ord("0")
        b = np.frombuffer(plan.target.encode(), np.uint8) - ord("0")
        groups = [np.flatnonzero(m).tolist() for m in ((a == 1) & (b == 0), (a == 0) & (b == 1), (a == 1) & (b == 1))]
        switch_heat_figure(heat_plot_path(path), plan.heat_plan, params, *groups)


def heat_plot_path(path: Path) -> Path:
    """Where --plot's companion figure, the switch in time, goes: NAME_heat.EXT beside it."""
    return path.with_name(f"{path.stem}_heat{path.suffix}")


def _print(p: dict) -> None:
    from rich.table import Table

    t = Table(title=f"switching plan  W = [{p['weights'][0]:g}, {p['weights'][1]:g}] ({p['normalize']})")
    t.add_column("")
    t.add_column("before", justify="right")
    t.add_column("after", justify="right")
    t.add_row("genome", _name(p["from"]), _name(p["to"]))
    for i, (a, b) in enumerate(zip(p["forces_before"], p["forces_after"])):
        t.add_row(f"F_o,{i + 1} / F_i", f"{a:.6f}", f"{b:.6f}")
    t.add_row(p["objective"], f"{p['value_before']:.6f}", f"{p['value_after']:.6f}")
    out_console.print(t)
    heat = ", ".join(map(str, p["heat"])) or "none"
    cool = ", ".join(map(str, p["cool"])) or "none"
    out_console.print(f"heat (stiff -> soft): {heat}")
    out_console.print(f"let cool (soft -> stiff): {cool}")
    out_console.print(f"changes: {p['changes']}   TOPSIS score: {p['score']:.6f}")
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
