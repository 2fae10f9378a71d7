"""granforce fit-law: the particles' contact stiffness k from Instron compressions (Fig. 3B/C)."""
from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer
from rich.table import Table

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console, parse_float_list
from granforce.errors import UserError
from granforce.inputs import input_file


def parse_ranges(text: str) -> list[tuple[int, int]]:
    """'1-2,3-5,6' -> [(1, 2), (3, 5), (6, 6)]."""
    out = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            a, _, b = part.partition("-")
            lo, hi = int(a), int(b) if b else int(a)
        except ValueError:
            raise UserError(f"--groups {text!r}: expected ranges of trial numbers like 1-2,3-5") from None
        if lo > hi:
            raise UserError(f"--groups {text!r}: range {part} runs backwards")
        out.append((lo, hi))
    if not out:
        raise UserError(f"--groups {text!r}: no ranges")
    return out


@app.command("fit-law")
def fit_law_cmd(
    files: List[Path] = typer.Argument(..., help="MATLAB .mat cell arrays of trials or Instron .csv exports; one group per file, the first is the reference (soft) one."),
    radius: float = typer.Option(6.0, "--radius", help="Particle radius R (mm)."),
    window: str = typer.Option("0.01,1.5", "--window", help="Force window of the fit, LOW,HIGH (N)."),
    contact_force: float = typer.Option(0.01, "--contact-force", help="First contact: the first sample above this force (N)."),
    groups: Optional[str] = typer.Option(None, "--groups", help="One file only: split its trials into groups, e.g. 1-2,3-5,6-8."),
    temperatures: Optional[str] = typer.Option(None, "--temperatures", help="With --groups: each group's temperature (C); adds the k(T) panel (Fig. 3C)."),
    melting: float = typer.Option(62.0, "--melting", help="Melting point marked on the k(T) panel (C)."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG: force against indentation with the fits (and k against temperature)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing plot."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
):
    """Fit F = 4/3 k sqrt(R) d^1.5 to every trial (d = half the crosshead travel from first
    contact) and report k per trial, the mean ± std per group, a free-exponent check and k_ratio."""
    from granforce.pipeline.law_fit import fit_law

    lo, hi = parse_float_list(window, "--window", 2)
    if not 0 <= lo < hi:
        raise UserError(f"--window {window!r}: need 0 <= LOW < HIGH")
    if not radius > 0:
        raise UserError(f"--radius {radius}: must be > 0")
    if not contact_force >= 0:
        raise UserError(f"--contact-force {contact_force}: must be >= 0")
    ranges = parse_ranges(groups) if groups is not None else None
    if ranges is not None and len(files) != 1:
        raise UserError("--groups splits the trials of a single file; give one FILE")
    temps = parse_float_list(temperatures, "--temperatures") if temperatures is not None else None
    if temps is not None:
        if ranges is None:
            raise UserError("--temperatures needs --groups (one temperature per group)")
        if len(temps) != len(ranges):
            raise UserError(f"--temperatures {temperatures!r}: {len(temps)} values for {len(ranges)} groups")
    for f in files:
        input_file(f)
    plot = check_new_output(plot, overwrite, figure=True)

    summary = fit_law(files, radius, (lo, hi), contact_force, ranges, temps)
    if plot is not None:
        summary.draw(plot, melting)
    if json_out:
        emit_json(summary.to_json())
        return
    _print(summary)


def _print(s) -> None:
    from granforce.pipeline.law_fit import exponent_mean

    lo, hi = s.window
    t = Table(title=f"granforce fit-law  R = {s.radius_mm:g} mm, window {lo:g}-{hi:g} N")
    for col in ("group", "trial", "k (MPa)", "R^2", "rms (N)", "free exponent n", "points"):
        t.add_column(col, justify="right" if col not in ("group", "trial") else "left")
    for g in s.groups:
        for i, tr in enumerate(g.trials):
            t.add_row(g.name if i == 0 else "", tr.name.removeprefix(g.name.split(" ")[0]) or tr.name,
                      f"{tr.k_MPa:.4f} ± {tr.k_err_Pa / 1e6:.4f}", f"{tr.r2:.4f}", f"{tr.rms_N:.4f}",
                      f"{tr.exponent:.3f} ± {tr.exponent_err:.3f}", str(tr.n_points))
        t.add_row("", "[b]mean ± std[/b]", f"[b]{g.k_mean_MPa:.4f} ± {g.k_std_MPa:.4f}[/b]", "", "",
                  f"{exponent_mean(g):.3f}", "", end_section=True)
    out_console.print(t)
    ref = s.groups[0]
    for g in s.groups[1:]:
        out_console.print(f"k_ratio {g.name} / {ref.name} = {g.k_mean_MPa / ref.k_mean_MPa:.4f}"
                          f"  (scene.k_ratio in a config)")
    out_console.print("A Hertzian contact has n = 1.5; n well above it (the stiff, metal-filled particles) means "
                      "the law only approximates them.")
