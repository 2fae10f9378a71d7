"""granforce bench: speed against error for every relaxer."""
from __future__ import annotations

import dataclasses
import json
import os
import platform
from pathlib import Path
from typing import Optional

import typer
from rich.table import Table

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, err_console, out_console


@app.command("bench")
def bench_cmd(
    config: Optional[Path] = typer.Argument(None, help="YAML case definition (default: the paper's scene)."),
    n: int = typer.Option(2000, "--n", min=1, help="Seeded random genomes per relaxer and tolerance."),
    seed: int = typer.Option(0, "--seed", help="Seed of the random genomes."),
    out: Optional[Path] = typer.Option(None, "--out", help="Write the report as JSON to this file."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace existing output files."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="Log-log plot of time against error (PNG)."),
    no_scaling: bool = typer.Option(False, "--no-scaling", help="Skip the 115- and 1000-particle scaling runs."),
    json_out: bool = typer.Option(False, "--json", help="Print the report as one JSON object."),
):
    """Time each relaxer over a ladder of tolerances on one core; error against the paper's md."""
    from granforce.dem.bench import run_bench
    from granforce.config import check_one_load, load_config, scene_from_config
    from granforce.config.build import refuse_unused_keys

    cfg, _ = load_config(config)
    refuse_unused_keys(cfg, "bench", config)
    check_one_load(cfg, "bench", str(config))
    out = check_new_output(out, overwrite)
    plot = check_new_output(plot, overwrite, figure=True)
    scene = scene_from_config(cfg)

    def progress(method, tol):
        if not json_out:
            err_console.print(f"[dim]bench {method} tol {tol:g} ...[/dim]")

    report = run_bench(scene, n=n, seed=seed, progress=progress, scaling=not no_scaling)
    payload = dataclasses.asdict(report)
    payload["machine"] = _machine()
    if out is not None:
        out.write_text(json.dumps(payload, indent=1))
    if plot is not None:
        from granforce.plots.packing import bench_figure

        bench_figure(plot, report)
    if json_out:
        emit_json(payload)
        return

    t = Table(title=f"granforce bench: {n} genomes, one core; error against {report.reference}")
    for col in ("method", "tol", "median us", "p95 us", "max |dF/F_i|", "median |dF/F_i|", "converged", "flagged"):
        t.add_column(col, justify="right")
    for r in report.rows:
        # the spread is over timed chunks of 256 solves: one chunk has no p95 of its own
        p95 = f"{r.p95_us:.1f}" if r.chunks > 1 else "-"
        t.add_row(r.method, f"{r.tol:.0e}", f"{r.median_us:.1f}", p95, f"{r.max_error:.1e}",
                  f"{r.median_error:.1e}", f"{r.n_converged}/{r.n}", str(r.n_multistable))
    out_console.print(t)
    from granforce.dem.bench import CHUNK

    chunks = report.rows[0].chunks if report.rows else 0
    out_console.print(f"median and p95 are over {chunks} timed chunk(s) of up to {CHUNK} solves each"
                      + ("; p95 needs --n above 256" if chunks <= 1 else ""), markup=False, highlight=False)
    if report.scaling:
        s = Table(title="cost against size (default solver, probe off, one core)")
        for col in ("particles", "us per solve", "converged"):
            s.add_column(col, justify="right")
        for row in report.scaling:
            s.add_row(str(row["n_particles"]), f"{row['us_per_solve']:.0f}", f"{row['converged']}/{row['solves']}")
        out_console.print(s)


def _machine() -> str:
    return f"{platform.machine()} {platform.processor() or ''} {os.cpu_count()} cores, {platform.python_version()}".strip()
