"""Experiment against simulation (the paper's Fig. 4E).

The experiments measured F_o,3 photoelastically against the input force F_i for three packings
(C*, Random 1, Random 2). O0_exp is the slope of F_o,3 against F_i above a threshold (4 N): below
it the packing is still settling. O0_sim is F_o,3 / F_i of the static solve at the small-load
default, where it does not depend on the load; a quasi-static load sweep over the experiments'
range shows where the contact network rearranges.
"""
from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from granforce.errors import UserError
from granforce.inputs import read_text


@dataclass(frozen=True)
class ExpCurve:
    fi: np.ndarray    # N
    fo: np.ndarray    # N, F_o,3
    err: np.ndarray   # N


@dataclass(frozen=True)
class SlopeFit:
    slope: float
    slope_err: float
    intercept: float
    n: int
    threshold: float


@dataclass(frozen=True)
class ExperimentPacking:
    name: str
    genome: str
    summary_file: str
    o_sim_paper: float
    o_exp_paper: float


@dataclass(frozen=True)
class PackingComparison:
    packing: ExperimentPacking
    curve: ExpCurve
    exp: SlopeFit
    o_sim: float                # F_o,3 / F_i at the small-load default
    sim_converged: bool
    sweep_loads_N: np.ndarray   # F_i of the sweep in newtons
    sweep_fo3: np.ndarray       # F_o,3 / F_i along the sweep (NaN where a step did not converge)
    sweep_changed: np.ndarray   # the contact network changed at this step
    sweep_slope: SlopeFit | None  # slope of the simulated F_o,3(F_i) above the threshold

    @property
    def sweep_range(self) -> tuple[float, float]:
        """Smallest and largest simulated F_o,3 / F_i of the sweep above the threshold."""
        sel = (self.sweep_loads_N > self.exp.threshold) & np.isfinite(self.sweep_fo3)
        if not sel.any():
            return float("nan"), float("nan")
        return float(self.sweep_fo3[sel].min()), float(self.sweep_fo3[sel].max())

    @property
    def first_change_N(self) -> float:
        idx = np.flatnonzero(self.sweep_changed)
        return float(self.sweep_loads_N[idx[0]]) if idx.size else float("nan")


def read_summary(path: str | Path) -> ExpCurve:
    """A Fig. 4E table: ``Input Force [N], Output Force [N], Error``."""
    p = Path(path)
    rows = [r for r in csv.reader(read_text(p, "Fig. 4E table").splitlines()) if r and any(c.strip() for c in r)]
    if not rows:
        raise UserError(f"{p}: is empty")
    header = [h.strip().lower() for h in rows[0]]
    want = {"input": None, "output": None, "error": None}
    for key in want:
        hit = [i for i, h in enumerate(header) if h.startswith(key)]
        if not hit:
            raise UserError(f"{p}: the header {rows[0]} has no {key.capitalize()!r} column")
        want[key] = hit[0]
    try:
        data = np.array([[float(r[want[k]]) for k in ("input", "output", "error")] for r in rows[1:]])
    except (ValueError, IndexError):
        raise UserError(f"{p}: a row after the header is not three numbers") from None
    if data.shape[0] < 3:
        raise UserError(f"{p}: fewer than 3 rows of data")
    return ExpCurve(data[:, 0], data[:, 1], data[:, 2])


def fit_slope(fi: np.ndarray, fo: np.ndarray, threshold: float = 4.0) -> SlopeFit:
    """Ordinary least-squares line through the points with F_i above ``threshold``."""
    sel = np.isfinite(fi) & np.isfinite(fo) & (fi > threshold)
    n = int(sel.sum())
    if n < 3:
        raise UserError(f"only {n} points above the threshold {threshold:g} N; lower --threshold")
    x, y = fi[sel], fo[sel]
    A = np.stack([x, np.ones_like(x)], axis=1)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ coef
    s2 = float(resid @ resid) / max(n - 2, 1)
    cov = np.linalg.inv(A.T @ A) * s2
    return SlopeFit(float(coef[0]), float(np.sqrt(cov[0, 0])), float(coef[1]), n, threshold)


def read_packings(experiments: str | Path) -> list[ExperimentPacking]:
    """``fig4_configs.csv``: name, genome, summary_file, O0_sim_paper, O0_exp_paper."""
    d = Path(experiments)
    p = d / "fig4_configs.csv"
    if not p.exists():
        raise UserError(f"{p}: no such file (--experiments names the folder with fig4_configs.csv)")
    rows = list(csv.DictReader(io.StringIO(read_text(p, "CSV file"), newline="")))
    need = {"name", "genome", "summary_file", "O0_sim_paper", "O0_exp_paper"}
    if not rows or not need <= set(rows[0]):
        raise UserError(f"{p}: needs the columns {sorted(need)}")
    out = []
    for r in rows:
        try:
            out.append(ExperimentPacking(r["name"], r["genome"].strip(), r["summary_file"].strip(), float(r["O0_sim_paper"]),
                               float(r["O0_exp_paper"])))
        except ValueError:
            raise UserError(f"{p}: row {r['name']!r}: O0_sim_paper / O0_exp_paper are not numbers") from None
    return out


def compare(experiments: str | Path, scene, settings, units, sweep_loads: np.ndarray,
            threshold: float = 4.0) -> list[PackingComparison]:
    """Read, fit and simulate every packing of ``fig4_configs.csv``. ``scene`` is at the
    small-load default; ``sweep_loads`` are F_i / (k_soft D^2)."""
    from granforce.dem.solve import solve
    from granforce.genome import parse_genome
    from granforce.design.evaluate import sweep_load

    d = Path(experiments)
    packings = read_packings(d)
    for pk in packings:
        parse_genome(pk.genome, scene.n, what=f"{d / 'fig4_configs.csv'}: genome of {pk.name!r}")
    curves = [read_summary(d / pk.summary_file) for pk in packings]
    fits = [fit_slope(c.fi, c.fo, threshold) for c in curves]
    res = solve(scene, [pk.genome for pk in packings], settings)
    out = []
    loads_N = np.asarray(units.force_N(np.asarray(sweep_loads, float)))
    for k, pk in enumerate(packings):
        if len(sweep_loads):
            sw = sweep_load(scene, pk.genome, np.asarray(sweep_loads, float), settings)
            fo3 = sw.forces[:, 2]
            ok = np.isfinite(fo3)
            slope = fit_slope(loads_N[ok], fo3[ok] * loads_N[ok], threshold) if (loads_N[ok] > threshold).sum() >= 3 else None
            changed = sw.network_changed
        else:
            fo3 = np.zeros(0)
            changed = np.zeros(0, bool)
            slope = None
        out.append(PackingComparison(pk, curves[k], fits[k], float(res.forces[k, 2]), bool(res.converged[k]),
                                     loads_N, fo3, changed, slope))
    return out

