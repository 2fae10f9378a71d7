"""The heat model against closed forms (RC heating, the melting plateau, steady states solved by
hand), its energy balance, and the holding LP against an independent brute force."""
from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from granforce.thermal import (Stage, ThermalParams, hold, hold_many, integrate, isolated, network_from_contacts,
                               plan_switch, steady_temperatures)
from granforce.thermal.fit import ThermalLog, fit_logs, predict
from granforce.thermal.steady import least_rise

P = ThermalParams()


def test_one_node_follows_the_rc_curve_then_the_plateau():
    """Below the melting point T - T_a = (P/g)(1 - exp(-t g/C)); the plateau lasts
    L / (P - g (T0 - T_a)); beyond it the RC curve goes on towards P/g."""
    power = 4.0
    g, c, latent = P.loss, P.capacity, P.latent
    tr = integrate(isolated(P, 1), P, [Stage(np.array([power]), 900.0)])
    early = tr.times_s < 20.0
    rc = P.ambient_C + power / g * (1 - np.exp(-tr.times_s[early] * g / c))
    np.testing.assert_allclose(tr.temperatures_C[early, 0], rc, rtol=0, atol=1e-6)
    d0 = P.melt_C - P.ambient_C
    t_melt_start = c / g * math.log(power / (power - g * d0))
    plateau = latent / (power - g * d0)
    assert tr.molten_s[0] == pytest.approx(t_melt_start + plateau, rel=1e-5)   # read off a 0.5 s grid
    on_plateau = (tr.times_s > t_melt_start + 1) & (tr.times_s < t_melt_start + plateau - 1)
    assert np.all(np.abs(tr.temperatures_C[on_plateau, 0] - P.melt_C) < 1e-9)
    assert tr.temperatures_C[-1, 0] == pytest.approx(P.ambient_C + power / g, abs=1e-3)


def test_the_calibration_settles_an_isolated_particle_where_it_says():
    t = steady_temperatures(isolated(P, 1), P, [P.calibration_W])
    assert t[0] == pytest.approx(P.calibration_C, abs=1e-12)


def test_two_nodes_in_the_steady_state_by_hand():
    g, gc, power = P.loss, 0.03, 3.0
    params = ThermalParams(conductance="constant", contact_W_per_K=gc)
    net = network_from_contacts(params, 2, [[0, 1]], [1.0])
    # node 0 heated: P = g r0 + gc (r0 - r1), 0 = g r1 + gc (r1 - r0)
    r1_over_r0 = gc / (g + gc)
    r0 = power / (g + gc * (1 - r1_over_r0))
    t = steady_temperatures(net, params, [power, 0.0])
    np.testing.assert_allclose(t - P.ambient_C, [r0, r0 * r1_over_r0], rtol=1e-12)


def _hexagon(params):
    """The ESI S1 geometry: a centre (node 0) among six, each touching it and its two ring neighbours."""
    pairs = [[0, k] for k in range(1, 7)] + [[k, k % 6 + 1] for k in range(1, 7)]
    return network_from_contacts(params, 7, pairs, np.ones(len(pairs)))


def test_seven_nodes_in_the_steady_state_by_hand():
    """By symmetry the ring is at one rise r and the ring-ring contacts carry nothing:
    centre 0 = g c + 6 G (c - r), ring node P = g r + G (r - c)."""
    gc = 0.02
    params = ThermalParams(conductance="constant", contact_W_per_K=gc)
    g, power = params.loss, 2.5
    c_over_r = 6 * gc / (g + 6 * gc)
    r = power / (g + gc * (1 - c_over_r))
    t = steady_temperatures(_hexagon(params), params, [0.0] + [power] * 6) - params.ambient_C
    np.testing.assert_allclose(t, [r * c_over_r] + [r] * 6, rtol=1e-12)


def test_every_transient_balances_its_energy():
    params = ThermalParams(conductance="constant", contact_W_per_K=0.02)
    net = _hexagon(params)
    stages = [Stage(np.r_[0.0, [4.5] * 6], 400.0), Stage(np.r_[3.0, [0.0] * 6], 300.0),
              Stage(np.zeros(7), 200.0, until_solid=(0,))]
    tr = integrate(net, params, stages)
    assert tr.heater_J == pytest.approx(6 * 4.5 * 400 + 3.0 * 300)
    assert abs(tr.balance_error) < 1e-9
    assert tr.stored_J + tr.lost_J == pytest.approx(tr.heater_J, rel=1e-9)


