"""Heating and cooling in time, with the core's melting as a plateau.

Each particle's state is its enthalpy H above ambient (J). Its temperature rises as H / C up
to the melting point, stays there while the latent heat L goes in (the core melts), and rises
as H / C again once it is molten:

    T(H) = T_a + H / C                    for H <= H_m = C (T_0 - T_a)
         = T_0                            for H_m < H < H_m + L
         = T_0 + (H - H_m - L) / C        beyond.

dH_p/dt = P_p - loss_p (T_p - T_a) + sum_q G_pq (T_q - T_p). The heat lost to ambient is
integrated beside it as one more state. Every Runge-Kutta step (and every step of LSODA's
linear multistep methods) keeps a linear invariant of the equations exactly, and sum(H) +
lost - (heater energy) is one while the heaters are constant, so a transient runs stage by
stage (constant heaters in each) and its energy balance holds to round-off.

A network whose contacts conduct far faster than a particle loses heat (``conductance:
constant`` from about 0.05 W/K in the paper's packings, or a large contact_scale) is stiff:
its fastest mode decays in a fraction of a second while the heating takes minutes. RK45
would then take steps of that fraction throughout, its time and memory growing with the
conductance (at 10 W/K a 600 s transient of C* took 14,000 steps, 6 s, where the width-based
contacts take 180, 0.1 s), so such a network is integrated by LSODA, whose implicit steps
follow the heating instead.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from granforce.thermal.network import ThermalNetwork
from granforce.thermal.params import ThermalParams

RTOL = 1e-9
# RK45's stability interval on the negative real axis: a step h is stable while h * rate < 3.3
RK45_STABLE = 3.3


@dataclass(frozen=True)
class Stage:
    """Constant heaters ``powers_W`` (n,) for at most ``seconds``; ``until_molten``: the
    stage ends as soon as every one of these (0-based) particles is molten; ``until_solid``:
    as soon as every one of these is solid again."""

    powers_W: np.ndarray
    seconds: float
    until_molten: tuple[int, ...] = ()
    until_solid: tuple[int, ...] = ()
    label: str = ""


@dataclass(frozen=True, eq=False)
class Transient:
    times_s: np.ndarray          # (t,)
    temperatures_C: np.ndarray   # (t, n)
    molten_fraction: np.ndarray  # (t, n)
    molten_s: list               # per particle: when its core had fully melted (first time), or None
    solid_s: list                # per particle: when a molten core had fully solidified again, or None
    heater_J: float
    stored_J: float
    lost_J: float
    stage_ends_s: list = field(default_factory=list)   # when each stage ended
    stages_done: list = field(default_factory=list)    # whether each stage's condition was met

    @property
    def balance_error(self) -> float:
        """(heater - stored - lost) / heater: zero to round-off."""
        return (self.heater_J - self.stored_J - self.lost_J) / max(abs(self.heater_J), 1e-300)

    def peak_C(self, particles) -> float:
        idx = list(particles)
        return float(self.temperatures_C[:, idx].max()) if idx else float("nan")


class Model:
    """The right-hand side of one network."""

    def __init__(self, network: ThermalNetwork, params: ThermalParams):
        self.network = network
        self.params = params
        self.c = params.capacity
        self.latent = params.latent
        self.h_melt = self.c * (params.melt_C - params.ambient_C)
        self.i = network.pairs[:, 0]
        self.j = network.pairs[:, 1]

    def rise(self, h: np.ndarray) -> np.ndarray:
        """T - T_a for enthalpies h (any shape whose first axis is the particles)."""
        below = h / self.c
        above = (h - self.latent) / self.c
        return np.where(h <= self.h_melt, below, np.where(h < self.h_melt + self.latent, self.h_melt / self.c, above))

    def molten(self, h: np.ndarray) -> np.ndarray:
        if self.latent == 0:
            return (h > self.h_melt).astype(float)
        return np.clip((h - self.h_melt) / self.latent, 0.0, 1.0)

    def enthalpy(self, temperatures_C: np.ndarray, molten: np.ndarray | None = None) -> np.ndarray:
        """H of particles at temperatures T, solid below T_0 and molten above (``molten``:
        the fraction of those exactly at T_0, default 0)."""
        rise = np.asarray(temperatures_C, float) - self.params.ambient_C
        t0 = self.params.melt_C - self.params.ambient_C
        frac = np.zeros_like(rise) if molten is None else np.asarray(molten, float)
        return np.where(rise < t0, self.c * rise, np.where(rise > t0, self.c * rise + self.latent,
                                                           self.h_melt + frac * self.latent))

    def derivative(self, powers):
        loss = self.network.loss
        g = self.network.conductance
        i, j = self.i, self.j

        def f(_t, y):
            h = y[:-1]
            r = self.rise(h)
            across = g * (r[j] - r[i])
            dh = powers - loss * r
            np.add.at(dh, i, across)
            np.add.at(dh, j, -across)
            out = np.empty_like(y)
            out[:-1] = dh
            out[-1] = loss @ r
            return out

        return f


def fastest_rate(network: ThermalNetwork, capacity: float) -> float:
    """An upper bound (1/s) on the decay rate of the network's fastest mode: the largest
    eigenvalue of K / C, bounded by Gershgorin's discs (loss + twice the contacts, a row)."""
    row = network.loss.astype(float)
    np.add.at(row, network.pairs[:, 0], 2.0 * network.conductance)
    np.add.at(row, network.pairs[:, 1], 2.0 * network.conductance)
    return float(row.max(initial=0.0)) / capacity


