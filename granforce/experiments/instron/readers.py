"""Single-particle compressions: MATLAB cell arrays of trials and Instron CSV exports.

A trial is time (s), crosshead displacement (mm) and force (N), one row per sample. The .mat
files of the paper hold one cell array (1 x n) of n x 3 arrays whose last row may be NaN. The
Instron CSV exports have a header ``Time,Displacement,Force``, a units row ``(s),(mm),(N)``,
quoted values and sometimes a leading blank line.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from granforce.errors import UserError
from granforce.inputs import input_file, read_text

_UNIT_SCALE = {
    "time": {"s": 1.0, "ms": 1e-3, "min": 60.0},
    "displacement": {"mm": 1.0, "m": 1e3, "um": 1e-3, "µm": 1e-3, "in": 25.4},
    "force": {"n": 1.0, "kn": 1e3, "mn": 1e-3, "lbf": 4.4482216152605},
}


@dataclass(frozen=True)
class Trial:
    name: str            # e.g. "softparticles[3]" (1-based) or the CSV file's name
    time: np.ndarray     # s
    displacement: np.ndarray  # mm, crosshead travel
    force: np.ndarray    # N


def read_trials(path: str | Path) -> list[Trial]:
    p = input_file(path)
    suffix = p.suffix.lower()
    if suffix == ".mat":
        return read_mat(p)
    if suffix in (".csv", ".txt"):
        return [read_instron_csv(p)]
    raise UserError(f"{p}: unknown file type {suffix or '(no suffix)'!r}; give a MATLAB .mat file or an Instron .csv export")


def _clean(name: str, a: np.ndarray, source: str) -> Trial:
    a = np.asarray(a, float)
    if a.ndim != 2 or a.shape[1] < 3:
        raise UserError(f"{source}: trial {name} is an array of shape {a.shape}, expected n x 3 (time, displacement, force)")
    a = a[np.all(np.isfinite(a[:, :3]), axis=1)]
    if a.shape[0] < 3:
        raise UserError(f"{source}: trial {name} has fewer than 3 finite rows")
    return Trial(name, a[:, 0].copy(), a[:, 1].copy(), a[:, 2].copy())


def read_mat(path: Path) -> list[Trial]:
    from scipy.io import loadmat

    try:
        m = loadmat(path)
    except Exception as exc:
        raise UserError(f"{path}: not a readable MATLAB file ({type(exc).__name__}: {exc})") from None
    keys = [k for k in m if not k.startswith("__")]
    if not keys:
        raise UserError(f"{path}: holds no variables")
    trials: list[Trial] = []
    for key in keys:
        v = m[key]
        if v.dtype == object:
            cells = v.ravel()
            for i, cell in enumerate(cells):
                trials.append(_clean(f"{key}[{i + 1}]", cell, str(path)))
        elif np.issubdtype(v.dtype, np.number) and v.ndim == 2 and v.shape[1] >= 3:
            trials.append(_clean(key, v, str(path)))
    if not trials:
        raise UserError(f"{path}: no cell array of n x 3 trials (or n x 3 array) among its variables {keys}")
    return trials


def read_instron_csv(path: Path) -> Trial:
    text = read_text(path, "CSV file")
    lines = [(n + 1, ln) for n, ln in enumerate(text.splitlines()) if ln.strip()]
    if not lines:
        raise UserError(f"{path}: is empty")
    header = [h.strip().lower() for h in next(csv.reader([lines[0][1]]))]
    cols = {}
    for want in ("time", "displacement", "force"):
        hit = [i for i, h in enumerate(header) if h.startswith(want)]
        if not hit:
            raise UserError(f"{path}: line {lines[0][0]}: the header {header} has no {want.capitalize()!r} column")
        cols[want] = hit[0]
    scale = {k: 1.0 for k in cols}
    body = lines[1:]
    if body and body[0][1].lstrip().startswith(("(", '"(')):
        units = [u.strip().strip("()").lower() for u in next(csv.reader([body[0][1]]))]
        for want, i in cols.items():
            unit = units[i] if i < len(units) else ""
            if unit not in _UNIT_SCALE[want]:
                raise UserError(f"{path}: line {body[0][0]}: unknown {want} unit {unit!r}; "
                                f"known: {', '.join(_UNIT_SCALE[want])}")
            scale[want] = _UNIT_SCALE[want][unit]
        body = body[1:]
    need = max(cols.values()) + 1
    data = np.empty((len(body), 3))
    for r, (n, ln) in enumerate(body):
        row = next(csv.reader([ln]))
        if len(row) < need:
            raise UserError(f"{path}: line {n}: expected {need} values, got {len(row)}")
        try:
            data[r] = [float(row[cols[k]]) * scale[k] for k in ("time", "displacement", "force")]
        except ValueError:
            raise UserError(f"{path}: line {n}: not a number in {ln.strip()!r}") from None
    return _clean(path.name, data, str(path))