def test_contacts_far_faster_than_the_loss_heat_the_packing_as_one_lump():
    """conductance: constant at 50 W/K, 600 times a particle's loss (a stiff network: integrate
    takes LSODA there). Heat put into the hexagon's centre spreads within milliseconds, so the
    seven heat, melt and settle as one particle of 7 C, 7 L and loss 7 g heated at 7 P: the
    single-node closed forms of the first test. Below the melt their mean follows the RC curve
    exactly (the contacts only move heat about), and a ring particle lags the centre by no more
    than the heat it draws over its contact's conductance, P / G."""
    gc, each = 50.0, 4.0
    params = ThermalParams(conductance="constant", contact_W_per_K=gc)
    g, c, latent = params.loss, params.capacity, params.latent
    tr = integrate(_hexagon(params), params, [Stage(np.r_[7 * each, np.zeros(6)], 900.0)])
    rise = tr.temperatures_C - params.ambient_C
    d0 = params.melt_C - params.ambient_C
    t_melt_start = c / g * math.log(each / (each - g * d0))
    early = tr.times_s < 0.9 * t_melt_start
    np.testing.assert_allclose(rise[early].mean(axis=1), each / g * (1 - np.exp(-tr.times_s[early] * g / c)),
                               rtol=0, atol=1e-5)
    assert np.ptp(rise[early], axis=1).max() <= each / gc
    # the last of the seven melts when the lump has taken in its seven latent heats
    assert max(tr.molten_s) == pytest.approx(t_melt_start + latent / (each - g * d0), rel=1e-3)
    assert rise[-1].mean() == pytest.approx(each / g, abs=1e-5)
    assert abs(tr.balance_error) < 1e-9


def _brute_force_hold(k: np.ndarray, params: ThermalParams, soft: np.ndarray) -> float:
    """The LP's minimum by enumerating vertices: n of the 3n constraints (lower and upper
    bounds on each heater, and each particle's temperature limit) active at a time."""
    n = k.shape[0]
    a = np.linalg.inv(k)
    rows, rhs = [], []
    for p in range(n):
        rows.append(np.eye(n)[p]), rhs.append(0.0)
        rows.append(np.eye(n)[p]), rhs.append(params.heater_max_W)
        rows.append(a[p]), rhs.append(params.soft_rise_K if soft[p] else params.stiff_rise_K)
    rows, rhs = np.array(rows), np.array(rhs)
    best = np.inf
    for active in itertools.combinations(range(len(rows)), n):
        m = rows[list(active)]
        if abs(np.linalg.det(m)) < 1e-12:
            continue
        x = np.linalg.solve(m, rhs[list(active)])
        rise = a @ x
        ok = (np.all(x >= -1e-9) and np.all(x <= params.heater_max_W + 1e-9)
              and np.all(rise[soft] >= params.soft_rise_K - 1e-9) and np.all(rise[~soft] <= params.stiff_rise_K + 1e-9))
        if ok:
            best = min(best, float(x.sum()))
    return best


@pytest.mark.parametrize("gc", [0.0, 0.01, 0.05])
def test_hold_lp_against_vertex_enumeration(gc):
    params = ThermalParams(conductance="constant", contact_W_per_K=gc)
    net = network_from_contacts(params, 4, [[0, 1], [1, 2], [2, 3], [0, 2]], np.ones(4))
    k = net.matrix()
    for bits in itertools.product([0, 1], repeat=4):
        soft = np.array(bits, bool)
        h = hold(net, params, soft)
        brute = _brute_force_hold(k, params, soft)
        if np.isfinite(brute):
            assert h.holdable and h.power_W == pytest.approx(brute, rel=1e-7, abs=1e-9)
        else:
            assert not h.holdable and h.limiting is not None


