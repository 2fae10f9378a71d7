"""The Fig. 4 experiments against the frictional ramp (the friction issue, section 4).

For each packing of fig4_configs.csv: the measured F_o,3 against F_i (Fig. 4E) beside the
simulated ramp in newtons, the slopes above the threshold without friction and with the
config's, and the packing's force against top-plate travel beside the Instron's force against
crosshead displacement. ``fit_friction`` fits one mu (and optionally one modulus scale) to all
three measured curves, and scores the config's own mu beside it.

A modulus scale s multiplies every stiffness. Hertz and Mindlin contacts are homogeneous in the
stiffness, so a packing of moduli s k under F has the displacements of moduli k under F / s:
one ramp in reduced units serves every s, read at F_i / (s k_soft D^2).
"""
from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from granforce.experiments.compare import ExpCurve, ExperimentPacking, SlopeFit, fit_slope, read_packings, read_summary
from granforce.errors import UserError
from granforce.inputs import read_text


@dataclass(frozen=True)
class InstronRun:
    name: str
    displacement_mm: np.ndarray
    force_N: np.ndarray

    def travel(self, lo_N: float, hi_N: float) -> float:
        """Crosshead travel between the first time the force reaches lo_N and hi_N (mm); NaN
        where the run never reaches hi_N."""
        top = np.maximum.accumulate(self.force_N)
        if top[-1] < hi_N:
            return float("nan")
        a = np.argmax(top >= lo_N)
        b = np.argmax(top >= hi_N)
        return float(self.displacement_mm[b] - self.displacement_mm[a])


def read_instron(path: str | Path) -> InstronRun:
    """An Instron export: ``Time,Displacement,Force``, a units row, quoted numbers; a blank
    first line is allowed."""
    p = Path(path)
    rows = [r for r in csv.reader(read_text(p, "Instron export").splitlines()) if r and any(c.strip() for c in r)]
    if len(rows) < 4 or [h.strip().lower() for h in rows[0][:3]] != ["time", "displacement", "force"]:
        raise UserError(f"{p}: not an Instron export (a 'Time,Displacement,Force' header, a units row, data)")
    try:
        data = np.array([[float(c) for c in r[:3]] for r in rows[2:]])
    except ValueError:
        raise UserError(f"{p}: a data row is not three numbers") from None
    return InstronRun(p.name, data[:, 1], data[:, 2])


def instron_runs(experiments: Path, packing: ExperimentPacking) -> list[InstronRun]:
    """Every Instron export beside the packing's Fig. 4E table."""
    folder = (experiments / packing.summary_file).parent
    summary = (experiments / packing.summary_file).name
    return [read_instron(f) for f in sorted(folder.glob("*.csv")) if f.name != summary]


@dataclass(frozen=True)
class FrictionRow:
    packing: ExperimentPacking
    curve: ExpCurve
    exp: SlopeFit
    loads_N: np.ndarray          # the ramp's F_i in newtons
    fo3: dict                    # mu -> F_o,3 / F_i along the ramp (NaN where not converged)
    slope: dict                  # mu -> SlopeFit above the threshold, or None
    first_rearranged_N: dict     # mu -> F_i (N) of the first rearranged state, or None
    top_mm: dict                 # mu -> top wall height (mm) along the ramp
    travel_exp_mm: list          # each Instron run's crosshead travel from lo to hi N
    travel_sim_mm: float         # the top wall's travel from lo to hi N at the config's mu
    travel_scale: float          # the modulus scale s at which the simulated travel is the measured
    instron: list                # the InstronRuns
    ensemble_slopes: np.ndarray = None    # the slope above the threshold at the config's mu on every
                                          # draw of scene.ensemble (NaN where a draw rearranged first)


def _curve_at(loads_N, values, at_N):
    ok = np.isfinite(values)
    if ok.sum() < 2:
        return np.full(np.shape(at_N), np.nan)
    return np.interp(at_N, loads_N[ok], values[ok], left=np.nan, right=np.nan)


def _travel(loads_N, top_mm, lo, hi, scale=1.0) -> float:
    """Top wall travel between F = lo and hi (N) for moduli scaled by ``scale``."""
    a, b = _curve_at(loads_N, top_mm, np.array([lo, hi]) / scale)
    return float(a - b)