def method_for(network: ThermalNetwork, params: ThermalParams, max_step: float) -> str:
    """RK45 where its steps are set by accuracy or max_step; LSODA where RK45's stability would
    set them (a stiff network). On the plateau a particle's temperature does not follow its
    enthalpy, so the bound holds whatever melts."""
    return "LSODA" if fastest_rate(network, params.capacity) * max_step > RK45_STABLE else "RK45"


def integrate(network: ThermalNetwork, params: ThermalParams, stages, h0=None, max_step: float = 5.0,
              samples_per_s: float = 2.0) -> Transient:
    """Run ``stages`` one after another from enthalpies ``h0`` (default: every particle
    solid at ambient). Output is sampled on a regular grid, stage ends and melt times
    included."""
    from scipy.integrate import solve_ivp

    model = Model(network, params)
    method = method_for(network, params, max_step)
    n = network.n
    h = np.zeros(n) if h0 is None else np.asarray(h0, float).copy()
    h_start = h.copy()
    t = 0.0
    lost = 0.0
    heater = 0.0
    times, states = [0.0], [h.copy()]
    ends, done = [], []
    for stage in stages:
        powers = np.asarray(stage.powers_W, float)
        f = model.derivative(powers)
        events = []
        if stage.until_molten:
            idx = list(stage.until_molten)

            def all_molten(_t, y, idx=idx):
                return float(np.min(y[idx] - (model.h_melt + model.latent)))
            all_molten.terminal, all_molten.direction = True, 1
            events.append(all_molten)
        if stage.until_solid:
            idx = list(stage.until_solid)

            def all_solid(_t, y, idx=idx):
                return float(model.h_melt - np.max(y[idx]))
            all_solid.terminal, all_solid.direction = True, 1
            events.append(all_solid)
        already = (stage.until_molten and np.all(h[list(stage.until_molten)] >= model.h_melt + model.latent)) or \
                  (stage.until_solid and np.all(h[list(stage.until_solid)] <= model.h_melt))
        if already or stage.seconds <= 0:
            ends.append(t)
            done.append(bool(already) or not (stage.until_molten or stage.until_solid))
            continue
        y0 = np.concatenate([h, [0.0]])
        scale = max(model.h_melt + model.latent, 1e-300)
        sol = solve_ivp(f, (0.0, float(stage.seconds)), y0, method=method, rtol=RTOL, atol=RTOL * scale,
                        max_step=max_step, events=events or None, dense_output=True)
        if sol.status < 0:
            raise RuntimeError(f"the thermal transient failed: {sol.message}")
        span = float(sol.t[-1])
        grid = np.linspace(0.0, span, max(2, int(np.ceil(span * samples_per_s)) + 1))[1:]
        grid = np.union1d(grid, sol.t[sol.t > 0])
        dense = sol.sol(grid)
        dense[:, -1] = sol.y[:, -1]   # the stage's last state exactly as integrated
        times.extend((t + grid).tolist())
        states.extend(dense[:-1].T.copy())
        h = sol.y[:-1, -1].copy()
        lost += float(sol.y[-1, -1])
        heater += float(powers.sum()) * span
        t += span
        ends.append(t)
        done.append(bool(sol.status == 1) or not events)
    states = np.array(states)
    times = np.array(times)
    temps = params.ambient_C + model.rise(states.T).T
    frac = model.molten(states.T).T
    molten_s, solid_s = _crossings(times, states, model)
    return Transient(times, temps, frac, molten_s, solid_s, heater, float(h.sum() - h_start.sum()), lost, ends, done)


def _crossings(times, states, model):
    """First full melt of each particle, and its first full solidification after that, from
    the sampled enthalpies (linear interpolation between samples)."""
    # a stage that ends on an event ends at its root, found to the integrator's tolerance
    slack = 10.0 * RTOL * (model.h_melt + model.latent)
    top = model.h_melt + model.latent - slack
    molten, solid = [], []
    for p in range(states.shape[1]):
        h = states[:, p]
        m = _first_cross(times, h, top, up=True)
        molten.append(m)
        start = None if m is None else int(np.searchsorted(times, m))
        solid.append(None if start is None else _first_cross(times[start:], h[start:], model.h_melt + slack, up=False))
    return molten, solid


def _first_cross(times, h, level, up: bool):
    """The first time h reaches ``level`` (from below where ``up``), or None."""
    reached = h >= level if up else h <= level
    k = np.flatnonzero(reached)
    if not k.size:
        return None
    k = int(k[0])
    if k == 0:
        return float(times[0])
    t0, t1, h0, h1 = times[k - 1], times[k], h[k - 1], h[k]
    return float(t0 + (level - h0) / (h1 - h0) * (t1 - t0)) if h1 != h0 else float(t1)