def test_the_closed_form_is_the_lp_on_many_patterns():
    params = ThermalParams(conductance="constant", contact_W_per_K=0.2)
    net = _hexagon(params)
    soft = np.array(list(itertools.product([False, True], repeat=7)))
    g = soft.shape[0]
    m = net.pairs.shape[0]
    power, holdable = hold_many(params, 7, np.tile(net.loss, (g, 1)), np.arange(g + 1) * m, np.tile(net.pairs, (g, 1)),
                                np.tile(net.conductance, g), soft)
    for r in range(g):
        h = hold(net, params, soft[r])
        assert holdable[r] == h.holdable
        if h.holdable:
            assert power[r] == pytest.approx(h.power_W, rel=1e-7, abs=1e-9)
    # six soft around a stiff centre: it reaches 6 G r / (g + 6 G) = 0.94 r above ambient, past the limit
    ring = np.flatnonzero(~soft[:, 0] & soft[:, 1:].all(axis=1))[0]
    assert not holdable[ring] and 6 * 0.2 / (params.loss + 6 * 0.2) * params.soft_rise_K > params.stiff_rise_K


def test_least_rise_is_the_least_superharmonic_majorant():
    """No heater setting that keeps the soft particles at their need leaves any particle cooler."""
    params = ThermalParams(conductance="constant", contact_W_per_K=0.04)
    net = _hexagon(params)
    k = net.matrix()
    soft = np.array([0, 1, 1, 0, 1, 0, 0], bool)
    rise, heaters = least_rise(k, soft, params.soft_rise_K)
    assert np.all(heaters >= 0) and np.all(rise[soft] >= params.soft_rise_K - 1e-9)
    rng = np.random.default_rng(3)
    for _ in range(200):
        other = np.linalg.solve(k, heaters + rng.random(7) * 2.0)
        scale = np.max(params.soft_rise_K / other[soft])
        assert np.all(other * max(scale, 1.0) >= rise - 1e-9)


def test_s1_centre_melts_above_the_threshold_power():
    """granforce thermal's threshold is where the steady centre reaches T0: P* = (T0 - T_a) /
    (6 G / (g (g + 6 G)) ... ) by the hand solution above."""
    from granforce.cli.thermal import melt_thresholds

    gc = 0.02
    params = ThermalParams(conductance="constant", contact_W_per_K=gc, heater_max_W=100.0)
    g = params.loss
    c_over_r = 6 * gc / (g + 6 * gc)
    per_watt = c_over_r / (g + gc * (1 - c_over_r))
    expected = (params.melt_C - params.ambient_C) / per_watt
    got = melt_thresholds(_hexagon(params), params, list(range(1, 7)))[0]
    assert got == pytest.approx(expected, rel=1e-12)
    below = integrate(_hexagon(params), params, [Stage(np.r_[0.0, [0.97 * expected] * 6], 3600.0)])
    above = integrate(_hexagon(params), params, [Stage(np.r_[0.0, [1.05 * expected] * 6], 3600.0)])
    assert below.molten_s[0] is None and above.molten_s[0] is not None


def test_a_schedule_that_would_melt_a_neighbour_is_avoided():
    """A stiff centre among three particles to soften, one of them slow (it loses heat into a
    wall): heating all three at full power keeps the fast ones at full power until the slow one
    melts, and the centre passes melt - margin; the plan heats them one after another."""
    params = ThermalParams(contact_scale=70.0, heater_max_W=9.0)
    net = network_from_contacts(params, 4, [[0, 1], [0, 2], [0, 3]], [1.6, 1.6, 1.6], [3], [0.6])
    start, target = np.zeros(4, bool), np.array([False, True, True, True])
    plan = plan_switch(net, net, params, start, target)
    assert plan.feasible and plan.tried > 1 and len(plan.schedule.groups) == 3
    assert plan.peak_stiff_C[1] <= params.melt_C - params.margin_C
    from granforce.thermal.schedule import Schedule, simulate_switch

    fast = simulate_switch(net, net, params, start, target, Schedule(((1, 2, 3),), 9.0), plan.hold_start,
                           plan.hold_target)
    assert fast.temperatures_C[:, 0].max() > params.melt_C - params.margin_C
    assert abs(plan.transient.balance_error) < 1e-9


