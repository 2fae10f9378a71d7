"""granforce evolve: Age-Fitness Pareto Optimization of a case, one run file per seed."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, err_console, out_console
from granforce.errors import Interrupted, UserError
from granforce.pipeline.evolve import design_text
from granforce.pipeline.seeds import SeedJob, dask_address, evolve_seeds, parse_seeds, seed_path


def progress_bar(unit: str = "gen", second: str = "mean"):
    """``second`` names the other value shown beside the best: AFPO's population mean, the
    gradient design's current pattern."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(
        TextColumn("{task.description}"), BarColumn(),
        TextColumn(unit + " {task.completed:.0f}/{task.total:.0f}"),
        TextColumn("best {task.fields[best]}"), TextColumn(second + " {task.fields[mean]}"),
        TextColumn("{task.fields[rate]} evals/s"), TimeElapsedColumn(),
        console=err_console, transient=False,
    )


def _update(bar, task, p) -> None:
    rate = p.solves_now / p.seconds if p.seconds > 0 else 0.0
    bar.update(task, completed=p.generation + 1, total=p.generations, best=f"{p.best:.6f}", mean=f"{p.mean:.6f}",
               rate=f"{rate:,.0f}")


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
                                              "evaluations, solves and adjoints (default: gradient.evaluations)."),
):
    """Evolve soft/stiff patterns with Age-Fitness Pareto Optimization (see docs/afpo.md)."""
    from granforce.config import load_config
    from granforce.pipeline.gradient_run import check_algorithm

    check_algorithm(algorithm)
    cfg, text = load_config(config)
    from granforce.pipeline.evolve import validate_config

    validate_config(cfg, "evolve", str(config))
    if algorithm == "gradient":
        from granforce.cli.evolve_gradient import gradient_cmd

        given = {"--population": population, "--generations": generations, "--forces": forces,
                 "--scheduler": scheduler, "--plot": plot}
        gradient_cmd(cfg, text, config, seed, seeds, out, overwrite, resume, jobs, threads, json_out, evaluations,
                     [k for k, v in given.items() if v is not None])
        return
    if evaluations is not None:
        raise UserError("--evaluations is the gradient design's budget; AFPO's is --population x --generations")
    if seed is not None and seeds is not None:
        raise UserError("give --seed or --seeds, not both")
    seed_list = parse_seeds(seeds) if seeds is not None else [cfg.afpo.seed if seed is None else seed]
    several = len(seed_list) > 1
    address = dask_address(scheduler, cfg, config)
    if address is not None and jobs > 1:
        raise UserError("--jobs runs seeds in local processes; with a Dask scheduler its workers run them (drop --jobs)")
    if resume and out is None:
        raise UserError("--resume needs --out RUN.h5 (the file to continue)")
    if resume and overwrite:
        raise UserError("give --resume or --overwrite, not both")
    if plot is not None and out is None:
        raise UserError("--plot draws from the run files; pass --out as well")
    paths = [seed_path(out, s, several) for s in seed_list]
    if out is not None and len({str(p) for p in paths}) != len(paths):
        raise UserError(f"--out {out}: several seeds would write the same file")
    totals = {}
    complete = set()
    left = {}   # seed -> (population, generations still to run)
    for s, p in zip(seed_list, paths):
        totals[s] = generations or cfg.afpo.generations
        left[s] = (population or cfg.afpo.population, totals[s])
        if p is None:
            continue
        if resume:
            from granforce.io.run_h5 import check_resumable

            attrs = check_resumable(p, "evolve", text, s, population, generations)
            if str(attrs.get("algorithm", "afpo")) != "afpo":
                raise UserError(f"{p}: is a {attrs['algorithm']} run file; resume it with --algorithm {attrs['algorithm']}")
            totals[s] = generations or int(attrs["generations"])
            done = int(attrs["generations_complete"])
            left[s] = (int(attrs["population"]), totals[s] - done)
            if done >= totals[s]:
                complete.add(s)
        else:
            check_new_output(p, overwrite)
    if plot is not None:
        from granforce.plots.evolution import FIGURES

        for name in FIGURES:
            if name != "histogram":
                check_new_output(Path(f"{plot}_{name}.png"), overwrite)
    if forces is not None:
        from granforce.io.enumerate_h5 import check_table

        check_table(forces, cfg)
    _check_size(cfg, config, {s: v for s, v in left.items() if s not in complete}, jobs, threads, forces,
                max_minutes)
    jobs_list = [SeedJob(text, str(config), s, p, population, generations, resume, overwrite, threads, forces)
                 for s, p in zip(seed_list, paths)]

    for s, p in zip(seed_list, paths):
        if s in complete and not json_out:
            err_console.print(f"{p}: already complete ({totals[s]} generations); nothing to resume. "
                              "Pass a larger --generations to extend it.", markup=False, highlight=False)
    running = [s for s in seed_list if s not in complete]
    bar = None if json_out or address is not None or not running else progress_bar()
    tasks = {}
    if bar is not None:
        bar.start()
        for s in running:
            tasks[s] = bar.add_task(f"seed {s}", total=totals[s], best="-", mean="-", rate="-")
    try:
        runs = evolve_seeds(jobs_list, processes=jobs, scheduler=address,
                            on_progress=None if bar is None else lambda p: _update(bar, tasks[p.seed], p),
                            on_done=_seed_done_line(json_out))
    except KeyboardInterrupt as exc:
        if bar is not None:
            bar.stop()
            bar = None
        # without word from the runner (the cluster path), a seed with no file never began
        not_started = getattr(exc, "not_started", None)
        if not_started is None:
            not_started = [s for s, p in zip(seed_list, paths) if p is not None and not p.exists()]
        raise Interrupted(_interrupted(config, seeds, seed, out, paths, seed_list, population, generations, jobs,
                                       threads, scheduler, forces, not_started, resume, overwrite, totals)) from None
    finally:
        if bar is not None:
            bar.stop()
    results = [getattr(r, "summary", r) for r in runs]
    written = []
    if plot is not None:
        from granforce.plots.evolution import planned, write_figures
        from granforce.io.run_h5 import read_run

        drawn = [read_run(p) for p in paths]
        figs = planned(plot, drawn, [])
        write_figures(figs, drawn, [])
        written = [str(v) for v in figs.values()]
    if json_out:
        payload = [r.to_json() for r in runs]
        for r in payload:
            if written:
                r["figures"] = written
        emit_json(payload[0] if not several else {"runs": payload})
        return
    _report(results, written, complete)


