"""Helpers every command shares: output paths, JSON, consoles, genome input."""
from __future__ import annotations

import csv
import json
import math
import os
import sys
from pathlib import Path

import numpy as np
from rich.console import Console, ConsoleDimensions
from rich.table import Table
from rich.text import Text

from granforce.errors import UserError
from granforce.genome import genome_to_str, parse_genome, resolve_named
from granforce.inputs import read_text
from granforce.search.topsis import check_weights

# wider than any row granforce writes, so nothing is wrapped or cut with an ellipsis
_UNCUT_WIDTH = 100_000


class _Console(Console):
    """A console that cuts to a terminal's width only when it writes to a terminal: through a
    pipe or into a file, tables and Markdown rows come out whole. (Rich would take the width of
    whichever standard stream is a terminal, or 80 columns.)"""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        if "width" not in kwargs:
            self._width = None   # rich fixes COLUMNS here; `size` reads it, for terminals only

    @property
    def size(self) -> ConsoleDimensions:
        size = Console.size.fget(self)
        if self._width is not None or self.is_terminal:
            return size
        return ConsoleDimensions(_UNCUT_WIDTH, size.height)

    @size.setter
    def size(self, new_size) -> None:
        Console.size.fset(self, new_size)

    def print(self, *objects, **kwargs) -> None:
        if not self.is_terminal:
            for table in objects:
                if isinstance(table, Table):
                    _unwrapped_titles(self, table)
        super().print(*objects, **kwargs)


def _unwrapped_titles(console: Console, table: Table) -> None:
    """Rich wraps a table's title and caption to the table's width, whatever the console's: a
    title longer than its table (a long path in `info`) would break over lines in a pipe."""
    for key in ("title", "caption"):
        text = getattr(table, key)
        if isinstance(text, (str, Text)):
            text = console.render_str(text, highlight=False) if isinstance(text, str) else text.copy()
            text.no_wrap, text.overflow = True, "ignore"
            setattr(table, key, text)


err_console = _Console(stderr=True)
out_console = _Console()


# the parameter names every command gives the files it writes; any other path it is given is an input
OUTPUT_PARAMS = ("out", "plot", "csv_out", "lammps_out", "vtk_out")


def check_new_output(path: str | Path | None, overwrite: bool, figure: bool = False) -> Path | None:
    """Refuse an output path before any work is done: a folder, a missing folder, an existing file
    (unless overwrite, and never one another run holds), a figure format matplotlib cannot
    write (``figure``), and a file that is an input or another output of the same command."""
    if path is None:
        return None
    p = Path(path)
    if p.is_dir():
        raise UserError(f"{p}: is a folder, not a file")
    if not p.parent.is_dir():
        raise UserError(f"{p}: the folder {p.parent} does not exist")
    if figure:
        _check_figure_format(p)
    _check_distinct(p)
    if p.exists() and not overwrite:
        raise UserError(f"{p}: output file exists; pass --overwrite to replace it")
    if overwrite:
        from granforce.io.hdf5 import refuse_in_use

        refuse_in_use(p)
    return p


def _check_figure_format(p: Path) -> None:
    from matplotlib.backend_bases import FigureCanvasBase

    # pgf needs a LaTeX installation; savefig would append .png to a name without a suffix
    formats = sorted(set(FigureCanvasBase.get_supported_filetypes()) - {"pgf"})
    suffix = p.suffix.lower().removeprefix(".")
    if suffix not in formats:
        what = f"as '.{suffix}'" if suffix else "without a suffix"
        raise UserError(f"{p}: matplotlib cannot write a figure {what}; name it .{', .'.join(formats)}")


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:   # one does not exist (yet)
        return a.resolve() == b.resolve()


def param_label(param) -> str:
    """How the user wrote a parameter: an option's flag (--out), an argument's name (CONFIG)."""
    return param.opts[0] if param.param_type_name == "option" else param.name.upper()


def _names_file(text: str) -> bool:
    try:
        return Path(text).is_file()
    except (OSError, ValueError):   # too long for a file name, or a NUL in it
        return False


def _check_distinct(p: Path) -> None:
    """Refuse an output that is an input of the running command, or one of its other outputs
    (one file cannot hold two outputs, and nothing may write over what it reads)."""
    try:  # typer >= 0.20 vendors its own click
        from typer._click.globals import get_current_context
    except ImportError:  # pragma: no cover
        from click import get_current_context

    ctx = get_current_context(silent=True)
    if ctx is None:   # called outside a command
        return
    written = ctx.meta.setdefault("granforce.outputs", [])
    taken = {label for label, _ in written}
    own, inputs = None, []
    for param in ctx.command.params:
        values = ctx.params.get(param.name)
        values = values if isinstance(values, (list, tuple)) else [values]
        label = param_label(param)
        for v in values:
            if not isinstance(v, Path) and not (isinstance(v, str) and _names_file(v)):
                continue   # a str is a path only where it names a file (--genome C* is no path)
            if param.name not in OUTPUT_PARAMS:
                inputs.append((label, Path(v)))
            elif own is None and label not in taken and Path(v) == p:
                own = label
    mine = own or "an output"
    for label, q in inputs:
        if _same_file(p, q):
            raise UserError(f"{p}: {mine} would write over {label}, an input of this command; name another file")
    for label, q in written:
        if _same_file(p, q):
            raise UserError(f"{p}: {mine} would write over {label}, another output of this command; name another file")
    written.append((mine, p))


def emit_json(obj) -> None:
    sys.stdout.write(json.dumps(obj, default=_json_default) + "\n")
    sys.stdout.flush()


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def resolve_genome_arg(text: str, n: int, what: str = "--genome") -> str:
    """A genome as given on the command line (0/1 characters, or a named packing) as 0/1 text."""
    return genome_to_str(parse_genome(resolve_named(text) or text, n, what=what))


def parse_weights(text: str, what: str = "--weights") -> tuple[float, float]:
    """TOPSIS weights W_FLIPS,W_FORCE (or the config's two objectives in order)."""
    w = check_weights(parse_float_list(text, what, 2), 2, what)
    return float(w[0]), float(w[1])


def read_genome_file(path: str | Path) -> list[str]:
    """One genome per line, or a CSV with a ``genome`` column."""
    return [g for _, g in numbered_genomes(path)]


def numbered_genomes(path: str | Path) -> list[tuple[int, str]]:
    """The genomes of a genome file, each with its line number (for error messages)."""
    p = Path(path)
    text = read_text(p, "genome file")
    lines = [(i, ln.strip()) for i, ln in enumerate(text.splitlines(), 1) if ln.strip()]
    if not lines:
        raise UserError(f"{p}: holds no genomes")
    first = lines[0][1]
    if "," in first or first.lower() == "genome":
        header = next(csv.reader([first]))
        if "genome" not in header:
            raise UserError(f"{p}: a CSV genome file needs a 'genome' column, found {header}")
        col = header.index("genome")
        out = []
        for i, ln in lines[1:]:
            row = next(csv.reader([ln]))
            if col >= len(row):
                raise UserError(f"{p}: line {i}: has no 'genome' column")
            out.append((i, row[col].strip()))
        return out
    return lines


def parse_float_list(text: str, what: str, n: int | None = None) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UserError(f"{what} {text!r}: expected comma-separated numbers") from None
    if not all(math.isfinite(v) for v in vals):   # float() takes "nan" and "inf"
        raise UserError(f"{what} {text!r}: expected finite numbers")
    if n is not None and len(vals) != n:
        raise UserError(f"{what} {text!r}: expected {n} numbers, got {len(vals)}")
    return vals
