"""granforce evolve: Age-Fitness Pareto Optimization of a case, one run file per seed."""
from __future__ import annotations

import shlex
from pathlib import Path
from typing import Optional

import h5py
import typer

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, err_console
from granforce.cli.evolve_gradient import gradient_cmd
from granforce.cli.runs import print_runs, progress_bar, show_generation
from granforce.errors import Interrupted, UserError
from granforce.io.enumerate_h5 import check_table
from granforce.pipeline.evolve import validate_config
from granforce.pipeline.seed_plan import SeedPlan, check_run_size, draw_runs, figure_paths, plan_seeds
from granforce.pipeline.seeds import SeedJob, dask_address, evolve_seeds, seeds_of


def _seed_done_line(quiet: bool):
    """One line on stderr as each seed finishes on the cluster."""
    def done(r):
        if quiet:
            return
        s = r.summary
        name, value = next(iter(s.best["objectives"].items()))
        note = ""
        if r.recovered_after is not None:
            note = f"; a worker died, resumed its run file after generation {r.recovered_after}"
        elif r.restarted:
            note = "; a worker died before its first generation was saved, started over"
        err_console.print(f"seed {s.seed}: done on {r.worker} in {s.seconds:.1f} s, best {name} {value:.6g}{note}",
                          markup=False, highlight=False)

    return done


