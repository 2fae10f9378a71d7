"""``granforce sensitivity`` on a friction scene (granforce.dem.friction.sensitivity): dO/dk_p of
the ramp's last state through its sticking tangent, against numbers from outside the adjoint:

* central differences of the last state's objective, each side re-solved as the ramp's last load
  step, one quasi-static increment (qs_ramp.qs_step) from the state before with its springs
  carried: the same history, the moduli moved in the last step;
* at mu = 0 the frictionless adjoint of the same pattern at the same load
  (granforce.dem.static.adjoint);
* a state with sliding contacts, and a slope objective, refused in one line (exit 2).

Along a loading ramp the paper's scene always has contacts at the Coulomb limit (C* at
mu = 0.3: 22-26 of them at each step of 0.005-0.02); a ramp that ends on a small unloading step
sticks everywhere on C* (not on Random 1 or 2: 2-6 contacts still slide), and softer
tangential springs (kt_ratio 0.1, 0.02) leave fewer at the limit, so the derivative's scenes
are those.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

import granforce
from granforce.dem.friction.qs_ramp import qs_step
from granforce.dem.friction.ramp import bottom_forces, frictional_ramp
from granforce.dem.friction.sensitivity import frictional_sensitivity, last_increment, ramp_states
from granforce.dem.laws.friction import Friction
from granforce.dem.scene import paper_scene
from granforce.dem.status import CONVERGED
from granforce.design.objectives import paper_objectives

RANDOM1 = "10101110100011111101111"    # Fig. 4's Random 1: no mirror symmetry
CSTAR = "00100011001010100110001"
UNLOAD = [0.005, 0.01, 0.015, 0.02, 0.0195]   # up, then a small step down: every contact sticks
SPECS = {s.name: s for s in paper_objectives()}


def _k(scene, genome):
    return scene.stiffness(np.frombuffer(genome.encode(), np.uint8) - 48).astype(float)


def _resolved_objective(scene, k, friction, start, load, z_guess, spec):
    """The objective of the last step re-solved with moduli k: Newton on one increment from
    ``start`` (the state before, springs carried) to ``load``, to 1e-13 F_i."""
    n = scene.n
    z0 = np.zeros(3 * n + 1)
    z0[0:3 * n:3], z0[1:3 * n:3], z0[3 * n] = start.q[0:2 * n:2], start.q[1:2 * n:2], start.q[2 * n]
    f_in = load - float(scene.points[:, 1].sum())
    status, _, _, sliding, z, _, _ = qs_step(scene, k, friction, start, load, 1e-13 * f_in, 1, guess=z_guess - z0)
    assert status == CONVERGED and sliding == 0
    q = np.r_[np.column_stack([z[0:3 * n:3], z[1:3 * n:3]]).ravel(), z[3 * n]]
    forces = bottom_forces(scene, k, q, f_in)[list(spec.particles)]
    return float(np.prod(forces) ** (1.0 / forces.size))


RANDOM2 = "11001010011110111110111"
LOADING = [0.005, 0.01, 0.015, 0.02]


@pytest.mark.parametrize("genome,name,solver,kt_ratio,loads", [
    (RANDOM1, "O1", "quasistatic", 0.1, UNLOAD), (CSTAR, "O0", "quasistatic", 1.0, UNLOAD),
    (CSTAR, "O1", "md", 1.0, UNLOAD),
    # soft tangential springs: a loading ramp whose last state sticks
    (RANDOM2, "O0", "quasistatic", 0.02, LOADING)])
def test_the_adjoint_is_the_central_differences_of_the_re_solved_last_step(genome, name, solver, kt_ratio, loads):
    scene = paper_scene(loads[0])
    friction = Friction(0.3, 0.3, kt_ratio=kt_ratio)
    spec = SPECS[name]
    s = frictional_sensitivity(scene, genome, friction, loads, spec, ramp_steps=200, tol=1e-9, solver=solver)
    assert s.reason == "" and s.sliding == 0 and not s.reasons
    assert s.ramp.converged.all() and s.ramp.sliding[-1] == 0
    # the state differentiated is the ramp's last one, re-solved tighter as one increment (md's
    # step differs from one increment's by its path: measured 7e-8 D)
    assert s.shift < (1e-9 if solver == "quasistatic" else 1e-6)
    k = _k(scene, genome)
    end = ramp_states(scene, k, friction, s.ramp, 200, 1e-9, solver=solver)   # the ramp's springs, replayed
    inc = last_increment(scene, k, friction, end, loads[-1])
    base = _resolved_objective(scene, k, friction, end.start, loads[-1], inc.z, spec)
    assert abs(base - s.value) < 1e-12
    fd = np.empty(scene.n)
    for p in range(scene.n):
        h = 1e-4 * k[p]
        up, down = k.copy(), k.copy()
        up[p] += h
        down[p] -= h
        fd[p] = (_resolved_objective(scene, up, friction, end.start, loads[-1], inc.z, spec)
                 - _resolved_objective(scene, down, friction, end.start, loads[-1], inc.z, spec)) / (2 * h)
    scale = np.abs(fd).max()
    print(genome, name, solver, "adjoint - central differences:", np.abs(s.dk - fd).max() / scale, "of the largest")
    assert np.abs(s.dk - fd).max() < 1e-5 * scale, np.abs(s.dk - fd).max() / scale
    big = np.abs(fd) > 0.1 * scale
    np.testing.assert_allclose(s.dk[big], fd[big], rtol=1e-5)
    if genome == CSTAR:   # a mirror-symmetric pattern's derivatives are mirror-symmetric
        from granforce.genome import mirror_permutation

        np.testing.assert_allclose(s.dk, s.dk[mirror_permutation(tuple(scene.rows))], atol=1e-9)


@pytest.mark.parametrize("solver", ["quasistatic", "md"])
def test_at_mu_0_it_is_the_frictionless_adjoint(solver):
    from granforce.dem.static.adjoint import sensitivity

    loads = [0.005, 0.01, 0.015, 0.02]
    spec = SPECS["O1"]
    s = frictional_sensitivity(paper_scene(0.005), RANDOM1, Friction(0.0, 0.0), loads, spec, ramp_steps=200,
                               tol=1e-10, solver=solver)
    assert s.reason == "" and s.sliding == 0
    scene = paper_scene(0.02)
    res = granforce.solve(scene, [RANDOM1], granforce.SolverSettings(tol=1e-12))
    ref = sensitivity(scene, _k(scene, RANDOM1), res.q[0], spec)
    assert abs(s.value - ref.value) < 1e-10
    # measured 4e-10 of the largest
    assert np.abs(s.dk - ref.dk).max() < 1e-7 * np.abs(ref.dk).max()


def test_ramp_replay_is_the_ramp():
    # the springs come from a replay of the ramp; every step's state is checked against the
    # ramp's to the bit inside ramp_states, so this runs it where md takes the steps
    scene = paper_scene(0.005)
    friction = Friction(0.3, 0.3)
    ramp = frictional_ramp(scene, CSTAR, friction, UNLOAD, 200, 1e-9)
    end = ramp_states(scene, _k(scene, CSTAR), friction, ramp, 200, 1e-9)
    np.testing.assert_array_equal(end.last.q, ramp.q[-1])
    np.testing.assert_array_equal(end.start.q, ramp.q[-2])


def _config(tmp_path, body: str) -> str:
    path = tmp_path / "case.yaml"
    path.write_text(body)
    return str(path)


RAMP = "  ramp_steps: 200\n  ramp_solver: quasistatic\n  friction: {mu: 0.3}\nsolver: {method: md, tol: 1.0e-9}\n"


def test_the_command_gives_the_derivative_of_a_sticking_last_state(tmp_path, capsys):
    from tests.conftest import run_cli

    cfg = _config(tmp_path, "scene:\n  load: {start: 0.02, stop: 0.0195, count: 2}\n" + RAMP)
    assert run_cli(["sensitivity", cfg, "--genome", "C*", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["sliding"] == 0 and payload["ramp_solver"] == "quasistatic" and payload["reason"] == ""
    assert payload["objective"] == "O0" and payload["load"] == 0.0195 and payload["steps"] == 2
    s = frictional_sensitivity(paper_scene(0.02), CSTAR, Friction(0.3, 0.3), [0.02, 0.0195], SPECS["O0"],
                               ramp_steps=200, tol=1e-9)
    assert payload["value"] == s.value
    np.testing.assert_array_equal(payload["dk"], s.dk)
    assert set(payload) >= {"genome", "objective", "value", "dk", "reasons", "reason", "near_opening", "k"}


def test_a_last_state_with_sliding_contacts_is_refused_in_one_line(tmp_path, capsys):
    from tests.conftest import run_cli

    cfg = _config(tmp_path, "scene:\n  load: {start: 0.005, stop: 0.02, count: 4}\n" + RAMP)
    assert run_cli(["sensitivity", cfg, "--genome", "C*", "--json"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("granforce: error: genome 00100011001010100110001: 26 contacts slide at the last "
                               "state (F_i = 0.02)")
    assert "not defined there (one-sided)" in lines[0]


def test_a_slope_objective_is_refused_in_one_line(tmp_path, capsys):
    from tests.conftest import run_cli

    cfg = _config(tmp_path, "scene:\n  load: {start: 0.01, stop: 0.03, count: 3}\n" + RAMP
                  + "objectives:\n  - {name: S, kind: slope, particles: [2], loads: [0.01, 0.03]}\n")
    assert run_cli(["sensitivity", cfg, "--genome", "C*", "--json"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1
    assert "objective S is a slope of the ramp's forces" in err


def test_a_load_case_s_derivative_is_the_central_differences_of_its_re_solved_last_step(tmp_path, capsys):
    """A load case (Random 2 pressed on 21 at (0.0005, -0.002), from 0.005 to 0.02 in 4 steps,
    soft tangential springs: its last state sticks): dO/dk_p of the case's last state against
    central differences of the last step re-solved from the state before under the case's end
    loads; and `sensitivity` of a config with that case gives the same numbers, to the bit."""
    from granforce.dem.friction.ramp import case_path, frictional_ramp_state
    from tests.conftest import run_cli

    scene = paper_scene(0.005)
    friction = Friction(0.3, 0.3, kt_ratio=0.02)
    spec = SPECS["O0"]
    end_scene = scene.with_loads(0.02, {20: (0.0005, -0.002)})
    loads, points = case_path(0.005, 0.02, 4, end_scene.points)
    s = frictional_sensitivity(scene, RANDOM2, friction, loads, spec, ramp_steps=200, tol=1e-9, points=points)
    assert s.reason == "" and s.sliding == 0 and s.shift < 1e-9
    k = _k(scene, RANDOM2)
    before = frictional_ramp_state(scene, RANDOM2, friction, loads[:-1], 200, 1e-9, solver="quasistatic",
                                   points=points[:-1])[1]
    n = scene.n
    z = np.zeros(3 * n + 1)
    z[0:3 * n:3], z[1:3 * n:3], z[3 * n] = s.q[0:2 * n:2], s.q[1:2 * n:2], s.q[2 * n]
    assert abs(_resolved_objective(end_scene, k, friction, before, 0.02, z, spec) - s.value) < 1e-12
    fd = np.empty(n)
    for p in range(n):
        h = 1e-4 * k[p]
        up, down = k.copy(), k.copy()
        up[p] += h
        down[p] -= h
        fd[p] = (_resolved_objective(end_scene, up, friction, before, 0.02, z, spec)
                 - _resolved_objective(end_scene, down, friction, before, 0.02, z, spec)) / (2 * h)
    scale = np.abs(fd).max()
    assert np.abs(s.dk - fd).max() < 1e-5 * scale, np.abs(s.dk - fd).max() / scale
    cfg = tmp_path / "case.yaml"
    cfg.write_text("scene:\n  load: {start: 0.005, stop: 0.02, count: 4}\n  ramp_steps: 200\n"
                   "  ramp_solver: quasistatic\n  friction: {mu: 0.3, kt_ratio: 0.02}\nsolver: {tol: 1.0e-9}\n"
                   "load_cases:\n  - {name: free}\n  - {name: press, points: {21: [0.0005, -0.002]}}\n"
                   "objectives: [{name: F, kind: force, particles: [3], case: press}]\n")   # O0's particle
    capsys.readouterr()
    assert run_cli(["sensitivity", str(cfg), "--genome", RANDOM2, "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["case"] == "press" and payload["load"] == 0.02 and payload["reason"] == ""
    assert payload["value"] == s.value
    np.testing.assert_array_equal(payload["dk"], s.dk)
