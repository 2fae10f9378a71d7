"""Scenes from a file of disks (``scene.disks``, docs/scenes.md): a disordered packing from
another code, or the positions tracked in an experiment, between side walls at x = 0 and
x = width, on the floor y = 0, under the free top wall.

The file is CSV text: a header row naming the columns ``x``, ``y``, ``radius`` and optionally
``stiffness`` (in any order), one disk per row, lengths in units of the mean diameter D, and
lines starting with ``#`` as comments; a comment ``# width W`` states the distance between the
side walls (``granforce pack`` writes it). ``stiffness`` is the disk's own soft modulus in units
of k_soft (default 1): a stiff bit of the genome multiplies it by ``k_ratio``.

Particles are numbered in this order: first the bottom disks, those whose lowest point is within
``BOTTOM_GAP`` of the floor (y - radius <= BOTTOM_GAP), left to right, then every other disk in
the file's order. The bottom disks are the lattice's bottom row: their floor forces are
``simulate``'s forces and the paper's objectives O0, O1 and O2 are taken over them (the middle
one, the odd ones, the even ones). A file that ``pack`` wrote is already in this order.
"""
from __future__ import annotations

import csv
import io
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from granforce.dem.scene import Scene
from granforce.errors import UserError

OVERLAP_TOL = 0.15   # units of D: a larger overlap of two disks, or of a disk and a wall, is refused
BOTTOM_GAP = 0.01    # units of D: a disk whose lowest point is this close to the floor is a bottom disk
COLUMNS = ("x", "y", "radius", "stiffness")
_WIDTH = re.compile(r"^#\s*width\b\s*(.*)$", re.IGNORECASE)


@dataclass(frozen=True, eq=False)
class DiskFile:
    """The disks of a file in the file's order; ``lines`` their line numbers (1-based)."""

    path: str
    x: np.ndarray
    y: np.ndarray
    radius: np.ndarray
    stiffness: np.ndarray | None
    width: float | None      # from the '# width W' line, None where the file states none
    lines: np.ndarray

    @property
    def n(self) -> int:
        return int(self.x.size)