@app.command("evolve")
def evolve_cmd(
    config: Path = typer.Argument(..., help="YAML case definition (objectives and afpo sections)."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, help="Seed of the run (default: afpo.seed)."),
    seeds: Optional[str] = typer.Option(None, "--seeds", help="Several seeds, e.g. 1-5 or 1,3,7: one run file each."),
    population: Optional[int] = typer.Option(None, "--population", min=2, help="Population size P (default: afpo.population)."),
    generations: Optional[int] = typer.Option(None, "--generations", min=1,
                                              help="Generations G, counting the initial one (default: afpo.generations)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Run file (HDF5); with --seeds it must hold {seed}."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace existing output files."),
    resume: bool = typer.Option(False, "--resume", help="Continue the run file(s) from the last complete generation."),
    jobs: int = typer.Option(1, "--jobs", min=1, help="Seeds run in parallel (processes)."),
    threads: Optional[int] = typer.Option(None, "--threads", min=1, help="Numba threads per run."),
    forces: Optional[Path] = typer.Option(None, "--forces", help="Read each pattern's forces from an enumerate file of "
                                          "the same scene and solver instead of solving it (the same values)."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Also write the figures: PREFIX_curves.png, PREFIX_best.png (and PREFIX_front.png)."),
    json_out: bool = typer.Option(False, "--json", help="Print JSON instead of tables; no progress bar."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler",
                                            help="Run each seed as one task on a Dask cluster: tcp://HOST:PORT."),
    max_minutes: float = typer.Option(600.0, "--max-minutes", help="Refuse when the time estimate exceeds this."),
    algorithm: str = typer.Option("afpo", "--algorithm", help="afpo, or gradient: greedy flips ranked by the "
                                  "adjoint's dO/dk (docs/design.md, \"Gradient design\")."),
    evaluations: Optional[int] = typer.Option(None, "--evaluations", min=2, help="gradient: the budget of "
                                              "evaluations, solves and adjoints (default: gradient.evaluations); "
                                              "a static gate's: designs, for either algorithm."),
    objective: Optional[str] = typer.Option(None, "--objective", help="Search this one of the config's objectives "
                                            "(static gates, docs/gates.md)."),
):
    """Evolve soft/stiff patterns with Age-Fitness Pareto Optimization (see docs/afpo.md)."""
    from granforce.config import load_config
    from granforce.pipeline.gradient_run import check_algorithm

    check_algorithm(algorithm)
    cfg, text = load_config(config)
    if cfg.is_static_gate or objective is not None:
        from granforce.cli.gates import evolve_gate_cmd

        return evolve_gate_cmd(cfg, text, config, seed, seeds, out, overwrite, resume, json_out, algorithm, evaluations,
                               objective, {"--population": population, "--generations": generations, "--threads": threads,
                                           "--jobs": jobs if jobs > 1 else None, "--forces": forces, "--plot": plot,
                                           "--scheduler": scheduler})
    validate_config(cfg, "evolve", str(config))
    if algorithm == "gradient":
        given = {"--population": population, "--generations": generations, "--forces": forces,
                 "--scheduler": scheduler, "--plot": plot}
        gradient_cmd(cfg, text, config, seed, seeds, out, overwrite, resume, jobs, threads, json_out, evaluations,
                     [k for k, v in given.items() if v is not None])
        return
    if evaluations is not None:
        raise UserError("--evaluations is the gradient design's budget; AFPO's is --population x --generations")
    seed_list = seeds_of(cfg, seed, seeds)
    address = dask_address(scheduler, cfg, config)
    _check_flags(address, jobs, resume, out, overwrite, plot)
    plan = plan_seeds(cfg, text, seed_list, out, resume, population, generations)
    _check_outputs(plan, resume, plot, overwrite)
    if forces is not None:
        check_table(forces, cfg)
    check_run_size(cfg, plan, jobs, threads, forces, max_minutes)
    jobs_list = [SeedJob(text, str(config), s, p, population, generations, resume and s not in plan.fresh, overwrite,
                         threads, forces)
                 for s, p in zip(plan.seeds, plan.paths)]
    if not json_out:
        _say_complete(plan)
    try:
        runs = _run_seeds(plan, jobs_list, jobs, address, json_out)
    except KeyboardInterrupt as exc:
        # without word from the runner (the cluster path), a seed with no file never began
        not_started = getattr(exc, "not_started", None)
        if not_started is None:
            not_started = [s for s, p in zip(plan.seeds, plan.paths) if p is not None and not p.exists()]
        raise Interrupted(_interrupted(config, seeds, seed, out, plan, population, generations, jobs, threads,
                                       scheduler, forces, not_started, resume, overwrite)) from None
    written = draw_runs(plot, plan.paths) if plot is not None else []
    if json_out:
        payload = [r.to_json() for r in runs]
        for r in payload:
            if written:
                r["figures"] = written
        emit_json(payload[0] if len(seed_list) == 1 else {"runs": payload})
        return
    print_runs([getattr(r, "summary", r) for r in runs], written, plan.complete)


def _check_flags(address, jobs: int, resume: bool, out, overwrite: bool, plot) -> None:
    if address is not None and jobs > 1:
        raise UserError("--jobs runs seeds in local processes; with a Dask scheduler its workers run them (drop --jobs)")
    if resume and out is None:
        raise UserError("--resume needs --out RUN.h5 (the file to continue)")
    if resume and overwrite:
        raise UserError("give --resume or --overwrite, not both")
    if plot is not None and out is None:
        raise UserError("--plot draws from the run files; pass --out as well")


def _check_outputs(plan: SeedPlan, resume: bool, plot: Optional[Path], overwrite: bool) -> None:
    """Refuse run files (unless resumed) and figures that would write over a file."""
    for p in [] if resume else plan.paths:
        if p is not None:
            check_new_output(p, overwrite)
    for p in [] if plot is None else figure_paths(plot):
        check_new_output(p, overwrite)


def _say_complete(plan: SeedPlan) -> None:
    for s, p in zip(plan.seeds, plan.paths):
        if s in plan.complete:
            err_console.print(f"{p}: already complete ({plan.totals[s]} generations); nothing to resume. "
                              "Pass a larger --generations to extend it.", markup=False, highlight=False)


def _run_seeds(plan: SeedPlan, jobs_list, jobs: int, address, quiet: bool) -> list:
    """The seeds run, each on its own bar unless ``quiet`` or on a cluster (a line as each ends)."""
    bar = None if quiet or address is not None or not plan.running else progress_bar()
    tasks = {}
    if bar is not None:
        bar.start()
        for s in plan.running:
            tasks[s] = bar.add_task(f"seed {s}", total=plan.totals[s], best="-", mean="-", rate="-")
    try:
        return evolve_seeds(jobs_list, processes=jobs, scheduler=address,
                            on_progress=None if bar is None else lambda p: show_generation(bar, tasks[p.seed], p),
                            on_done=_seed_done_line(quiet))
    finally:
        if bar is not None:
            bar.stop()


def _interrupted(config, seeds, seed, out, plan: SeedPlan, population, generations, jobs, threads,
                 scheduler, forces=None, not_started=(), resume=False, overwrite=False) -> str:
    """What an interrupted evolve kept, and the commands that continue it: ``--resume`` for the
    seeds that have a run file, and a fresh start for those that never began."""
    if out is None:
        return "interrupted; nothing was kept (no --out run file)"
    seed_list = plan.seeds
    kept, go_on, fresh = [], [], []
    for s, p in zip(seed_list, plan.paths):
        done = _generations_complete(p)
        if resume or (s not in not_started and p.exists()):
            if done >= plan.totals[s]:
                kept.append(f"{p}: complete")
                continue
            kept.append(f"{p}: no complete generation" if done == 0 else f"{p}: generations 0-{done - 1} complete")
            go_on.append(s)
        else:
            fresh.append(s)
    if fresh:
        kept.append(f"seed{'s' if len(fresh) > 1 else ''} {', '.join(map(str, fresh))}: not started")

    def command(chosen, tail):
        cmd = ["granforce", "evolve", str(config)]
        if seeds is None:
            cmd += [] if seed is None else ["--seed", str(seed)]
        else:
            cmd += ["--seeds", seeds if chosen == seed_list else ",".join(map(str, chosen))]
        for flag, value in (("--population", population), ("--generations", generations), ("--threads", threads),
                            ("--scheduler", scheduler), ("--forces", forces)):
            if value is not None:
                cmd += [flag, str(value)]
        if jobs > 1:
            cmd += ["--jobs", str(jobs)]
        return shlex.join(cmd + ["--out", str(out)] + tail)

    steps = []
    if go_on:
        steps.append(f"Continue with: {command(go_on, ['--resume'])}")
    if fresh:
        start = command(fresh, ["--overwrite"] if overwrite else [])
        steps.append(f"and start the rest with: {start}" if go_on else f"Start them with: {start}")
    if not steps:
        steps.append("Nothing is left to run")
    return f"interrupted; {'; '.join(kept)}. {'; '.join(steps)}"


def _generations_complete(path) -> int:
    try:
        with h5py.File(path, "r", locking=False) as h5:
            return int(h5.attrs.get("generations_complete", 0))
    except (OSError, KeyError, ValueError):
        return 0
