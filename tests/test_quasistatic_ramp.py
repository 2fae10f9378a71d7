"""The quasi-static frictional ramp (``scene.ramp_solver: quasistatic``; granforce.dem.friction.qs_ramp,
qs_newton, qs_kernel) against md's ramp, the reference, and against the frictionless static
solves at mu = 0.

md's ramp here is configs/friction_ramp.yaml's protocol: 0.005 to 0.2 in 40 steps, each raised
over 1,000 md steps and relaxed to 1e-8 F_i. The issue's criteria (those the LAMMPS comparison
holds, tests/test_friction_lammps.py): every step's F_o,p / F_i within 0.01, the slope of F_o,3
over 0.08-0.2 within 0.01, the same steps rearranged.

Measured (2026-12-23, docs/solver.md "Friction"): the two agree to at most 1.9e-3 F_i at any
step, largest mostly at the second step (0.005 to 0.01, the load doubled), and the slopes to
7e-4, the same steps rearranged, with one exception: C* at mu = 0.1. There md breaks C*'s
mirror symmetry from about 0.165 by round-off and rearranges at 0.195 (LAMMPS too, at 0.195);
the static increment keeps the symmetric state and does not rearrange. The test pins that disagreement rather than hiding it.

Most of the remaining gap is md's own ramp rate: md's ramp at 10,000 steps a load step differs
from md's at 1,000 by as much (up to 1.8e-3 F_i), and on Random 1 and 2 it comes to within
2.4e-4 of the quasi-static ramp (the slow test below). Where contacts sit at the Coulomb limit a
frictional equilibrium is not unique, and the increment can pick a neighbour of md's (C* at
mu = 0.3: 1.4e-3 at 0.045, and 1.0e-3 from the slower md).
"""
from __future__ import annotations

import functools

import numpy as np
import pytest

import granforce
from granforce.dem.laws.friction import Friction
from granforce.dem.scene import paper_scene
from granforce.dem.friction.ramp import frictional_ramp

LOADS = np.round(np.arange(1, 41) * 0.005, 10)   # configs/friction_ramp.yaml
RAMP_STEPS = 1000
TOL = 1e-8
FIG4 = {"C*": "00100011001010100110001", "Random 1": "10101110100011111101111",
        "Random 2": "11001010011110111110111"}   # ../shared/reference/experiments/fig4_configs.csv
FORCE_TOL = 0.01        # the criterion against LAMMPS
SLOPE_TOL = 0.01
TIGHT = 3e-3            # what it holds here (measured 1.9e-3)


@functools.lru_cache(maxsize=None)
def _ramps(genome: str, mu: float, ramp_steps: int = RAMP_STEPS):
    scene = paper_scene(float(LOADS[0]))
    friction = Friction(mu=mu, mu_wall=mu)
    md = frictional_ramp(scene, genome, friction, LOADS, ramp_steps, TOL)
    qs = frictional_ramp(scene, genome, friction, LOADS, RAMP_STEPS, TOL, solver="quasistatic")
    return md, qs


@pytest.mark.parametrize("mu", [0.1, 0.3, 0.5])
@pytest.mark.parametrize("name", list(FIG4))
def test_the_quasi_static_ramp_is_mds_ramp(name, mu):
    md, qs = _ramps(FIG4[name], mu)
    assert md.converged.all() and qs.converged.all()
    assert qs.quasistatic is not None and md.quasistatic is None
    # the increment gives nearly every step (the first is md's switch-on; a fallback is md's)
    assert not qs.quasistatic[0] and qs.quasistatic[1:].sum() >= len(LOADS) - 3
    gap = np.abs(qs.forces - md.forces).max(axis=1)
    if name == "C*" and mu == 0.1:
        # the one disagreement (module docstring): md leaves the symmetric path by round-off and
        # rearranges at 0.195; the increment stays on it
        before = LOADS <= 0.16 + 1e-12
        assert gap[before].max() < TIGHT
        assert md.first_rearranged == pytest.approx(0.195) and qs.first_rearranged is None
        f = qs.forces
        np.testing.assert_allclose(f, f[:, ::-1], atol=1e-9)
        return
    assert gap.max() < FORCE_TOL
    assert gap.max() < TIGHT
    assert abs(qs.slope(2, 0.08, 0.2) - md.slope(2, 0.08, 0.2)) < SLOPE_TOL
    assert abs(qs.slope(2, 0.08, 0.2) - md.slope(2, 0.08, 0.2)) < 1e-3
    np.testing.assert_array_equal(qs.rearranged, md.rearranged)
    # Random 2 at mu = 0.1 rearranges at 0.195 under md (and LAMMPS); so does the increment
    if name == "Random 2" and mu == 0.1:
        assert qs.first_rearranged == pytest.approx(0.195)
    # the top wall's height, in D (measured: at most 2.2e-3 D, Random 2 at mu = 0.1 near its
    # rearrangement; 4.5e-4 D elsewhere)
    np.testing.assert_allclose(qs.top, md.top, rtol=0, atol=3e-3)


