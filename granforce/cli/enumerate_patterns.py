"""granforce enumerate: every pattern of the scene, certified optima and exact fronts."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, err_console, out_console
from granforce.errors import UserError
from granforce.io.enumerate_progress import EnumerationProgress, discard, progress_path


def progress_bar(disable: bool = False):
    """The enumeration's bar. Its count is a field of its own: the bar is drawn before the first
    chunk is done, while the task's total is still unknown (None)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    return Progress(TextColumn("enumerate"), BarColumn(), TextColumn("{task.fields[count]}"), TimeRemainingColumn(),
                    console=err_console, disable=disable)


@app.command("enumerate")
def enumerate_cmd(
    config: Path = typer.Argument(..., help="YAML case definition."),
    out: Optional[Path] = typer.Option(None, "--out", help="HDF5 file with the forces of every pattern."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing output file."),
    forces: Optional[Path] = typer.Option(None, "--forces", help="Reuse the forces of an earlier enumerate file of the same scene."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Histogram of every objective over all patterns (PNG)."),
    max_minutes: float = typer.Option(30.0, "--max-minutes", help="Refuse when the estimate exceeds this."),
    threads: Optional[int] = typer.Option(None, "--threads", min=1, help="Numba threads (default: all cores)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Run the chunks on a Dask cluster: tcp://HOST:PORT."),
    resume: bool = typer.Option(False, "--resume", help="Continue an interrupted enumeration of --out from its last solved chunk (with --overwrite, the other outputs are replaced)."),
):
    """Solve all 2^N patterns (mirror pairs once) and certify each objective's global optimum."""
    import time

    import numba

    t_start = time.perf_counter()

    from granforce.config import (bound_specs, case_names, case_scenes, check_satisfiable, load_config,
                                  objective_specs, solver_settings)
    from granforce.design.exhaustive import (certify_optimum, enumerate_cases, estimate_seconds, exact_front,
                                     mirror_symmetric, pareto_front, solved_cases)

    from granforce.pipeline.evolve import validate_config

    cfg, text = load_config(config)
    validate_config(cfg, "enumerate", str(config))
    if resume and out is None:
        raise UserError("--resume needs --out FILE.h5 (the enumeration to continue)")
    if resume and forces is not None:
        raise UserError("--resume continues the solves of an enumeration; --forces solves nothing")
    if resume and out.exists() and not progress_path(out).exists():
        raise UserError(f"{out}: already complete; nothing to resume")
    out = check_new_output(out, overwrite)
    plot = check_new_output(plot, overwrite, figure=True)
    specs = objective_specs(cfg)
    force_specs = [s for s in specs if s.solved]
    flip_specs = [s for s in specs if s.kind == "flips"]
    if not force_specs:
        raise UserError(f"{config}: enumerate needs a force or contact objective in 'objectives'")
    # a holding power is the pattern's own number, decided with its solve; a bound on a force
    # would need its own certification
    power_bounds = [b for b in bound_specs(cfg) if b[0].solved]
    if any(b[0].kind != "power" for b in power_bounds):
        raise UserError(f"{config}: key 'constraints.bounds': enumerate takes bounds on counts, flips and power only "
                        "(a bound on a solved force would need its own certification)")
    constraints = check_satisfiable(cfg, str(config))
    scenes = case_scenes(cfg)
    scene = scenes[0]
    settings = solver_settings(cfg, threads)
    if scene.n > 30:
        raise UserError(f"{config}: 2^{scene.n} patterns cannot be enumerated here (the limit is 2^30; the "
                        f"forces alone would need {(2 ** scene.n) * scene.n_bottom * 8 / 1e9:,.0f} GB)")
    progress_store = None
    table = None
    if forces is not None:
        from granforce.io.enumerate_h5 import read_table, table_summary

        enums = [read_table(forces, cfg, constraints)]
        table = table_summary(forces)
    else:
        from granforce.design.exhaustive import CHUNK, solving_order

        if out is not None and not resume and progress_path(out).exists():
            if not overwrite:
                raise UserError(f"{progress_path(out)}: holds an interrupted enumeration of {out}; pass --resume to "
                                "continue it, or --overwrite to start over")
            discard(progress_path(out))
        if resume:
            progress_store = EnumerationProgress.reopen(out, text, str(config))
        chunk = progress_store.chunk if progress_store else CHUNK
        solved = solved_cases(scenes)
        done = {c: progress_store.solved(c) for c in solved} if progress_store else {}
        to_solve = sum(solving_order(scenes[c], constraints)[0].size for c in solved)
        already = sum(d.count for d in done.values() if d is not None)
        left = 1.0 - already / max(1, to_solve)
        cores = settings.threads or numba.config.NUMBA_NUM_THREADS
        try:
            est = estimate_seconds(scene, settings, cores) * len(solved) * (1 if mirror_symmetric(scene) else 2)
        except NotImplementedError as exc:
            raise UserError(f"{config}: {exc}") from None
        allowed = constraints.count()
        if allowed < 1 << scene.n:
            est *= allowed / (1 << scene.n)
        est *= left
        if est > max_minutes * 60:   # before the lines below: a refusal is one line
            raise UserError(f"{config}: 2^{scene.n} patterns would take about {_human(est)} on {cores} cores "
                            f"(limit --max-minutes {max_minutes:g})")
        if not json_out:
            err_console.print(f"{allowed:,} of {1 << scene.n:,} patterns satisfy the constraints, "
                              f"{len(scenes)} load case(s)" if allowed < 1 << scene.n else
                              f"{allowed:,} patterns, {len(scenes)} load case(s)")
            if progress_store:
                err_console.print(f"resuming: {1 - left:.0%} of the solves were done before")
        count = [already, to_solve]
        # made with the first solved chunk, so that a run stopped before it leaves nothing behind
        store = [progress_store]

        def keep(case, start, rows):
            count[0] += rows.count
            if out is not None:
                if store[0] is None:
                    store[0] = EnumerationProgress.start(out, text, chunk)
                store[0].keep(case, start, rows)

        with progress_bar(json_out) as bar:
            task = bar.add_task("solve", total=None, count="")

            def progress(done_rows, total):
                bar.update(task, completed=done_rows, total=total, count=f"{done_rows:,}/{total:,}")

            from granforce.design.executor import make_executor

            executor = make_executor("dask" if scheduler else cfg.executor.kind, scheduler or cfg.executor.address)
            try:
                enums = enumerate_cases(scenes, specs + [b[0] for b in power_bounds], settings, progress, chunk=chunk,
                                        executor=None if executor.kind == "local" else executor,
                                        constraints=constraints, done=done, keep=keep)
            except KeyboardInterrupt:
                from granforce.errors import Interrupted

                raise Interrupted(_interrupted(config, out, plot, overwrite, max_minutes, threads, json_out, scheduler,
                                               count, store[0])) from None
            finally:
                executor.close()
        progress_store = store[0]
    if power_bounds:
        from granforce.design.exhaustive import within_bounds

        enums = [within_bounds(e, [b for b in power_bounds if b[0].case == c]) for c, e in enumerate(enums)]
    enum = enums[0]
    certificates = [certify_optimum(scenes[s.case], enums[s.case], s, settings) for s in force_specs]
    front = None
    start = None
    if len(specs) == 2 and flip_specs and specs[0].kind == "force" and len(force_specs) == 1:
        from granforce.genome import genome_to_str

        start = genome_to_str(flip_specs[0].start)
        front = exact_front(scene, enum, force_specs[0], flip_specs[0].start, settings)
        for p in front:
            p["objectives"] = {flip_specs[0].name: p["flips"], force_specs[0].name: p["value"]}
    elif len(specs) == 2:
        front = pareto_front(scenes, enums, specs, settings)
    if out is not None:
        from granforce.io.enumerate_h5 import write_enumeration

        write_enumeration(out, enum, certificates, front, cfg, text, start)
        if progress_store:
            progress_store.remove()
        if len(enums) > 1:
            err_console.print(f"{out}: holds the first load case's table ({case_names(cfg)[0]})")
    if plot is not None:
        from granforce.plots.packing import enumeration_histogram

        enumeration_histogram(plot, enum, force_specs, certificates)
    c0 = certificates[0]
    # the summary is of the patterns this run considered (a table read with --forces holds every
    # pattern of the run that made it, and that run's solves and time)
    considered = enum.allowed
    payload = {
        "patterns": int(considered.sum()),
        "solved": 0 if table else sum(e.solved for e in enums),
        "seconds": time.perf_counter() - t_start if table else sum(e.seconds for e in enums),
        "converged": int((enum.converged & considered).sum()), "flagged": int((enum.flagged & considered).sum()),
        "multistable": int((enum.multistable & considered).sum()),
        "allowed": int(considered.sum()),
        "optimum": {"value": c0.value, "genome": c0.genome, "mirror": c0.mirror},
        "optima": {c.name: {"value": c.value, "genome": c.genome, "mirror": c.mirror, "ties": c.ties,
                            "candidates": c.candidates, "md_max_difference": c.md_max_difference, "how": c.how,
                            "sense": "max" if s.maximize else "min"}
                   for c, s in zip(certificates, force_specs)},
    }
    if table:
        payload.update({f"table_{k}": v for k, v in table.items()})
    if front is not None:
        payload["front"] = front
        if start is not None:
            payload["from"] = start
    if json_out:
        emit_json(payload)
        return
    from rich.table import Table

    took = _seconds(payload["seconds"])
    t = Table(title=f"granforce enumerate: {payload['patterns']:,} patterns read from {forces} in {took}" if table
              else f"granforce enumerate: {payload['patterns']:,} patterns ({payload['solved']:,} solved) in {took}")
    for col in ("objective", "certified optimum", "genome", "mirror", "ties", "md re-solved"):
        t.add_column(col)
    for c in certificates:
        t.add_row(c.name, f"{c.value:.10f}", c.genome, c.mirror or "-", str(c.ties), str(c.candidates))
    out_console.print(t)
    out_console.print(f"converged {payload['converged']:,}; another equilibrium seen in {payload['flagged']:,} "
                      f"({payload['multistable']:,} with two stable states). {c0.how}.")
    if front is not None:
        names = [s.name for s in specs]
        f = Table(title="exact Pareto front" + (f" from {start}" if start else ""))
        for col in (*names, "genome"):
            f.add_column(col)
        for p in front:
            f.add_row(*[str(p["objectives"][nm]) if isinstance(p["objectives"][nm], int)
                        else f"{p['objectives'][nm]:.8f}" for nm in names], p["genome"])
        out_console.print(f)


def _interrupted(config, out, plot, overwrite, max_minutes, threads, json_out, scheduler, count, progress_store) -> str:
    """What an interrupted enumeration kept, and the command that continues it."""
    import shlex

    done, total = count
    if progress_store is None:
        return (f"interrupted after {done:,} of {total:,} solves; nothing was kept "
                + ("(no chunk was complete)" if out is not None else "(with --out FILE.h5 a run keeps its solved chunks)"))
    cmd = ["granforce", "enumerate", str(config), "--out", str(out)]
    if plot is not None:
        cmd += ["--plot", str(plot)]
    if max_minutes != 30.0:
        cmd += ["--max-minutes", f"{max_minutes:g}"]
    if threads is not None:
        cmd += ["--threads", str(threads)]
    if scheduler is not None:
        cmd += ["--scheduler", scheduler]
    if json_out:
        cmd += ["--json"]
    if overwrite:
        cmd += ["--overwrite"]
    return (f"interrupted; {done:,} of {total:,} solves are kept in {progress_store.folder}. "
            f"Continue with: {shlex.join(cmd + ['--resume'])}")


def _seconds(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds >= 10 else f"{seconds:.1f} s"


def _human(seconds: float) -> str:
    if seconds < 3600:
        return f"{seconds / 60:.0f} min"
    if seconds < 86400 * 2:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.0f} days"
