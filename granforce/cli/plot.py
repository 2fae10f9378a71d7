"""granforce plot: the paper's AFPO figures from evolve and random-search run files."""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console
from granforce.errors import UserError
from granforce.io.run_h5 import read_run


@app.command("plot")
def plot_cmd(
    files: List[Path] = typer.Argument(..., help="Run files: evolve runs (one per seed) and/or random-search files."),
    out: Optional[Path] = typer.Option(None, "--out", help="Prefix of the PNGs (default: the first file without .h5)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace existing PNGs."),
    json_out: bool = typer.Option(False, "--json", help="Print the written files as JSON."),
):
    """Curves over generations (mean +-1 std over the seeds), the random-search histogram with the
    EA marked, the best packing with its force network, and the flips fronts of bi-objective runs."""
    from granforce.plots.evolution import check_drawable, planned, write_figures

    runs = [read_run(f) for f in files]
    evolve_runs = [r for r in runs if r.kind == "evolve"]
    random_runs = [r for r in runs if r.kind == "random-search"]
    check_drawable(evolve_runs, random_runs)
    prefix = out if out is not None else files[0].with_suffix("")
    figs = planned(prefix, evolve_runs, random_runs)
    for p in figs.values():
        check_new_output(p, overwrite)
    if not figs:
        raise UserError("nothing to draw")
    write_figures(figs, evolve_runs, random_runs)
    if json_out:
        emit_json({name: str(p) for name, p in figs.items()})
        return
    for name, p in figs.items():
        out_console.print(f"wrote {p}  ({name})")