@pytest.mark.slow
@pytest.mark.parametrize("mu", [0.1, 0.3])
@pytest.mark.parametrize("name", ["Random 1", "Random 2"])
def test_the_quasi_static_ramp_is_closer_to_a_slower_md_ramp(name, mu):
    """md's ramp at 10,000 steps a load step is closer to the quasi-static ramp than md's at
    1,000 is (measured, off any rearranged step: 0.9-2.4e-4 against 0.35-1.9e-3): the gap at
    1,000 steps is md's own ramp rate, which a slower ramp shrinks."""
    md, qs = _ramps(FIG4[name], mu)
    slow, _ = _ramps(FIG4[name], mu, 10 * RAMP_STEPS)
    assert slow.converged.all()
    ok = ~(md.rearranged | slow.rearranged | qs.rearranged)
    to_slow = np.abs(qs.forces - slow.forces)[ok].max()
    assert to_slow < 3e-4
    assert to_slow < np.abs(qs.forces - md.forces)[ok].max()


@pytest.mark.parametrize("name", list(FIG4))
def test_without_friction_the_quasi_static_ramp_is_the_static_sweep(name):
    from granforce.design.evaluate import sweep_load

    loads = LOADS[:12]   # up to 0.06, below every packing's frictionless rearrangement (C* 0.065-0.08)
    scene = paper_scene(float(loads[0]))
    qs = frictional_ramp(scene, FIG4[name], Friction(0.0, 0.0), loads, RAMP_STEPS, 1e-11, solver="quasistatic")
    sweep = sweep_load(scene, FIG4[name], loads, granforce.SolverSettings(tol=1e-11))
    assert qs.converged.all() and sweep.converged.all() and not qs.rearranged.any()
    assert qs.quasistatic[1:].all()
    np.testing.assert_allclose(qs.forces, sweep.forces, rtol=0, atol=1e-8)
    assert (qs.sliding == 0).all()


def test_a_step_the_increment_does_not_take_is_mds(monkeypatch):
    """With no increment tried, every step falls back to md: the ramp is md's, bit for bit,
    and every step says so; a step md does not converge carries its flag and residual."""
    import granforce.dem.friction.ramp as ramp_module

    loads = LOADS[:4]
    scene = paper_scene(float(loads[0]))
    friction = Friction(0.3, 0.3)
    md = frictional_ramp(scene, FIG4["Random 1"], friction, loads, 200, TOL)
    monkeypatch.setattr(ramp_module, "QS_TRIES", ())
    monkeypatch.setattr(ramp_module, "QS_SWITCH_ON_TOL", 0.0)
    qs = frictional_ramp(scene, FIG4["Random 1"], friction, loads, 200, TOL, solver="quasistatic")
    assert not qs.quasistatic.any()
    np.testing.assert_array_equal(qs.forces, md.forces)
    np.testing.assert_array_equal(qs.steps, md.steps)
    short = frictional_ramp(scene, FIG4["Random 1"], friction, loads, 200, TOL, max_steps=50, solver="quasistatic")
    assert not short.converged[0] and np.isnan(short.forces).all()
    assert short.residual[0] > TOL and short.reason(0) == "iteration cap reached before the force tolerance"


def test_an_unknown_ramp_solver_is_refused():
    with pytest.raises(ValueError, match="ramp solver 'fast': choose one of md, quasistatic"):
        frictional_ramp(paper_scene(), FIG4["C*"], Friction(), [0.01], solver="fast")


@pytest.mark.parametrize("body,message", [
    ("scene:\n  load: {start: 0.005, stop: 0.02, count: 4}\n  friction: {mu: 0.3}\n  ramp_solver: fast\n",
     "key 'scene.ramp_solver': expected one of md or quasistatic, got 'fast'"),
    ("scene:\n  ramp_solver: quasistatic\n",
     "key 'scene': ramp_solver picks the frictional ramp's solver; it needs scene.friction"),
    ("scene:\n  friction: {mu: 0.3}\n  ramp_solver: 1\n",
     "key 'scene.ramp_solver': expected one of md or quasistatic, got 1"),
])
def test_bad_ramp_solver_gives_one_line(tmp_path, capsys, body, message):
    from tests.conftest import run_cli

    cfg = tmp_path / "c.yaml"
    cfg.write_text(body)
    assert run_cli(["simulate", str(cfg), "--genome", "C*", "--out", str(tmp_path / "x.h5")]) == 2
    assert capsys.readouterr().err.strip() == f"granforce: error: {cfg}: {message}"
    assert not (tmp_path / "x.h5").exists()


def test_simulate_runs_the_quasi_static_ramp(tmp_path, capsys):
    import json

    from tests.conftest import run_cli

    cfg = tmp_path / "c.yaml"
    cfg.write_text("scene:\n  load: {start: 0.005, stop: 0.02, count: 4}\n  ramp_solver: quasistatic\n"
                   "  friction: {mu: 0.3}\nsolver: {tol: 1.0e-8}\n")
    assert run_cli(["simulate", str(cfg), "--genome", FIG4["Random 1"], "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["ramp_solver"] == "quasistatic" and payload["n_converged"] == 4
    assert payload["quasistatic"] == [False, True, True, True]
    md, _ = _ramps(FIG4["Random 1"], 0.3)
    np.testing.assert_allclose(np.array(payload["forces"]), md.forces[:4], rtol=0, atol=TIGHT)