def _check_size(cfg, config, left, jobs, threads, forces, max_minutes) -> None:
    """Refuse, before any file is made, a run that cannot fit in memory or would take longer
    than --max-minutes (a generation of a huge population gives no progress for hours)."""
    import math

    from granforce.pipeline.evolve import available_memory, estimate_run

    if not math.isfinite(max_minutes) or max_minutes <= 0:
        raise UserError(f"--max-minutes {max_minutes:g}: expected a positive number of minutes")
    if not left:
        return
    P = max(p for p, _ in left.values())
    G = max(g for _, g in left.values())
    est = estimate_run(cfg, P, G, threads, forces)
    free = available_memory()
    at_once = min(len(left), jobs)
    if est.bytes * at_once > free:
        runs = f" ({at_once} runs at once)" if at_once > 1 else ""
        raise UserError(f"--population {P:,}{runs} would need about {_gb(est.bytes * at_once)} of memory "
                        f"(Pareto tournaments of {est.pool:,} genomes), more than the {_gb(free)} available")
    seconds = est.seconds * math.ceil(len(left) / jobs)
    if seconds > max_minutes * 60:
        from granforce.cli.enumerate_patterns import _human

        raise UserError(f"--population {P:,} over {G:,} generations would take up to about {_human(seconds)} "
                        f"(limit --max-minutes {max_minutes:g})")


