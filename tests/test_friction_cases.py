"""A friction scene's load cases (issue 32, item 2): each case a ramp from the sweep's start to its
own top load, its presses raised in proportion to the top load's rise (docs/solver.md, "Friction";
granforce.dem.friction.ramp.case_path).

What the numbers are held against, each from outside the case code:
* a case without presses at the sweep's stop is the plain ramp (the protocol as it was), to the bit;
* at mu = mu_wall = 0 a frictional state has no history, so a case's last state is the
  frictionless static solve (granforce.dem.solve.solve on case_scenes of the same config without
  friction) of that case, and each step the static solve at that step's loads;
* with mu_wall = 0 the side walls carry no vertical force, so the floor's forces add up to the
  top load plus the presses' downward parts (F_i), at every step, to the relaxation's tolerance;
* a mirror-symmetric pattern pressed on p and on p's mirror image gives mirrored floor forces.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from granforce.config import case_scenes, load_config, parse_config, scene_from_config
from granforce.dem.friction.ramp import case_path, frictional_ramp
from granforce.dem.solve import solve
from granforce.genome import mirror_permutation
from tests.conftest import run_cli

C_STAR = "00100011001010100110001"     # mirror-symmetric; ../shared/reference/experiments/fig4_configs.csv
RANDOM_1 = "10101110100011111101111"
TOL = 1e-8
SCENE = ("scene:\n  load: {start: 0.005, stop: 0.06, count: 12}\n  ramp_steps: 500\n"
         "  friction: FRICTION\n  ramp_solver: SOLVER\nsolver: {method: md, tol: 1.0e-8}\n")


def _config(tmp_path, friction="{mu: 0.3}", solver="md", cases="", name="c.yaml"):
    path = tmp_path / name
    path.write_text(SCENE.replace("FRICTION", friction).replace("SOLVER", solver) + cases)
    return path


def _simulate(capsys, path, genome) -> dict:
    assert run_cli(["simulate", str(path), "--genome", genome, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("genome,solver", [(C_STAR, "md"), (RANDOM_1, "md"), (RANDOM_1, "quasistatic")])
def test_a_case_without_presses_at_the_stop_is_the_plain_ramp(tmp_path, capsys, genome, solver):
    plain = _simulate(capsys, _config(tmp_path, solver=solver), genome)
    cases = _simulate(capsys, _config(tmp_path, solver=solver, name="cases.yaml",
                                      cases="load_cases:\n  - {name: same}\n  - {name: topped, top: 0.06}\n"), genome)
    assert list(cases["cases"]) == ["same", "topped"]
    for name in ("same", "topped"):
        case = cases["cases"][name]
        for key in ("loads", "forces", "converged", "residual", "rearranged", "first_rearranged", "top", "sliding",
                    "md_steps", "n_converged", *(("quasistatic",) if solver == "quasistatic" else ())):
            assert case[key] == plain[key], key      # the same floats, to the bit
        assert case["f_in"] == plain["loads"] and case["points"] == {} and case["top_load"] == 0.06
    # and through the API: every state's bits
    cfg, _ = load_config(_config(tmp_path, solver=solver))
    scene, loads = scene_from_config(cfg), cfg.scene.loads()
    ramp = frictional_ramp(scene, genome, cfg.scene.friction.law(), loads, 500, TOL, solver=solver)
    path_loads, points = case_path(loads[0], loads[-1], len(loads), np.zeros((scene.n, 2)))
    case = frictional_ramp(scene, genome, cfg.scene.friction.law(), path_loads, 500, TOL, solver=solver,
                           points=points)
    assert np.array_equal(path_loads, loads)
    assert np.array_equal(case.q, ramp.q) and np.array_equal(case.buckled, ramp.buckled)


@pytest.mark.parametrize("solver", ["md", "quasistatic"])
def test_without_friction_a_case_ends_at_the_static_solve_of_its_loads(tmp_path, solver):
    """mu = mu_wall = 0: no history, so the ramp's every state is the frictionless static state of
    that step's loads; at the end, the case's own (top 0.04, 0.01 down and 0.002 across on 21,
    the top row's middle: C* does not rearrange, and the static solve's state is the one state)."""
    cases = "load_cases:\n  - {name: press, top: 0.04, points: {21: [0.002, -0.01]}}\n"
    cfg, _ = load_config(_config(tmp_path, friction="{mu: 0.0, mu_wall: 0.0}", solver=solver, cases=cases))
    scene, loads = scene_from_config(cfg), cfg.scene.loads()
    pressed = scene.with_loads(0.04, {20: (0.002, -0.01)}).points
    path_loads, points = case_path(loads[0], 0.04, len(loads), pressed)
    ramp = frictional_ramp(scene, C_STAR, cfg.scene.friction.law(), path_loads, 500, TOL, solver=solver,
                           points=points)
    assert ramp.converged.all() and not ramp.rearranged.any()
    # the frictionless config with the same case, solved by the default static solver
    static_cfg = parse_config("scene: {load: 0.005}\n" + cases)
    static = solve(case_scenes(static_cfg)[0], C_STAR)
    assert not static.multistable[0]
    assert static.f_in == pytest.approx(0.05, abs=1e-15) and ramp.f_in[-1] == pytest.approx(0.05, abs=1e-15)
    np.testing.assert_allclose(ramp.forces[-1], static.forces[0], rtol=0, atol=1e-6)
    # every step on the way: the static solve at (the step's top load, its share of the press)
    for s in (1, 5, 8):
        mid = solve(scene.with_loads(path_loads[s], points[s]), C_STAR)
        np.testing.assert_allclose(ramp.forces[s], mid.forces[0], rtol=0, atol=1e-6)


@pytest.mark.parametrize("solver", ["md", "quasistatic"])
def test_the_floor_carries_the_top_load_and_the_presses_at_every_step(tmp_path, capsys, solver):
    """mu = 0.3 between disks, mu_wall = 0: sum of F_o,p / F_i is 1 at every step, F_i = the
    step's top load plus its share of the presses' downward parts (computed here by hand)."""
    top, fy, fy2 = 0.05, -0.012, 0.003            # a press down on 20 and a pull up on 18
    cases = f"load_cases:\n  - {{name: press, top: {top}, points: {{20: [0.001, {fy}], 18: [0.0, {fy2}]}}}}\n"
    payload = _simulate(capsys, _config(tmp_path, friction="{mu: 0.3, mu_wall: 0.0}", solver=solver, cases=cases),
                        RANDOM_1)
    case = payload["cases"]["press"]
    assert case["n_converged"] == 12 and case["top_load"] == top
    assert case["points"] == {"18": [0.0, fy2], "20": [0.001, fy]}
    loads = np.linspace(0.005, top, 12)
    share = (loads - 0.005) / (top - 0.005)
    np.testing.assert_allclose(case["loads"], loads, rtol=0, atol=1e-15)
    np.testing.assert_allclose(case["f_in"], loads - share * (fy + fy2), rtol=0, atol=1e-15)
    total = np.array(case["forces"]).sum(axis=1)
    # each of the 23 disks' and the top wall's vertical residual is below TOL F_i
    np.testing.assert_allclose(total, 1.0, rtol=0, atol=24 * TOL)


def test_mirrored_presses_give_mirrored_floor_forces(tmp_path, capsys):
    """C* is mirror-symmetric: pressed on 20 (down, and to the right) it gives the floor forces
    of the press on 22 (down, and to the left) read right to left, at every step."""
    mirror = mirror_permutation((5, 4, 5, 4, 5))
    assert mirror[19] == 21
    cases = ("load_cases:\n  - {name: left, top: 0.05, points: {20: [0.002, -0.01]}}\n"
             "  - {name: right, top: 0.05, points: {22: [-0.002, -0.01]}}\n")
    payload = _simulate(capsys, _config(tmp_path, cases=cases), C_STAR)
    left, right = (np.array(payload["cases"][name]["forces"]) for name in ("left", "right"))
    assert left.shape == (12, 5) and np.abs(left - left[:, ::-1]).max() > 1e-3   # the press breaks the symmetry
    np.testing.assert_allclose(left, right[:, ::-1], rtol=0, atol=1e-7)
    assert payload["cases"]["left"]["rearranged"] == payload["cases"]["right"]["rearranged"]


def test_mirrored_presses_on_the_instron_ramp():
    """The same up the full protocol of configs/friction_ramp.yaml (0.005 to 0.2 in 40 steps of 1,000
    md steps, mu = mu_wall = 0.3), by md and by the quasi-static ramp, which agree as on the plain
    ramp (tests/test_quasistatic_ramp.py: 3e-3; measured 1.1e-3 here)."""
    from granforce.dem.laws.friction import Friction
    from granforce.dem.scene import paper_scene

    scene, friction = paper_scene(0.005), Friction(mu=0.3, mu_wall=0.3)
    ramps = {}
    for solver in ("md", "quasistatic"):
        for side, (p, fx) in {"left": (19, 0.002), "right": (21, -0.002)}.items():
            loads, points = case_path(0.005, 0.2, 40, scene.with_loads(0.2, {p: (fx, -0.02)}).points)
            ramps[solver, side] = frictional_ramp(scene, C_STAR, friction, loads, 1000, TOL, solver=solver,
                                                  points=points)
        left, right = ramps[solver, "left"], ramps[solver, "right"]
        assert left.converged.all() and right.converged.all()
        np.testing.assert_allclose(left.forces, right.forces[:, ::-1], rtol=0, atol=1e-9)
        np.testing.assert_allclose(left.f_in, loads + 0.02 * (loads - 0.005) / 0.195, rtol=0, atol=1e-15)
    np.testing.assert_allclose(ramps["md", "left"].forces, ramps["quasistatic", "left"].forces, rtol=0, atol=3e-3)


@pytest.mark.parametrize("extra,message", [
    ("load_cases:\n  - {name: low, top: 0.004}\n",
     "key 'load_cases.0.top' (case low): 0.004 must be above the ramp's start, scene.load.start = 0.005: a case is "
     "a ramp from there to its top"),
    ("load_cases:\n  - {name: a, top: 0.005}\n",
     "key 'load_cases.0.top' (case a): 0.005 must be above the ramp's start, scene.load.start = 0.005: a case is a "
     "ramp from there to its top"),
    ("load_cases:\n  - {name: up, points: {20: [0.0, 0.07]}}\n",
     "key 'load_cases.0' (case up): F_i = top - sum of the points' fy = -0.01 must be positive"),
    ("objectives: [{name: S, kind: slope, particles: [3], loads: [0.01, 0.06]}]\nload_cases:\n  - {name: a}\n",
     "key 'load_cases': a slope (objectives.0) is measured along the scene's own ramp, and a friction scene with "
     "load_cases ramps its cases instead; remove load_cases to value or search slopes"),
])
def test_bad_friction_cases_are_refused_in_one_line(tmp_path, capsys, extra, message):
    path = _config(tmp_path, cases=extra)
    assert run_cli(["simulate", str(path), "--genome", C_STAR, "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.strip() == f"granforce: error: {path}: {message}"


@pytest.mark.parametrize("body,message", [
    ("scene:\n  vacancies: [20]\n  load: {start: 0.005, stop: 0.06, count: 3}\n  friction: {mu: 0.3}\n"
     "load_cases:\n  - {name: a, points: {20: [0.0, -0.01]}}\n",
     "key 'load_cases.0.points.20': particle 20 is a vacancy (scene.vacancies)"),
    ("scene:\n  load: 0.01\n  friction: {mu: 0.3}\nload_cases:\n  - {name: a, top: 0.02}\n",
     "key 'load_cases': a friction scene's case is a ramp from scene.load's start in its count steps; give "
     "scene.load as {start, stop, count}"),
    ("scene:\n  load: {start: 0.005, stop: 0.06, count: 3}\n  polydispersity: 0.02\n  ensemble: {size: 2}\n"
     "  friction: {mu: 0.3}\nload_cases:\n  - {name: a}\n",
     "key 'load_cases': a friction scene's load cases are ramped on the scene itself, not on the draws of "
     "scene.ensemble; remove one of them"),
])
def test_friction_cases_the_scene_cannot_ramp_are_refused(tmp_path, capsys, body, message):
    path = tmp_path / "c.yaml"
    path.write_text(body)
    assert run_cli(["simulate", str(path), "--genome", C_STAR, "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.strip() == f"granforce: error: {path}: {message}"


def test_a_written_ramp_refuses_load_cases(tmp_path, capsys):
    cases = "load_cases:\n  - {name: a, points: {20: [0.0, -0.01]}}\n"
    path = _config(tmp_path, cases=cases + "objectives: [{name: n, kind: count}]\n")
    out = tmp_path / "x.h5"
    assert run_cli(["simulate", str(path), "--genome", C_STAR, "--out", str(out)]) == 2
    assert capsys.readouterr().err.strip() == (f"granforce: error: --out {out}: writes one ramp, and the load_cases "
                                               f"of {path} are 1; read them with --json, or drop load_cases to write "
                                               "the ramp")
    assert not out.exists()


SHORT = ("scene:\n  load: {start: 0.005, stop: 0.03, count: 4}\n  ramp_steps: 100\n  friction: {mu: 0.3}\n"
         "  ramp_solver: SOLVER\nsolver: {method: md, tol: 1.0e-6}\n"
         "load_cases:\n  - {name: a}\n  - {name: b, top: 0.02, points: {21: [0.0, -0.01]}}\n"
         "objectives:\n  - {name: Fa, kind: force, particles: [2], case: a}\n"
         "  - {name: Fb, kind: force, particles: [2], case: b}\nafpo: {population: 4, generations: 2, seed: 3}\n")


def _short(tmp_path, solver="md", name="short.yaml"):
    path = tmp_path / name
    path.write_text(SHORT.replace("SOLVER", solver))
    return path


def test_each_objective_reads_the_last_state_of_its_own_case(tmp_path, capsys):
    """A force objective's ``case:`` names the ramp it is read off (they were once averaged over
    every case): each value is the floor force of disk 2 at the end of its case's ramp, run here
    through the API from case_path."""
    path = _short(tmp_path)
    got = _simulate(capsys, path, C_STAR)["objectives"]
    cfg, _ = load_config(path)
    scene, loads = scene_from_config(cfg), cfg.scene.loads()
    for name, top, press in (("Fa", 0.03, {}), ("Fb", 0.02, {20: (0.0, -0.01)})):
        path_loads, points = case_path(loads[0], top, len(loads), scene.with_loads(top, press).points)
        ramp = frictional_ramp(scene, C_STAR, cfg.scene.friction.law(), path_loads, 100, 1e-6, points=points)
        assert ramp.converged.all()
        assert got[name]["value"] == ramp.forces[-1][1] and got[name]["reason"] == ""
    assert abs(got["Fa"]["value"] - got["Fb"]["value"]) > 1e-3   # the two cases differ


@pytest.mark.parametrize("command", [["random-search", "--n", "3"], ["evolve"]])
def test_a_friction_search_values_each_pattern_on_its_cases_as_simulate_does(tmp_path, capsys, command):
    """evolve and random-search of a friction scene with load_cases: each pattern's objectives
    are its cases' ramps read as simulate reads them (the best's values, to the bit); with
    quasi-static ramps the best is valued again by md's, which simulate with md's ramps gives."""
    path = _short(tmp_path, "quasistatic" if command[0] == "evolve" else "md")
    assert run_cli([command[0], str(path), *command[1:], "--json"]) == 0
    best = json.loads(capsys.readouterr().out)["best"]
    mine = _simulate(capsys, path, best["genome"])["objectives"]
    assert best["objectives"] == {name: v["value"] for name, v in mine.items()}
    if command[0] == "evolve":
        md = _simulate(capsys, _short(tmp_path, "md", "md.yaml"), best["genome"])["objectives"]
        assert best["objectives_md"] == {name: v["value"] for name, v in md.items()}


def test_simulate_prints_each_cases_ramp(tmp_path, capsys):
    cases = "load_cases:\n  - {name: plain}\n  - {name: press, top: 0.04, points: {20: [0.0, -0.01]}}\n"
    assert run_cli(["simulate", str(_config(tmp_path, solver="quasistatic", cases=cases)), "--genome", RANDOM_1]) == 0
    text = capsys.readouterr().out
    assert "case plain: friction ramp" in text and "case press: friction ramp" in text
    assert "0.05" in text and "2 cases in" in text     # the press case's last F_i, 0.04 + 0.01
