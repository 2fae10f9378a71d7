"""granforce info: a summary of any granforce output file, with a CSV export."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.table import Table
from rich.text import Text

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console
from granforce.io.hdf5 import open_result


def _plain(value):
    """An attribute as a Python value: an array attribute (an enumerate file's ``rows``) as a list."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value.item() if hasattr(value, "item") else value


@app.command("info")
def info_cmd(
    file: Path = typer.Argument(..., help="A granforce HDF5 file."),
    csv_out: Optional[Path] = typer.Option(None, "--csv", help="Write the file's main table as CSV."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing CSV file."),
    json_out: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
):
    """Summarise a granforce output file: provenance, datasets, main table."""
    csv_out = check_new_output(csv_out, overwrite)
    with open_result(file) as h5:
        attrs = {k: _plain(v) for k, v in h5.attrs.items()}
        datasets = {}
        h5.visititems(lambda name, obj: datasets.__setitem__(name, list(obj.shape)) if hasattr(obj, "shape") else None)
        if csv_out is not None:
            from granforce.io.tables import write_csv

            write_csv(h5, file, csv_out)
    if json_out:
        emit_json({"attrs": {k: (v if isinstance(v, (int, float, str, list)) else str(v)) for k, v in attrs.items()},
                   "datasets": datasets})
        return

    t = Table(title=Text(str(file)))
    t.add_column("attribute")
    t.add_column("value", overflow="fold")
    for k, v in attrs.items():
        t.add_row(Text(k), Text(v.decode() if isinstance(v, bytes) else str(v)))   # values are data, not markup
    out_console.print(t)
    d = Table(title="datasets")
    d.add_column("path")
    d.add_column("shape")
    for k, v in datasets.items():
        d.add_row(k, "x".join(map(str, v)) or "scalar")
    out_console.print(d)