def _gb(n: float) -> str:
    return f"{n / 1e9:,.1f} GB" if n < 1e12 else f"{n / 1e12:,.0f} TB"


def _interrupted(config, seeds, seed, out, paths, seed_list, population, generations, jobs, threads,
                 scheduler, forces=None, not_started=(), resume=False, overwrite=False, totals=None) -> str:
    """What an interrupted evolve kept, and the commands that continue it: ``--resume`` for the
    seeds that have a run file, and a fresh start for those that never began."""
    import shlex

    if out is None:
        return "interrupted; nothing was kept (no --out run file)"
    kept, go_on, fresh = [], [], []
    for s, p in zip(seed_list, paths):
        done = _generations_complete(p)
        if resume or (s not in not_started and p.exists()):
            if totals is not None and done >= totals[s]:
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
    import h5py

    try:
        with h5py.File(path, "r", locking=False) as h5:
            return int(h5.attrs.get("generations_complete", 0))
    except (OSError, KeyError, ValueError):
        return 0


def _report(results, figures, complete=frozenset()) -> None:
    from rich.table import Table

    t = Table(title="granforce evolve")
    t.add_column("")
    for r in results:
        t.add_column(f"seed {r.seed}", justify="right")
    rows = [("best genome", [design_text(r.best) for r in results])]
    for name in results[0].best["objectives"]:
        rows.append((f"best: {name}", [f"{r.best['objectives'][name]:.10g}" for r in results]))
    rows += [
        ("first generation of best", [str(r.first_generation_of_best) for r in results]),
        ("generations (P)", [f"{r.generations} ({r.population})" for r in results]),
        ("evaluations", [f"{r.evaluations:,}" for r in results]),
        ("evaluations to best", [f"{r.evaluations_to_best:,}" for r in results]),
        ("cache hits", [f"{r.cache_hits:,}" for r in results]),
        ("not converged", [str(r.not_converged) for r in results]),
        ("file", [str(r.path or "-") for r in results]),
    ]
    for label, values in rows:
        t.add_row(label, *values)
    out_console.print(t)
    for r in results:
        if r.resumed_from_generation is not None and r.seed not in complete:   # stderr said it was complete
            out_console.print(f"seed {r.seed}: resumed after generation {r.resumed_from_generation}, "
                              f"{r.evaluations_after_resume:,} evaluations after resuming")
    for r in results:
        if r.pareto is None:
            continue
        names = list(r.pareto["pareto_archive"][0]["objectives"]) if r.pareto["pareto_archive"] else []
        ft = Table(title=f"seed {r.seed}: Pareto front of every genome evaluated (hypervolume "
                         f"{r.hypervolume_archive:.6f} to {r.reference}, final population {r.hypervolume_final:.6f})")
        for nm in names:
            ft.add_column(nm, justify="right")
        ft.add_column("genome")
        for p in r.pareto["pareto_archive"]:
            ft.add_row(*[str(v) if isinstance(v, int) else f"{v:.8f}" for v in p["objectives"].values()],
                       design_text(p))
        out_console.print(ft)
    for r in results:
        if r.front_archive is None:
            continue
        ft = Table(title=f"seed {r.seed}: front from {r.start} (archive of every genome evaluated; "
                         f"hypervolume {r.hypervolume_archive:.6f}, final population {r.hypervolume_final:.6f})")
        ft.add_column("flips", justify="right")
        ft.add_column(r.force_objective, justify="right")
        ft.add_column("genome")
        ft.add_column("in final population")
        final = {(p.flips, p.value) for p in r.front_final}
        for p in r.front_archive:
            ft.add_row(str(p.flips), f"{p.value:.8f}", p.genome, "yes" if (p.flips, p.value) in final else "no")
        out_console.print(ft)
    for f in figures:
        out_console.print(f"wrote {f}")
