"""granforce info: a summary of any granforce output file, with a CSV export."""
from __future__ import annotations

import csv
from pathlib import Path
from typing import Optional

import numpy as np
import typer

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console
from granforce.errors import UserError


def _labels(ds) -> list:
    names = ds.attrs.get("names", [])
    if isinstance(names, bytes):
        names = names.decode()
    if isinstance(names, str):   # the run files keep them as JSON
        import json

        names = json.loads(names)
    return [n.decode() if isinstance(n, bytes) else str(n) for n in names]


def _columns(h5, names):
    cols = []
    for name in names:
        if name not in h5:
            continue
        data = h5[name][()]
        short = name.rsplit("/", 1)[-1]
        if data.dtype.kind in "SO":   # strings come back from h5py as bytes
            data = np.array([v.decode() if isinstance(v, bytes) else str(v) for v in data.ravel()]).reshape(data.shape)
        if short == "genomes" and data.ndim == 2:
            cols.append(("genome", ["".join(map(str, row)) for row in data]))
            continue
        if data.ndim == 1:
            cols.append(("genome" if short == "genomes" else short, data.tolist()))
        elif data.ndim == 2:
            labels = _labels(h5[name])
            for c in range(data.shape[1]):
                cols.append((labels[c] if c < len(labels) else f"{short}_{c + 1}", data[:, c].tolist()))
    return cols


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
    from granforce.io.hdf5 import open_result

    csv_out = check_new_output(csv_out, overwrite)
    with open_result(file) as h5:
        attrs = {k: _plain(v) for k, v in h5.attrs.items() if k != "config_yaml"}
        datasets = {}
        h5.visititems(lambda name, obj: datasets.__setitem__(name, list(obj.shape)) if hasattr(obj, "shape") else None)
        from granforce.io.hdf5 import MAIN_TABLES

        main = str(h5.attrs.get("main_table", "") or MAIN_TABLES.get(str(h5.attrs.get("kind", "")), "")).split(",")
        cols = _columns(h5, [m for m in main if m])
        if csv_out is not None:
            if not cols:
                raise UserError(f"{file}: has no main table to export")
            rows = len(cols[0][1])
            with open(csv_out, "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow([c[0] for c in cols])
                for r in range(rows):
                    w.writerow([c[1][r] for c in cols])
    if json_out:
        emit_json({"attrs": {k: (v if isinstance(v, (int, float, str, list)) else str(v)) for k, v in attrs.items()},
                   "datasets": datasets})
        return
    from rich.table import Table
    from rich.text import Text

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
