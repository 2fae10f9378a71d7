"""granforce random-search: the paper's baseline, uniformly random genomes, in a run file."""
from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Optional

import typer
from rich.table import Table

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console
from granforce.cli.runs import progress_bar
from granforce.errors import Interrupted
from granforce.io.enumerate_h5 import check_table
from granforce.pipeline.evolve import design_text, random_search, validate_config


@app.command("random-search")
def random_search_cmd(
    config: Path = typer.Argument(..., help="YAML case definition (its objectives are evaluated)."),
    n: int = typer.Option(5000, "--n", min=1, help="Number of random genomes."),
    seed: Optional[int] = typer.Option(None, "--seed", min=0, help="Seed (default: afpo.seed)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Run file (HDF5), the same layout as evolve's."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing output file."),
    threads: Optional[int] = typer.Option(None, "--threads", min=1, help="Numba threads."),
    forces: Optional[Path] = typer.Option(None, "--forces", help="Read each pattern's forces from an enumerate file of "
                                          "the same scene and solver instead of solving it (the same values)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
):
    """Evaluate N uniformly random soft/stiff patterns (the paper's baseline in figures 4C, 5C and 5G)."""
    from granforce.config import load_config

    cfg, text = load_config(config)
    if cfg.is_static_gate:
        from granforce.cli.gates import random_gate_cmd

        return random_gate_cmd(cfg, text, config, seed, n, out, overwrite, json_out,
                               {"--threads": threads, "--forces": forces})
    validate_config(cfg, "random-search", str(config))
    out = check_new_output(out, overwrite)
    if forces is not None:
        check_table(forces, cfg)
    seed = cfg.afpo.seed if seed is None else seed
    bar = None if json_out else progress_bar("genomes")
    done = [0]
    try:
        with bar if bar is not None else contextlib.nullcontext():
            task = None if bar is None else bar.add_task(f"seed {seed}", total=n, best="-", mean="-", rate="-")

            def cb(p):
                done[0] = p.generation
                if bar is None:
                    return
                rate = p.solves_now / p.seconds if p.seconds > 0 else 0.0
                bar.update(task, completed=p.generation, best=f"{p.best:.6f}", mean=f"{p.mean:.6f}",
                           rate=f"{rate:,.0f}")

            summary = random_search(cfg, text, seed, n, out, overwrite=overwrite, progress=cb, threads=threads,
                                    forces=forces)
    except KeyboardInterrupt:
        raise Interrupted(_interrupted(done[0], n, out)) from None
    if json_out:
        emit_json(summary.to_json())
        return
    _report(summary)


def _interrupted(done: int, n: int, out) -> str:
    """The sample goes into the run file only whole (it has no generations to resume from)."""
    head = f"interrupted after {done:,} of {n:,} genomes; "
    if out is None:
        return head + "nothing was kept (no --out run file)"
    return head + (f"{out} holds no sample (random-search writes it whole, at the end; it cannot be resumed): "
                   "run the command again with --overwrite")


def _report(s) -> None:
    t = Table(title=f"granforce random-search  {s.n} genomes, seed {s.seed}")
    for col in ("objective", "best", "mean", "std", "best genome"):
        t.add_column(col, justify="right")
    for name in s.objective_names:
        t.add_row(name, f"{s.best['objectives'][name]:.8f}", f"{s.mean[name]:.8f}", f"{s.std[name]:.8f}",
                  design_text(s.best))
    out_console.print(t)
    out_console.print(f"evaluations {s.evaluations:,}, cache hits {s.cache_hits}, not converged {s.not_converged}"
                      + (f", excluded for a rearrangement in a slope's range {s.rearranged}" if s.rearranged is not None
                         else "")
                      + (f"; wrote {s.path}" if s.path else ""))
