"""granforce pack: a disordered packing jammed between the walls, written as a disk file."""
from __future__ import annotations

import contextlib
import time
from pathlib import Path
from typing import Optional

import typer

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console
from granforce.errors import Interrupted, UserError


@contextlib.contextmanager
def _stages(quiet: bool):
    """A spinner on a terminal's stderr naming the stage that runs (each stage is one solve);
    nothing through a pipe, where a spinner's last frame would be a stray line."""
    from granforce.cli.common import err_console

    if quiet or not err_console.is_terminal:
        yield lambda text: None
        return
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    with Progress(SpinnerColumn(), TextColumn("pack: {task.description}"), TimeElapsedColumn(),
                  console=err_console, transient=True) as bar:
        task = bar.add_task("starting", total=None)
        yield lambda text: bar.update(task, description=text)


def _interrupted(stage: str, out: Path, existed: bool) -> str:
    from granforce.errors import nothing_written

    kept = f"nothing was written ({out} is as it was)" if existed else nothing_written(out)
    return f"interrupted while {stage}; {kept}"


@app.command("pack")
def pack_cmd(
    out: Path = typer.Argument(..., help="The disk file to write (CSV: x,y,radius; docs/scenes.md)."),
    n: int = typer.Option(..., "--n", min=2, max=100_000, help="Number of disks."),
    seed: int = typer.Option(..., "--seed", min=0, help="Seed of the sizes and the placing."),
    polydispersity: Optional[float] = typer.Option(None, "--polydispersity", min=0.0, max=0.3,
                                                   help="Relative std of the diameters (normal, clipped at 3 std); "
                                                        "default: bidisperse, diameter ratio 1.4."),
    width: Optional[float] = typer.Option(None, "--width", help="Distance between the side walls, units of D "
                                                                "(default: a roughly square packing)."),
    load: Optional[float] = typer.Option(None, "--load", help="The top wall's load, k_soft D^2 "
                                                              "(default: 0.002 x width)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing output file."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a summary."),
):
    """Pack N disks between the side walls, jammed under the top wall's load, into a disk file."""
    from granforce.dem.pack import check_width, pack, write_packing

    if polydispersity is not None and polydispersity >= 0.3:
        raise UserError(f"--polydispersity {polydispersity:g}: expected a number < 0.3 (diameters stay positive)")
    if width is not None and not width > 0:
        raise UserError(f"--width {width:g}: expected a number > 0")
    if load is not None and not load > 0:
        raise UserError(f"--load {load:g}: expected a number > 0")
    out = check_new_output(out, overwrite)
    check_width(n, seed, polydispersity, width)
    t0 = time.perf_counter()
    existed, now = out.exists(), ["starting"]

    def told(text: str) -> None:
        now[0] = text
        stage(text)

    # Ctrl-C is seen between two calls into FIRE's kernel (granforce.dem.pack.relax), a fraction
    # of a second apart; the file is written only at the end, whole (through OUT.partial)
    try:
        with _stages(json_out) as stage:
            p = pack(n, seed, polydispersity, width, load, told)
    except KeyboardInterrupt:
        raise Interrupted(_interrupted(now[0], out, existed)) from None
    if not p.jammed:
        bad = int(((p.contacts < 3) & ~p.rattlers).sum())
        raise UserError(f"pack --n {n} --seed {seed}: the packing did not jam (residual {p.residual:.2e} F_i, "
                        f"{bad} disk(s) with fewer than 3 contacts); nothing was written to {out}")
    write_packing(out, p, seed, polydispersity)
    seconds = time.perf_counter() - t0
    backbone = ~p.rattlers
    summary = {"out": str(out), "n": p.n, "width": p.width, "load": p.load, "jammed": p.jammed,
               "residual": p.residual, "rattlers": int(p.rattlers.sum()),
               "mean_contacts": float(p.contacts[backbone].mean()), "min_contacts": int(p.contacts[backbone].min()),
               "packing_fraction": p.packing_fraction, "height": float((p.y + p.radius).max()),
               "fire_steps": list(p.steps), "seconds": seconds}
    if json_out:
        emit_json(summary)
        return
    out_console.print(f"{out}: {p.n} disks, width {p.width:g}, height {summary['height']:.3f}, packing fraction "
                      f"{p.packing_fraction:.3f}; jammed under load {p.load:g}: residual {p.residual:.1e} F_i, "
                      f"{summary['rattlers']} rattler(s), the others {summary['mean_contacts']:.2f} contacts on "
                      f"average (at least {summary['min_contacts']}); {seconds:.1f} s", highlight=False)