def _scale_for_travel(loads_N, top_mm, lo, hi, target) -> float:
    """The modulus scale s with the simulated travel equal to ``target`` (bisection in log s over
    the scales the ramp covers); NaN where none does."""
    from scipy.optimize import brentq

    covered = loads_N[np.isfinite(top_mm)]
    if covered.size == 0:   # no step of the ramp converged
        return float("nan")
    # the ramp is read at lo / s and hi / s, which must lie inside the loads it covers
    s_min, s_max = hi / covered.max() * (1 + 1e-9), lo / covered.min() * (1 - 1e-9)
    if not s_min < s_max:
        return float("nan")
    f = lambda ls: _travel(loads_N, top_mm, lo, hi, np.exp(ls)) - target   # noqa: E731
    try:
        return float(np.exp(brentq(f, np.log(s_min), np.log(s_max), xtol=1e-6)))
    except ValueError:
        return float("nan")


def _draw_slope(scene, genome, friction, loads, loads_N, ramp_steps, tol, max_steps, threshold) -> float:
    from granforce.dem.friction.ramp import frictional_ramp

    ramp = frictional_ramp(scene, genome, friction, loads, ramp_steps, tol, max_steps)
    ok = ramp.converged & (loads_N > threshold)
    if ramp.rearranged[ok].any() or ok.sum() < 3:
        return float("nan")
    return fit_slope(loads_N[ok], ramp.forces[ok, 2] * loads_N[ok], threshold).slope


def friction_comparison(experiments, scene, friction, loads, ramp_steps: int, tol: float, max_steps: int, units,
                        threshold: float = 4.0, travel_N=(4.0, 10.0), draws=()) -> list[FrictionRow]:
    """The ramp of every packing without friction and with ``friction``, against the
    measurements, and on every scene of ``draws`` (a polydispersity ensemble) with friction.
    ``loads`` are F_i / (k_soft D^2)."""
    from dataclasses import replace

    from granforce.genome import parse_genome
    from granforce.dem.friction.ramp import frictional_ramp

    d = Path(experiments)
    packings = read_packings(d)
    for pk in packings:
        parse_genome(pk.genome, scene.n, what=f"{d / 'fig4_configs.csv'}: genome of {pk.name!r}")
    loads = np.asarray(loads, float)
    loads_N = np.asarray(units.force_N(loads))
    lo, hi = travel_N
    out = []
    laws = {0.0: replace(friction, mu=0.0, mu_wall=0.0), friction.mu: friction}
    for pk in packings:
        curve = read_summary(d / pk.summary_file)
        fo3, slope, first, top = {}, {}, {}, {}
        for mu, law in laws.items():
            ramp = frictional_ramp(scene, pk.genome, law, loads, ramp_steps, tol, max_steps)
            fo3[mu] = ramp.forces[:, 2]
            ok = ramp.converged & ~ramp.rearranged if mu == friction.mu else ramp.converged
            slope[mu] = (fit_slope(loads_N[ok], fo3[mu][ok] * loads_N[ok], threshold)
                         if (loads_N[ok] > threshold).sum() >= 3 else None)
            first[mu] = None if ramp.first_rearranged is None else float(units.force_N(ramp.first_rearranged))
            top[mu] = ramp.top * units.diameter_mm
        runs = instron_runs(d, pk)
        travels = [r.travel(lo, hi) for r in runs]
        sim = _travel(loads_N, top[friction.mu], lo, hi)
        measured = float(np.nanmean(travels)) if np.isfinite(travels).any() else float("nan")
        scale = _scale_for_travel(loads_N, top[friction.mu], lo, hi, measured) if np.isfinite(measured) else float("nan")
        spread = np.array([_draw_slope(d_scene, pk.genome, friction, loads, loads_N, ramp_steps, tol, max_steps,
                                       threshold) for d_scene in draws])
        out.append(FrictionRow(pk, curve, fit_slope(curve.fi, curve.fo, threshold), loads_N, fo3, slope, first, top,
                               travels, sim, scale, runs, spread))
    return out


@dataclass(frozen=True)
class AloneFit:
    """One packing's own best mu: the scan's mu of lowest chi2 per point, refined between that
    mu's neighbours on the scan (a bounded 1-D minimisation of chi2), and chi2 and RMS of the
    ramp solved at the refined mu."""
    mu: float                    # the refined mu
    chi2: float                  # mean ((sim - exp) / err)^2 at mu
    rms_N: float                 # RMS of simulated - measured F_o,3 at mu (N)
    grid_mu: float               # the scan's mu of lowest chi2
    grid_chi2: float             # its chi2 per point
    at_scan_edge: bool           # grid_mu is the scan's first or last value: the lowest chi2 may lie beyond