def test_fit_recovers_known_constants_from_noisy_logs():
    truth = ThermalParams(loss_W_per_K=0.07, heat_capacity_J_per_K=1.2, latent_J=55.0)
    t = np.arange(0.0, 1200.0, 5.0)
    rng = np.random.default_rng(7)
    logs = []
    for power in (3.6, 4.2):
        heaters = np.where(t < 700, power, 0.0)[:, None]
        clean = ThermalLog("synthetic", t, np.array([0]), np.full((t.size, 1), truth.ambient_C), heaters)
        temps = predict(isolated(truth, 1), truth, clean) + 0.1 * rng.standard_normal((t.size, 1))
        logs.append(ThermalLog(f"log {power}", t, np.array([0]), temps, heaters))
    fit = fit_logs(logs, [isolated(P, 1)] * 2, P)
    for key, value in (("loss_W_per_K", 0.07), ("heat_capacity_J_per_K", 1.2), ("latent_J", 55.0)):
        assert abs(fit.values[key] - value) < 4 * fit.errors[key] + 1e-12, key
        assert fit.errors[key] < 0.02 * value
    assert fit.rms_C == pytest.approx(0.1, rel=0.15)


def test_a_fit_steps_past_the_heater_check_and_recovers_the_logs_constants(tmp_path, capsys):
    """A log of C* with contacts of 0.01 W/K, fitted from contacts of 0.2 W/K: least squares' first
    step tries a loss of 0.9 W/K, far past the 5 W / 42 K = 0.119 W/K that the heater check allows
    (that step once died in ThermalParams), and the fit comes back to the log's constants: the
    defaults, and contact_scale 0.05 on the 0.2 W/K it started from. The heat capacity is held to
    0.3%, not to its sigma: least squares stops within about 0.1% of its optimum on the kink of
    the melting plateau, where the finite-difference Jacobian can report a sigma ten times too
    small (with this draw of the noise: 0.08% off, reported as 30 sigma)."""
    from conftest import run_cli
    from granforce.thermal.logs import read_log, write_log

    logged, start = tmp_path / "logged.yaml", tmp_path / "start.yaml"
    logged.write_text("thermal: {conductance: constant, contact_W_per_K: 0.01}\n")
    start.write_text("thermal: {conductance: constant, contact_W_per_K: 0.2}\n")
    clean, noisy = tmp_path / "clean.csv", tmp_path / "noisy.csv"
    assert run_cli(["thermal", str(logged), "--genome", "C*", "--heat", "7,8,11,13,16,17", "--power", "5",
                    "--seconds", "600", "--log", str(clean), "--json"]) == 0
    log = read_log(clean, 23)
    temps = log.temperatures_C + 0.1 * np.random.default_rng(4).standard_normal(log.temperatures_C.shape)
    write_log(noisy, ThermalLog(log.source, log.times_s, log.logged, temps, log.powers_W))
    capsys.readouterr()
    assert run_cli(["fit-thermal", str(noisy), "--config", str(start), "--genome", "C*", "--json"]) == 0
    fit = json.loads(capsys.readouterr().out)
    for key, value in (("loss_W_per_K", P.loss), ("heat_capacity_J_per_K", P.capacity), ("latent_J", P.latent),
                       ("contact_scale", 0.05)):
        got = fit["fitted"][key]
        assert got["value"] == pytest.approx(value, rel=3e-3), key
        if key != "heat_capacity_J_per_K":
            assert abs(got["value"] - value) < 4 * got["error"], key
        assert got["error"] < 0.01 * value
    assert fit["rms_C"] == pytest.approx(0.1, rel=0.05)


