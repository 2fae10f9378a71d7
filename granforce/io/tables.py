"""The main table of every granforce output file: what `granforce info FILE --csv OUT` exports.

A file names its table in the root attribute ``main_table`` (comma-separated datasets of one
row each per entry); files without it get their kind's (``MAIN_TABLES``). Two kinds are shaped
otherwise: a vibrate file's gains are (frequency, output, case), exported one row per frequency
and output, and an enumerate file's 2^n patterns are rows by index, their genome spelled from
the index (attribute ``bit_order``), read in chunks so that the 2^23 table never sits in memory
as text."""
from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from granforce.errors import UserError

MAIN_TABLES = {
    "evolve": "archive/genomes,archive/objectives,archive/converged,archive/generation,archive/id",
    "random-search": "archive/genomes,archive/objectives,archive/converged,archive/generation,archive/id",
    "switch": "ranking/genomes,ranking/flips,ranking/value,ranking/score",
    "enumerate": "forces,converged,flagged,multistable,allowed",
}
CHUNK = 1 << 16


def _labels(ds) -> list:
    names = ds.attrs.get("names", [])
    if isinstance(names, bytes):
        names = names.decode()
    if isinstance(names, str):   # the run files keep them as JSON
        import json

        names = json.loads(names)
    return [n.decode() if isinstance(n, bytes) else str(n) for n in names]


def _strings(values) -> list:
    return [v.decode() if isinstance(v, bytes) else str(v) for v in values]


def _genome_text(rows: np.ndarray, vibration: bool) -> list:
    if vibration:
        from granforce.vibration.design import describe_row, design_label

        return [design_label(describe_row(r)) for r in rows]
    return [s.decode() for s in (rows.astype(np.uint8) + 48).view(f"S{rows.shape[1]}").ravel()]


def _dataset_columns(h5, name: str, vibration: bool) -> list:
    """(label, rows, read(a, b) -> list) for each column a dataset gives."""
    ds = h5[name]
    short = name.rsplit("/", 1)[-1]
    if ds.ndim == 0:
        raise UserError(f"main table column {name!r} is a scalar")
    n = ds.shape[0]
    label = "genome" if short == "genomes" else short
    if ds.dtype.kind in "SO":
        return [(label, n, lambda a, b: _strings(ds[a:b]))]
    if short == "genomes" and ds.ndim == 2:
        return [(label, n, lambda a, b: _genome_text(ds[a:b], vibration))]
    if ds.ndim == 1:
        return [(label, n, lambda a, b: ds[a:b].tolist())]
    labels = _labels(ds)
    width = int(np.prod(ds.shape[1:]))
    return [(labels[c] if c < len(labels) else f"{short}_{c + 1}", n,
             lambda a, b, c=c: ds[a:b].reshape(-1, width)[:, c].tolist())
            for c in range(width)]


def _enumerate_columns(h5) -> list:
    n = h5["converged"].shape[0]
    bits = int(sum(h5.attrs["rows"]))

    def genomes(a, b):
        idx = np.arange(a, min(b, n), dtype=np.int64)
        return _genome_text((idx[:, None] >> np.arange(bits)) & 1, False)

    return [("index", n, lambda a, b: list(range(a, min(b, n)))), ("genome", n, genomes)]


def _vibrate_table(h5) -> tuple[list, int, callable]:
    gains, omegas, outputs = h5["gains"][()], h5["omegas"][()], h5["outputs"][()]
    F, O, C = gains.shape
    cases = _strings(h5["gains"].attrs.get("cases", [f"{c}" for c in range(C)]))
    rows = [[float(omegas[f]), int(outputs[o]), *gains[f, o].tolist()] for f in range(F) for o in range(O)]
    return ["omega", "output", *[f"g{c}" for c in cases]], len(rows), lambda a, b: rows[a:b]


def main_table(h5, path) -> tuple[list, int, callable]:
    """``(header, rows, read(a, b) -> list of rows)`` of the file's main table; refuses a file
    that holds none or whose columns disagree (a damaged file)."""
    kind = str(h5.attrs.get("kind", ""))
    if kind == "vibrate" and "gains" in h5:
        return _vibrate_table(h5)
    names = str(h5.attrs.get("main_table", "") or MAIN_TABLES.get(kind, "")).split(",")
    vibration = str(h5.attrs.get("genome_kind", "")) == "vibration design"
    cols = _enumerate_columns(h5) if kind == "enumerate" else []
    for name in names:
        if name and name in h5:
            cols += _dataset_columns(h5, name, vibration)
    if kind == "enumerate" and "columns" in h5:
        for key in h5["columns"]:
            cols += _dataset_columns(h5, f"columns/{key}", False)
    if not cols:
        raise UserError(f"{path}: has no main table to export")
    lengths = {c[1] for c in cols}
    if len(lengths) != 1:
        raise UserError(f"{path}: its main table's columns have different lengths {sorted(lengths)}; "
                        "the file is damaged")
    readers = [c[2] for c in cols]
    return [c[0] for c in cols], lengths.pop(), lambda a, b: list(zip(*[r(a, b) for r in readers]))


def write_csv(h5, path, out) -> int:
    """Write the main table to ``out`` through ``OUT.partial``, so that a failed export leaves
    no file; returns the rows written."""
    header, rows, read = main_table(h5, path)
    out = Path(out)
    tmp = out.with_name(out.name + ".partial")
    try:
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for a in range(0, rows, CHUNK):
                w.writerows(read(a, min(a + CHUNK, rows)))
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return rows