@dataclass(frozen=True)
class ConfigMuFit:
    """The config's own friction (mu between disks, mu_wall at the walls) against the
    measurements at the fit's modulus scale: what the fitted mu is weighed against."""
    mu: float
    mu_wall: float
    chi2: dict                   # packing name -> chi2 per point
    rms_N: dict                  # packing name -> RMS of simulated - measured F_o,3 (N)


@dataclass(frozen=True)
class FrictionFit:
    mu: float
    mu_err: float
    scale: float                 # the common modulus scale (1 where not fitted)
    scale_err: float             # NaN where not fitted
    rms_N: dict                  # packing name -> RMS of simulated - measured F_o,3 above the threshold (N)
    chi2: dict                   # packing name -> mean ((sim - exp) / err)^2
    best_mu_alone: dict          # packing name -> AloneFit, at the common scale
    unexplained: list            # packings whose refined best mu alone leaves chi2 per point > 4
    evaluations: int             # the mu values ramped
    scan: tuple                  # the mu values scanned
    start_mu: float = float("nan")   # where the least squares started: the scan's mu of lowest total chi2,
                                     # refined between its neighbours
    scale_range: tuple = (1.0, 1.0)  # the scales the ramp covers for every measured point (the fit's bounds)
    config: ConfigMuFit | None = None   # the config's mu and mu_wall, scored as the fit is


SCAN_MU = (0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0)
EXPLAINED_CHI2 = 4.0             # chi2 per point: within twice the error bars on average


def refine_on_scan(f, scan, xatol: float = 2e-3) -> tuple[float, float, float, float]:
    """The lowest of ``f`` over the sorted ``scan`` and a bounded 1-D minimisation (scipy's
    bounded Brent) of ``f`` between that point's neighbours on the scan (between it and its one
    neighbour at an end). Returns (grid x, f there, refined x, f there); the refined point is
    the grid's where the minimisation found nothing lower, so f(refined) <= f(grid) always."""
    from scipy.optimize import minimize_scalar

    scan = sorted(float(x) for x in scan)
    values = [float(f(x)) for x in scan]
    i = int(np.argmin(values))
    lo, hi = scan[max(i - 1, 0)], scan[min(i + 1, len(scan) - 1)]
    best = (scan[i], values[i])
    if lo < hi:
        r = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": xatol})
        x = round(float(r.x), 9)
        fx = float(f(x))
        if fx < best[1]:
            best = (x, fx)
    return scan[i], values[i], best[0], best[1]


