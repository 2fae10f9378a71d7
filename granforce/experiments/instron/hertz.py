"""Hertz-law fits of single-particle compressions between steel plates (the paper's Fig. 3B/C).

F = 4/3 E* sqrt(R*) d^(3/2) with R* = R (a disk against a flat plate) and E_steel -> infinity, so
E* = E / (1 - nu^2) = k, the stiffness the DEM uses. The particle touches two plates in series,
so each contact's indentation d is half the crosshead travel, counted from first contact (the
first sample above ``contact_force``). The fit uses the loading curve up to the first sample
above the window's top, and the samples inside the force window.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from granforce.errors import UserError
from granforce.experiments.instron.readers import Trial


@dataclass(frozen=True)
class HertzFit:
    name: str
    k_Pa: float           # E* of the fixed-exponent fit
    k_err_Pa: float       # its standard error (samples treated as independent: optimistic)
    r2: float             # coefficient of determination of the fixed-exponent fit
    rms_N: float
    exponent: float       # free-exponent fit F = c d^n, a check of how Hertzian the particle is
    exponent_err: float
    prefactor: float      # c of the free fit, N / mm^n
    n_points: int
    contact_index: int
    d_mm: np.ndarray      # indentation of the loading curve (mm), from first contact
    force_N: np.ndarray   # its force
    window: tuple[float, float]

    @property
    def k_MPa(self) -> float:
        return self.k_Pa / 1e6


@dataclass(frozen=True)
class GroupFit:
    name: str
    trials: list[HertzFit]

    @property
    def k_values_MPa(self) -> np.ndarray:
        return np.array([t.k_MPa for t in self.trials])

    @property
    def k_mean_MPa(self) -> float:
        return float(self.k_values_MPa.mean())

    @property
    def k_std_MPa(self) -> float:
        v = self.k_values_MPa
        return float(v.std(ddof=1)) if v.size > 1 else float("nan")


def hertz_force(d_m: np.ndarray, k_Pa: float, radius_m: float) -> np.ndarray:
    return 4.0 / 3.0 * k_Pa * np.sqrt(radius_m) * np.power(np.clip(d_m, 0, None), 1.5)


def fit_trial(trial: Trial, radius_mm: float = 6.0, window: tuple[float, float] = (0.01, 1.5),
              contact_force: float = 0.01) -> HertzFit:
    lo, hi = window
    F = trial.force
    above = np.flatnonzero(F > contact_force)
    if above.size == 0:
        raise UserError(f"{trial.name}: the force never exceeds {contact_force} N, so there is no contact to fit")
    i0 = int(above[0])
    over = np.flatnonzero(F[i0:] > hi)
    i_end = i0 + int(over[0]) if over.size else int(np.argmax(F)) + 1
    travel = np.abs(trial.displacement[i0:i_end] - trial.displacement[i0])
    d_mm = travel / 2.0
    f_load = F[i0:i_end]
    sel = (f_load >= lo) & (f_load <= hi) & (d_mm > 0)
    if sel.sum() < 5:
        raise UserError(f"{trial.name}: only {int(sel.sum())} samples inside the window {lo}-{hi} N; widen --window")
    d = d_mm[sel] * 1e-3
    y = f_load[sel]
    R = radius_mm * 1e-3
    A = 4.0 / 3.0 * np.sqrt(R) * d**1.5
    k = float(A @ y / (A @ A))
    resid = y - k * A
    ssr = float(resid @ resid)
    n = y.size
    k_err = float(np.sqrt(ssr / max(n - 1, 1) / (A @ A)))
    sst = float(((y - y.mean()) ** 2).sum())
    r2 = 1.0 - ssr / sst if sst > 0 else float("nan")
    expo, expo_err, pref = _free_exponent(d_mm[sel], y)
    return HertzFit(trial.name, k, k_err, r2, float(np.sqrt(ssr / n)), expo, expo_err, pref, int(n), i0,
                    d_mm, f_load, (lo, hi))


def _free_exponent(d_mm: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """F = c d^n by least squares on the force (not on its logarithm, which would weight the
    noisy first samples most); started from a log-log line."""
    good = y > 2 * y.min() if y.min() > 0 else y > 0
    slope, icpt = np.polyfit(np.log(d_mm[good]), np.log(y[good]), 1) if good.sum() >= 2 else (1.5, 0.0)
    res = least_squares(lambda p: p[0] * d_mm ** p[1] - y, [np.exp(icpt), slope], method="lm")
    J = res.jac
    dof = max(y.size - 2, 1)
    cov = np.linalg.pinv(J.T @ J) * (2 * res.cost / dof)
    return float(res.x[1]), float(np.sqrt(max(cov[1, 1], 0.0))), float(res.x[0])


def fit_group(name: str, trials: list[Trial], **kw) -> GroupFit:
    return GroupFit(name, [fit_trial(t, **kw) for t in trials])


def split_groups(fits: list[HertzFit], spec: list[tuple[int, int]]) -> list[list[HertzFit]]:
    """Trials grouped by 1-based inclusive ranges, e.g. [(1, 2), (3, 5)]."""
    out = []
    for a, b in spec:
        if not 1 <= a <= b <= len(fits):
            raise UserError(f"--groups: range {a}-{b} does not fit the {len(fits)} trials")
        out.append(fits[a - 1:b])
    return out
