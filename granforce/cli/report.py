"""granforce report: runs/REPORT.md from the outputs of `make reproduce`."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console
from granforce.errors import UserError


@app.command("report")
def report_cmd(
    folder: Path = typer.Argument(Path("runs"), help="Folder with the reproduction's JSON files."),
    reference: Path = typer.Option(Path("../shared/reference"), "--reference", help="The published reference data."),
    out: Optional[Path] = typer.Option(None, "--out", help="Write the report (Markdown) to this file."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing report."),
    json_out: bool = typer.Option(False, "--json", help="Print the report's rows as JSON (claim, paper, granforce, "
                                  "difference, command) and its Markdown."),
):
    """A table of the paper's quantitative claims beside granforce's values."""
    from granforce.reproduce.report import build_report

    if not folder.is_dir():
        raise UserError(f"{folder}: no such folder")
    if not (reference / "paper_optima.csv").is_file():
        what = "no such folder" if not reference.is_dir() else "holds no paper_optima.csv"
        raise UserError(f"{reference}: {what} (--reference, the published data the report compares with)")
    out = check_new_output(out, overwrite)
    text = build_report(folder, reference)
    if out is not None:
        out.write_text(text)
    if json_out:
        from granforce.reproduce.report import report_rows

        emit_json({"rows": report_rows(text), "markdown": text, "file": None if out is None else str(out)})
    elif out is None:
        out_console.print(text, markup=False, highlight=False)