def fit_friction(experiments, scene, friction, loads, ramp_steps: int, tol: float, max_steps: int, units,
                 threshold: float = 4.0, fit_scale: bool = False, scan=SCAN_MU) -> FrictionFit:
    """One mu (disks and walls alike, as the friction issue's LAMMPS runs) for all three
    packings, by weighted least squares of the simulated F_o,3 against the measured one above
    ``threshold`` (weights 1 / the measured error), with a common modulus scale where
    ``fit_scale``. The ramp is not smooth in mu (contacts stick or slide: chi2 jumps, and has
    several minima), so the least squares starts from the scan's mu of lowest total chi2 (at its
    best scale), refined between that mu's neighbours, and its derivatives are finite
    differences of a few per cent. Each packing is also fitted alone the same way (at the
    common scale): its lowest chi2 per point over ``scan``, refined between the neighbours, tells
    the packing that no mu explains (chi2 per point > 4 there). ``friction``'s own mu and mu_wall
    are scored beside the fit, at its scale (``config``)."""
    from dataclasses import replace

    from scipy.optimize import least_squares

    from granforce.genome import parse_genome
    from granforce.dem.friction.ramp import frictional_ramp

    d = Path(experiments)
    packings = read_packings(d)
    for pk in packings:
        parse_genome(pk.genome, scene.n, what=f"{d / 'fig4_configs.csv'}: genome of {pk.name!r}")
    curves = [read_summary(d / pk.summary_file) for pk in packings]
    loads = np.asarray(loads, float)
    loads_N = np.asarray(units.force_N(loads))
    picked = [(c.fi > threshold) & np.isfinite(c.fo) & (c.err > 0) for c in curves]
    cache: dict = {}

    def ramp_fo3(k: int, mu: float, mu_wall: float | None = None) -> np.ndarray:
        key = (round(float(mu), 9), round(float(mu if mu_wall is None else mu_wall), 9), k)
        if key not in cache:
            law = replace(friction, mu=key[0], mu_wall=key[1])
            cache[key] = frictional_ramp(scene, packings[k].genome, law, loads, ramp_steps, tol, max_steps).forces[:, 2]
        return cache[key]

    def packing_residual(k: int, mu: float, scale: float, mu_wall: float | None = None) -> np.ndarray:
        c, sel = curves[k], picked[k]
        fi = c.fi[sel]
        sim = _curve_at(loads_N, ramp_fo3(k, mu, mu_wall), fi / scale) * fi
        # a measured point the ramp does not reach at this scale counts as far off, not as nothing
        return np.where(np.isfinite(sim), (sim - c.fo[sel]) / c.err[sel], 1e3)

    def scores(mu: float, scale: float, mu_wall: float | None = None) -> tuple[dict, dict]:
        """(RMS in N, chi2 per point) of every packing."""
        rms, chi2 = {}, {}
        for k, pk in enumerate(packings):
            r = packing_residual(k, mu, scale, mu_wall)
            rms[pk.name] = float(np.sqrt(np.mean((r * curves[k].err[picked[k]]) ** 2)))
            chi2[pk.name] = float(np.mean(r ** 2))
        return rms, chi2

    def residuals(p) -> np.ndarray:
        mu, scale = p[0], (p[1] if fit_scale else 1.0)
        return np.concatenate([packing_residual(k, mu, scale) for k in range(len(packings))])

    lo_scale = max(1.0, max(c.fi[s].max() for c, s in zip(curves, picked)) / loads_N.max()) * 1.0001
    hi_scale = min(c.fi[s].min() for c, s in zip(curves, picked)) / loads_N.min() * 0.9999

    def best_scale(mu: float) -> tuple[float, float]:
        """The scale of lowest total chi2 at ``mu`` (one ramp serves every scale, so this costs no
        ramp): the lowest of 200 log-spaced scales, refined between its neighbours."""
        if not fit_scale:
            return 1.0, float(np.sum(residuals([mu]) ** 2))
        ss = lambda ls: float(np.sum(residuals([mu, np.exp(ls)]) ** 2))   # noqa: E731
        _, _, ls, cost = refine_on_scan(ss, np.linspace(np.log(lo_scale), np.log(hi_scale), 200), xatol=1e-4)
        return float(np.exp(ls)), cost

    _, _, mu0, _ = refine_on_scan(lambda m: best_scale(m)[1], scan)
    x0 = [mu0] + ([best_scale(mu0)[0]] if fit_scale else [])
    lower = [0.0] + ([lo_scale] if fit_scale else [])
    upper = [2.0] + ([hi_scale] if fit_scale else [])
    sol = least_squares(residuals, x0, bounds=(lower, upper), diff_step=0.03, x_scale=1.0)
    m, p = sol.fun.size, len(x0)
    s2 = float(sol.fun @ sol.fun) / max(m - p, 1)
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * s2
        errs = np.sqrt(np.diag(cov))
    except np.linalg.LinAlgError:
        errs = np.full(p, np.nan)
    # the trust region takes no step that raises the cost; kept as a guard all the same
    x = sol.x if float(sol.fun @ sol.fun) <= float(np.sum(residuals(x0) ** 2)) else np.asarray(x0, float)
    mu, scale = float(x[0]), float(x[1]) if fit_scale else 1.0
    rms, chi2 = scores(mu, scale)
    best, unexplained = {}, []
    ends = (min(scan), max(scan))
    for k, pk in enumerate(packings):
        grid_mu, grid_chi2, mu_k, chi_k = refine_on_scan(lambda m_: float(np.mean(packing_residual(k, m_, scale) ** 2)),
                                                         scan)
        rms_k = float(np.sqrt(np.mean((packing_residual(k, mu_k, scale) * curves[k].err[picked[k]]) ** 2)))
        best[pk.name] = AloneFit(mu_k, chi_k, rms_k, grid_mu, grid_chi2, grid_mu in ends)
        if chi_k > EXPLAINED_CHI2:   # off by more than twice its error bars on average, at its best mu
            unexplained.append(pk.name)
    evaluations = len({key[0] for key in cache})   # the fit's own: mu_wall = mu
    config_rms, config_chi2 = scores(friction.mu, scale, friction.mu_wall)
    config = ConfigMuFit(friction.mu, friction.mu_wall, config_chi2, config_rms)
    return FrictionFit(mu, float(errs[0]), scale, float(errs[1]) if fit_scale else float("nan"), rms, chi2, best,
                       unexplained, evaluations, tuple(sorted(scan)), float(mu0),
                       (float(lo_scale), float(hi_scale)) if fit_scale else (1.0, 1.0), config)
