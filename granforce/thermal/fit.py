"""The model's constants from temperature logs (``granforce fit-thermal``).

A log holds, at each time, the temperature of some particles and the power of every heater
(constant from one row to the next). The model runs each log from its first row's
temperatures through its heater settings, and scipy's least_squares fits, on a log scale, the
loss to the surroundings, the heat capacity, the latent heat and (where the logs' particles
touch) the contacts' conductance scale to every logged temperature at once. Uncertainties are
the usual ones of a least-squares fit: the inverse of J^T J times the residual variance.
"""
from __future__ import annotations

import itertools

from dataclasses import asdict, dataclass

import numpy as np

from granforce.errors import UserError
from granforce.thermal.network import ThermalNetwork
from granforce.thermal.params import ThermalParams
from granforce.thermal.transient import Model, Stage, integrate

FIT_KEYS = ("loss_W_per_K", "heat_capacity_J_per_K", "latent_J", "contact_scale")


@dataclass(frozen=True, eq=False)
class ThermalLog:
    """One log: ``times_s`` (t,), ``temperatures_C`` (t, k) of ``logged`` (k,) 0-based
    particles (NaN where a reading is missing), ``powers_W`` (t, n) every heater."""

    source: str
    times_s: np.ndarray
    logged: np.ndarray
    temperatures_C: np.ndarray
    powers_W: np.ndarray


@dataclass(frozen=True, eq=False)
class ThermalFit:
    params: ThermalParams
    keys: tuple[str, ...]
    values: dict
    errors: dict
    rms_C: float
    residual_C: dict          # per log: rms residual
    predictions: list         # per log: (t, k) fitted temperatures
    evaluations: int


class TrialParams(ThermalParams):
    """A fit's trial constants. They only run the logs' own heater settings, so the heater check
    (heater_max_W against what a soft particle loses at the trial's loss) does not bound them: a
    step of least squares may pass it on the way to constants within it, and it judges only the
    fitted constants (:func:`fit_logs`)."""

    def problems(self) -> list[str]:
        return self.model_problems()


def stages_of(log: ThermalLog) -> list[Stage]:
    """The log's heater settings as constant stages (each row's powers hold until the next)."""
    out = []
    t = log.times_s
    start = 0
    for r in range(1, t.size + 1):
        if r == t.size or not np.array_equal(log.powers_W[r], log.powers_W[start]):
            end = t[min(r, t.size - 1)]
            if end > t[start]:
                out.append(Stage(log.powers_W[start], float(end - t[start])))
            start = r
    return out


def predict(network: ThermalNetwork, params: ThermalParams, log: ThermalLog) -> np.ndarray:
    """The model's temperatures at the log's times for its logged particles."""
    model = Model(network, params)
    first = np.full(network.n, params.ambient_C)
    have = ~np.isnan(log.temperatures_C[0])
    first[log.logged[have]] = log.temperatures_C[0][have]
    h0 = model.enthalpy(first)
    tr = integrate(network, params, stages_of(log), h0, samples_per_s=4.0)
    times = tr.times_s + log.times_s[0]
    out = np.empty((log.times_s.size, log.logged.size))
    for c, p in enumerate(log.logged):
        out[:, c] = np.interp(log.times_s, times, tr.temperatures_C[:, p])
    return out


LOG_STEP = 1e-6   # the finite-difference step of each fitted constant's log