def _number(text: str, path, line: int, column: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise UserError(f"{path}: line {line}: {column} {text.strip()!r} is not a number") from None
    if not math.isfinite(v):
        raise UserError(f"{path}: line {line}: {column} {text.strip()!r} is not a finite number")
    return v


def parse_disks(text: str, path: str = "<disks>") -> DiskFile:
    """The disks of a disk file's text; a UserError naming the file, line and value where it
    does not parse (no header, an unknown or missing column, a short row, a bad number, a
    radius or stiffness that is not positive, a bad '# width' line)."""
    width = None
    header = None
    rows = []
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            m = _WIDTH.match(line)
            if m:
                if width is not None:
                    raise UserError(f"{path}: line {number}: a second '# width' line; give the width once")
                w = _number(m.group(1), path, number, "width")
                if not w > 0:
                    raise UserError(f"{path}: line {number}: width {w:g} must be positive")
                width = w
            continue
        cells = [c.strip() for c in next(csv.reader(io.StringIO(line)))]
        if header is None:
            names = [c.lower() for c in cells]
            unknown = [c for c in names if c not in COLUMNS]
            if unknown:
                raise UserError(f"{path}: line {number}: unknown column {unknown[0]!r}; the header names the "
                                f"columns x, y, radius and optionally stiffness")
            twice = [c for c in COLUMNS if names.count(c) > 1]
            if twice:
                raise UserError(f"{path}: line {number}: column {twice[0]!r} is named twice")
            missing = [c for c in COLUMNS[:3] if c not in names]
            if missing:
                raise UserError(f"{path}: line {number}: the header has no column {missing[0]!r} (it needs x, y "
                                f"and radius; got {line!r})")
            header = names
            continue
        if len(cells) != len(header):
            raise UserError(f"{path}: line {number}: {len(cells)} values, the header names {len(header)} columns")
        values = {c: _number(v, path, number, c) for c, v in zip(header, cells)}
        for c in ("radius", "stiffness"):
            if c in values and not values[c] > 0:
                raise UserError(f"{path}: line {number}: {c} {values[c]:g} must be positive")
        rows.append((number, values))
    if header is None:
        raise UserError(f"{path}: holds no header row (x,y,radius[,stiffness]) and no disks")
    if not rows:
        raise UserError(f"{path}: holds no disks (only the header)")
    col = {c: np.array([v[c] for _, v in rows]) for c in header}
    return DiskFile(path, col["x"], col["y"], col["radius"], col.get("stiffness"), width,
                    np.array([n for n, _ in rows], dtype=np.int64))


def read_disks(path: str | Path) -> DiskFile:
    from granforce.inputs import read_text

    return parse_disks(read_text(path, "disk file"), str(path))


def check_disks(disks: DiskFile, width: float, walls: bool = True) -> None:
    """Refuse, naming the line(s) and the value, a disk that reaches past a wall (``walls``: a
    periodic lattice's rows cross x = 0) or the floor by more than OVERLAP_TOL, two disks that
    overlap by more than OVERLAP_TOL, and a file with no bottom disk."""
    p, x, y, r, lines = disks.path, disks.x, disks.y, disks.radius, disks.lines
    sides = (("left wall x = 0", r - x), (f"right wall x = {width:g}", x + r - width)) if walls else ()
    for name, past in (*sides, ("floor y = 0", r - y)):
        bad = np.flatnonzero(past > OVERLAP_TOL)
        if bad.size:
            i = bad[np.argmax(past[bad])]
            raise UserError(f"{p}: line {lines[i]}: the disk at x = {x[i]:g}, y = {y[i]:g} (radius {r[i]:g}) reaches "
                            f"{past[i]:.4g} D past the {name}, more than the tolerance {OVERLAP_TOL:g} D")
    if disks.n > 1:
        from scipy.spatial import cKDTree

        pairs = cKDTree(np.column_stack([x, y])).query_pairs(2.0 * r.max(), output_type="ndarray")
        if pairs.size:
            i, j = pairs[:, 0], pairs[:, 1]
            overlap = r[i] + r[j] - np.hypot(x[j] - x[i], y[j] - y[i])
            bad = np.flatnonzero(overlap > OVERLAP_TOL)
            if bad.size:
                b = bad[np.argmax(overlap[bad])]
                a, c = sorted((int(i[b]), int(j[b])))
                raise UserError(f"{p}: lines {lines[a]} and {lines[c]}: the disks at ({x[a]:g}, {y[a]:g}) and "
                                f"({x[c]:g}, {y[c]:g}) overlap by {overlap[b]:.4g} D, more than the tolerance "
                                f"{OVERLAP_TOL:g} D")
    if not np.any(y - r <= BOTTOM_GAP):
        raise UserError(f"{p}: no disk touches the floor (y - radius <= {BOTTOM_GAP:g} D); the lowest reaches "
                        f"y = {float(np.min(y - r)):.4g}")


def scene_order(disks: DiskFile) -> tuple[np.ndarray, int]:
    """(order, n_bottom): the file's rows in particle order (the bottom disks left to right,
    then the others in the file's order) and how many are bottom disks."""
    bottom = np.flatnonzero(disks.y - disks.radius <= BOTTOM_GAP)
    bottom = bottom[np.argsort(disks.x[bottom], kind="stable")]
    rest = np.setdiff1d(np.arange(disks.n), bottom)
    return np.concatenate([bottom, rest]).astype(np.int64), int(bottom.size)


def disk_scene(disks: DiskFile, width: float, k_ratio: float = 3.0, load: float = 0.01,
               top_wall_mass: float | None = None, walls: bool = True) -> Scene:
    """The kernel's scene of a checked disk file: every disk of mass 1 (as the lattice's), the
    top wall touching the highest disk, of mass ``top_wall_mass`` (default: the width, as the
    lattice's long row). ``walls``: check_disks's."""
    check_disks(disks, width, walls)
    order, nb = scene_order(disks)
    n = disks.n
    x, y, r = disks.x[order], disks.y[order], disks.radius[order]
    q0 = np.empty(2 * n + 1)
    q0[0:2 * n:2] = x
    q0[1:2 * n:2] = y
    q0[2 * n] = float(np.max(y + r))
    mass = np.ones(2 * n + 1)
    mass[2 * n] = float(width if top_wall_mass is None else top_wall_mass)
    modulus = None
    if disks.stiffness is not None and np.any(disks.stiffness != 1.0):
        modulus = disks.stiffness[order].astype(np.float64)
    return Scene((n,), r.astype(np.float64), q0, mass, np.ones(n, dtype=np.bool_), float(width), float(k_ratio),
                 float(load), np.arange(nb), modulus=modulus, loaded_start=True)


def format_number(v: float) -> str:
    """A float written so that it reads back to the same bits."""
    return repr(float(v))


def write_disks(path: str | Path, x, y, radius, width: float, stiffness=None, comments=()) -> None:
    """A disk file (the format parse_disks reads): the '# width W' line, any further comment
    lines, the header and one row per disk, every number to the last bit; written through
    PATH.partial, so that a failed write leaves no file."""
    lines = [f"# width {format_number(width)}"] + [f"# {c}" for c in comments]
    cols = ["x", "y", "radius"] + (["stiffness"] if stiffness is not None else [])
    lines.append(",".join(cols))
    arrays = [np.asarray(x), np.asarray(y), np.asarray(radius)] + ([np.asarray(stiffness)] if stiffness is not None
                                                                   else [])
    for row in zip(*arrays):
        lines.append(",".join(format_number(v) for v in row))
    out = Path(path)
    tmp = out.with_name(out.name + ".partial")
    try:
        tmp.write_text("\n".join(lines) + "\n")
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