def test_fitted_constants_the_heaters_cannot_hold_are_said_in_one_line(tmp_path, capsys):
    """Logs of a particle that loses 0.15 W/K fit to it; at the default heater_max_W of 5 W no soft
    particle could be held with that loss (6.3 W), so fit-thermal says so and exits 2."""
    from conftest import run_cli
    from granforce.thermal.logs import write_log

    truth = ThermalParams(loss_W_per_K=0.15, heater_max_W=10.0)
    t = np.arange(0.0, 900.0, 5.0)
    heaters = np.where(t < 600, 8.0, 0.0)[:, None]
    clean = ThermalLog("synthetic", t, np.array([0]), np.full((t.size, 1), truth.ambient_C), heaters)
    log = tmp_path / "lossy.csv"
    write_log(log, ThermalLog(str(log), t, np.array([0]), predict(isolated(truth, 1), truth, clean), heaters))
    assert run_cli(["fit-thermal", str(log), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == ("granforce: error: the fitted constants (loss_W_per_K 0.15, heat_capacity_J_per_K "
                            "0.9779, latent_J 67.13) are not usable: heater_max_W 5 is below the 6.3 W that any soft "
                            "particle needs (loss 0.15 W/K x 42 K): no pattern with a soft particle could be held\n")


@pytest.mark.parametrize("section, message", [
    ("{heat_capacity_J_per_K: -1}", "key 'thermal.heat_capacity_J_per_K': expected a number > 0.0, got -1"),
    ("{margin_C: 40}", "key 'thermal': margin_C 40 must be below melt_C - ambient_C = 40 (a stiff particle at "
                       "ambient would count as melting)"),
    ("{heater_max_W: 1.0}", "key 'thermal': heater_max_W 1 is below the 3.42 W that any soft particle needs (loss "
                            "0.0814 W/K x 42 K): no pattern with a soft particle could be held"),
    ("{conductance: constant}", "key 'thermal': conductance: constant needs contact_W_per_K"),
])
def test_bad_constants_are_refused_in_one_line(tmp_path, section, message):
    from granforce.cli.app import main

    cfg = tmp_path / "bad.yaml"
    cfg.write_text(f"thermal: {section}\n")
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "granforce", "thermal", str(cfg), "--genome", "C*"], capture_output=True,
                       text=True)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr == f"granforce: error: {cfg}: {message}\n"
    del main


def test_thermal_command_holds_c_star_and_runs_s1(tmp_path, capsys):
    from granforce.cli.app import main

    cfg = "configs/feasibility.yaml"
    with pytest.raises(SystemExit) as exc:
        main(["thermal", cfg, "--genome", "C*", "--json"])
    assert exc.value.code == 0
    p = json.loads(capsys.readouterr().out)
    soft = [c == "0" for c in "00100011001010100110001"]
    assert p["holdable"] and len(p["heaters_W"]) == 23
    # the power is what the soft particles lose to the surroundings and the walls at their
    # temperatures (the contacts only move heat about)
    temps = np.array(p["temperatures_C"])
    assert all(t >= 64 - 1e-7 for t, s in zip(temps, soft) if s)
    assert all(t <= 60 for t, s in zip(temps, soft) if not s)
    assert p["power_W"] == pytest.approx(sum(p["heaters_W"]), rel=1e-12)
    assert P.hold_need_W * sum(soft) <= p["power_W"] <= P.calibration_W * sum(soft)
    log, png = tmp_path / "s1.csv", tmp_path / "s1.png"
    with pytest.raises(SystemExit) as exc:
        main(["thermal", cfg, "--genome", "1" * 23, "--heat", "7,8,11,13,16,17", "--power", "3.5", "--seconds", "600",
              "--json", "--log", str(log), "--plot", str(png)])
    assert exc.value.code == 0
    s1 = json.loads(capsys.readouterr().out)
    assert abs(s1["heater_J"] - 6 * 3.5 * 600) < 1e-9
    assert abs(s1["heater_J"] - s1["stored_J"] - s1["lost_J"]) < 1e-9 * s1["heater_J"]
    assert s1["first_to_melt"]["particle"] == 12 and png.stat().st_size > 10_000
    # the log it wrote is fit-thermal's input, and gives back the constants it was made with
    with pytest.raises(SystemExit) as exc:
        main(["fit-thermal", str(log), "--config", cfg, "--genome", "1" * 23, "--fit", "loss_W_per_K,latent_J",
              "--json"])
    assert exc.value.code == 0
    f = json.loads(capsys.readouterr().out)["fitted"]
    assert f["loss_W_per_K"]["value"] == pytest.approx(P.loss, rel=1e-4)
    assert f["latent_J"]["value"] == pytest.approx(P.latent, rel=1e-3)