def fit_logs(logs, networks, params: ThermalParams, keys=None) -> ThermalFit:
    """Fit ``keys`` (default: every one of FIT_KEYS the logs can tell apart) of ``params``
    to the logs, each run on its own network."""
    from scipy.optimize import least_squares

    networks = list(networks)
    if keys is None:
        keys = [k for k in FIT_KEYS if k != "contact_scale" or any(net.pairs.size for net in networks)]
    keys = tuple(keys)
    start = {k: constant_value(params, k) for k in keys}
    x0 = np.log([start[k] for k in keys])
    evaluations = [0]

    def with_x(x):
        return _with(params, dict(zip(keys, np.exp(x))))

    def residuals(x):
        evaluations[0] += 1
        p = with_x(x)
        parts = [rescale(net, params, p) for net in networks]
        res = [(predict(net, p, log) - log.temperatures_C).ravel() for net, log in zip(parts, logs)]
        r = np.concatenate(res)
        return np.where(np.isnan(r), 0.0, r)

    last = {}

    def cached(x):
        key = x.tobytes()
        if key not in last:
            last.clear()
            last[key] = residuals(x)
        return last[key]

    def jacobian(x):
        # forward differences of LOG_STEP in each log-constant: scipy's relative diff_step is
        # relative to |x|, which vanishes for a constant near 1 (log near 0) and leaves a step
        # below the integration's own noise (a fit stopped 1% off on noise-free logs)
        f0 = cached(x)
        jac = np.empty((f0.size, x.size))
        for i in range(x.size):
            xi = x.copy()
            xi[i] += LOG_STEP
            jac[:, i] = (residuals(xi) - f0) / LOG_STEP
        return jac

    x0 = _coarse_start(residuals, x0, keys)
    sol = least_squares(cached, x0, jac=jacobian, method="trf", x_scale=1.0, xtol=1e-10, ftol=1e-10)
    values = {k: float(np.exp(v)) for k, v in zip(keys, sol.x)}
    fitted = _usable(with_x(sol.x), values)
    r = sol.fun
    m = int(np.count_nonzero(~np.isnan(np.concatenate([log.temperatures_C.ravel() for log in logs]))))
    dof = max(1, m - len(keys))
    s2 = float(r @ r) / dof
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * s2
        sigma_log = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        sigma_log = np.full(len(keys), np.inf)
    errors = {k: float(values[k] * s) for k, s in zip(keys, sigma_log)}
    preds, per_log = [], {}
    for net, log in zip(networks, logs):
        pr = predict(rescale(net, params, fitted), fitted, log)
        preds.append(pr)
        d = pr - log.temperatures_C
        per_log[log.source] = float(np.sqrt(np.nanmean(d * d)))
    return ThermalFit(fitted, keys, values, errors, float(np.sqrt(s2)), per_log, preds, evaluations[0])


# the melting plateau makes the fit's landscape kinked: from the documented defaults a logged
# heat capacity 20% higher is a local minimum away (3.6 and 4.2 W logs: 1.02 fitted for 1.2, a
# residual five times the noise). A 3 x 3 grid of the two constants that shape the transient,
# a few residual evaluations, picks the basin before least squares polishes it.
COARSE = (0.6, 1.0, 1.6)


def _coarse_start(residuals, x0, keys) -> np.ndarray:
    shape = [keys.index(k) for k in ("heat_capacity_J_per_K", "latent_J") if k in keys]
    if not shape:
        return x0
    best, best_cost = x0, float(np.sum(residuals(x0) ** 2))
    for factors in itertools.product(COARSE, repeat=len(shape)):
        if all(f == 1.0 for f in factors):
            continue
        x = x0.copy()
        for i, f in zip(shape, factors):
            x[i] += np.log(f)
        cost = float(np.sum(residuals(x) ** 2))
        if cost < best_cost:
            best, best_cost = x, cost
    return best


def constant_value(params: ThermalParams, key: str) -> float:
    return {"loss_W_per_K": params.loss, "heat_capacity_J_per_K": params.capacity, "latent_J": params.latent,
            "contact_scale": params.contact_scale}[key]


def _with(params: ThermalParams, values: dict) -> TrialParams:
    return TrialParams(**{**asdict(params), **{k: float(v) for k, v in values.items()}})


def _usable(trial: TrialParams, values: dict) -> ThermalParams:
    """The fitted constants as a config takes them, or one line on why a config cannot."""
    try:
        return ThermalParams(**asdict(trial))
    except ValueError as exc:
        fitted = ", ".join(f"{k} {v:.4g}" for k, v in values.items())
        raise UserError(f"the fitted constants ({fitted}) are not usable: {exc}") from None


def rescale(network: ThermalNetwork, built_with: ThermalParams, params: ThermalParams) -> ThermalNetwork:
    """A network built with ``built_with`` as ``params`` would have built it: its contact
    conductances scaled by the contact_scale ratio, its losses shifted by the loss change."""
    scale = params.contact_scale / built_with.contact_scale if built_with.contact_scale else 0.0
    walls = network.loss - built_with.loss
    return ThermalNetwork(params.loss + walls * scale, network.pairs, network.conductance * scale)
