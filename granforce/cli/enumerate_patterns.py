"""granforce enumerate: every pattern of the scene, certified optima and exact fronts."""
from __future__ import annotations

import shlex
from pathlib import Path
from typing import Optional

import typer
from rich.table import Table

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, err_console, out_console
from granforce.errors import Interrupted, UserError
from granforce.io.enumerate_progress import progress_path
from granforce.pipeline.evolve import validate_config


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
    from granforce.config import case_names, load_config
    from granforce.pipeline.enumeration import EnumerationInterrupted, plan_enumeration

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
    if cfg.scene.friction is not None:
        from granforce.pipeline.friction.enumeration import refuse_scheduler

        refuse_scheduler(scheduler)
    plan = plan_enumeration(cfg, text, str(config), out, forces, resume, overwrite, threads, max_minutes)
    if not json_out:
        for line in plan.notes:
            err_console.print(line)
    if plan.solves:
        with progress_bar(json_out) as bar:
            task = bar.add_task("solve", total=None, count="")

            def progress(done_rows, total):
                bar.update(task, completed=done_rows, total=total, count=f"{done_rows:,}/{total:,}")

            try:
                enums = plan.solve(progress, scheduler)
            except EnumerationInterrupted as exc:
                raise Interrupted(_interrupted(config, out, plot, overwrite, max_minutes, threads, json_out, scheduler,
                                               exc)) from None
    else:
        enums = plan.solve()
    summary = plan.finish(enums, plot)
    if out is not None and summary.cases > 1:
        err_console.print(f"{out}: holds the first load case's table ({case_names(cfg)[0]})")
    if json_out:
        emit_json(summary.to_json())
        return
    _print(summary, forces)


def _print(s, forces) -> None:
    took = _seconds(s.seconds)
    t = Table(title=f"granforce enumerate: {s.patterns:,} patterns read from {forces} in {took}" if s.table
              else f"granforce enumerate: {s.patterns:,} patterns ({s.solved:,} solved) in {took}")
    for col in ("objective", "certified optimum", "genome", "mirror", "ties", "md re-solved"):
        t.add_column(col)
    for c in s.certificates:
        t.add_row(c.name, f"{c.value:.10f}", c.genome, c.mirror or "-", str(c.ties), str(c.candidates))
    out_console.print(t)
    if s.excluded is not None:   # a friction scene: a state is its path's, so there is no second equilibrium to seek
        out_console.print(f"valued {s.converged:,}: {s.certificates[0].how}.")
    else:
        out_console.print(f"converged {s.converged:,}; another equilibrium seen in {s.flagged:,} "
                          f"({s.multistable:,} with two stable states). {s.certificates[0].how}.")
    if s.front is not None:
        f = Table(title="exact Pareto front" + (f" from {s.start}" if s.start else ""))
        for col in (*s.objective_names, "genome"):
            f.add_column(col)
        for p in s.front:
            f.add_row(*[str(p["objectives"][nm]) if isinstance(p["objectives"][nm], int)
                        else f"{p['objectives'][nm]:.8f}" for nm in s.objective_names], p["genome"])
        out_console.print(f)


def _interrupted(config, out, plot, overwrite, max_minutes, threads, json_out, scheduler, stop) -> str:
    """What an interrupted enumeration kept, and the command that continues it."""
    if stop.kept is None:
        return (f"interrupted after {stop.done:,} of {stop.total:,} solves; nothing was kept "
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
    return (f"interrupted; {stop.done:,} of {stop.total:,} solves are kept in {stop.kept.folder}. "
            f"Continue with: {shlex.join(cmd + ['--resume'])}")


def _seconds(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds >= 10 else f"{seconds:.1f} s"
