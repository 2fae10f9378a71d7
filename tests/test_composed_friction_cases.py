"""Load cases on a composed scene with friction (granforce.dem.composed.friction.relax with
``points``; docs/scenes.md, "Load cases and sweeps on composed scenes"): each case a ramp from
the sweep's start to its top, its presses raised with the top wall's load, as the paper scene's
frictional cases are (granforce.dem.friction.ramp.case_path). Checked against the paper scene's
own frictional case ramp, and at mu = 0 against the frictionless static solver of the case."""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from granforce.dem.composed import friction as cf
from granforce.dem.composed.scene import composed_from_scene
from granforce.dem.composed.static import static_state
from granforce.dem.friction.ramp import case_path, frictional_ramp
from granforce.dem.geometry.boundary import BOTTOM
from granforce.dem.laws.friction import Friction
from granforce.dem.scene import paper_scene
from tests.conftest import run_cli

C_STAR = "00100011001010100110001"
PRESS = 0.01                  # on particle 20 (top row, off the mirror axis), downward at the case's top


def _path(n: int):
    points = np.zeros((n, 2))
    points[19] = (0.0, -PRESS)
    return case_path(0.005, 0.05, 10, points)


@pytest.mark.parametrize("friction, within", [(Friction(0.3, 0.3), 3e-5), (Friction(0.0, 0.0), 1e-7)])
def test_a_pressed_case_on_the_papers_scene_is_the_papers_case_ramp(friction, within):
    """The paper's scene as a composed one, C* ramped along a case with a press on disk 20: the
    paper scene's frictional case ramp at every stage, within the drag's 3e-5 F_i with friction
    (as the unpressed ramp, tests/test_composed_friction.py; measured 1.0e-5) and 1e-7 without
    (9.4e-10), each stage over its own F_i (the top load plus the press at that stage)."""
    scene = paper_scene(0.05)
    composed = composed_from_scene(scene)
    loads, points = _path(scene.n)
    k = composed.stiffness(np.array([int(c) for c in C_STAR]))
    ours = cf.relax(composed, k, friction, loads=loads, points=points)
    theirs = frictional_ramp(scene, C_STAR, friction, loads, points=points)
    assert ours.converged and theirs.converged.all()
    assert np.abs(np.array([s.floor for s in ours.stages]) - theirs.forces).max() < within
    assert [s.load for s in ours.stages] == pytest.approx(list(loads), abs=0)


def test_without_friction_a_case_ends_where_the_static_solver_puts_it():
    """At mu = 0 the case's path does not matter: its last stage is the frictionless static state
    of the scene under the case's top load and press (the composed Newton solver, 1e-7 F_i;
    measured 1.1e-10)."""
    composed = composed_from_scene(paper_scene(0.05))
    loads, points = _path(composed.n)
    k = composed.stiffness(np.array([int(c) for c in C_STAR]))
    run = cf.relax(composed, k, Friction(0.0, 0.0), loads=loads, points=points, tol=1e-10)
    end = replace(composed, load=float(loads[-1]), points=points[-1])
    state = static_state(end, k)
    assert state.converged
    expected = state.wall_forces(BOTTOM)[end.bottom] / end.f_in
    assert end.f_in == pytest.approx(0.05 + PRESS, abs=1e-15)
    assert np.abs(run.stages[-1].floor - expected).max() < 1e-7


SCENE = """\
scene:
  rows: [3, 2, 3]
  contact: harmonic
  boundary: {{x: walls, top: load}}
  load: {load}
{friction}load_cases:
  - {{name: left, points: {{6: [0.0, -0.01]}}}}
  - {{name: heavy, top: 0.035, points: {{7: [0.004, -0.006]}}}}
objectives:
  - {{name: FL, kind: force, particles: [2], case: left}}
  - {{name: FH, kind: force, particles: [1, 3], case: heavy}}
"""


def _simulate(tmp_path, capsys, name: str, text: str) -> dict:
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    capsys.readouterr()
    code = run_cli(["simulate", str(path), "--genome", "01011010", "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


def test_simulate_ramps_every_case_and_meets_the_frictionless_cases_at_mu_0(tmp_path, capsys):
    """`granforce simulate` of a harmonic lattice with friction and two load cases: every case
    ramped from the sweep's start to its top; at mu = 0 each case's end is what the frictionless
    scene's load cases give (the static solver, granforce.pipeline.composed.cases) to 1e-7 F_i
    (measured 2.8e-9 at md's tol 1e-8), and so are the objectives that read each case; at
    mu = 0.3 every case converges with its own stages, its forces moved by friction."""
    friction = "  friction: {{mu: {mu}, mu_wall: {mu}, tangential: linear_history}}\n"
    sweep = "{start: 0.01, stop: 0.04, count: 4}"
    plain = _simulate(tmp_path, capsys, "plain", SCENE.format(load=0.04, friction=""))
    still = _simulate(tmp_path, capsys, "still", SCENE.format(load=sweep, friction=friction.format(mu=0.0)))
    rough = _simulate(tmp_path, capsys, "rough", SCENE.format(load=sweep, friction=friction.format(mu=0.3)))
    for summary in (still, rough):
        cases = summary["results"][0]["cases"]
        assert set(cases) == {"left", "heavy"} and summary["results"][0]["converged"]
        assert all(len(c["stages"]) == 4 for c in cases.values())
    reference = _frictionless_cases(plain)
    # each objective off its own case's final stage, as the frictionless scene's read theirs
    for name, value in plain["results"][0]["objectives"].items():
        assert abs(still["results"][0]["objectives"][name] - value) < 1e-7, name
    for name, case in still["results"][0]["cases"].items():
        assert np.abs(np.array(case["forces"]) - np.array(reference[name])).max() < 1e-7, name
        # friction is on at mu = 0.3: its path-held springs move the floor forces (measured 0.08 F_i)
        assert np.abs(np.array(rough["results"][0]["cases"][name]["forces"]) - np.array(case["forces"])).max() > 1e-2


def _frictionless_cases(summary: dict) -> dict:
    """{case: its floor forces} of the frictionless simulate's one pattern."""
    result = summary["results"][0]
    return {name: c["forces"] for name, c in result["cases"].items()}


@pytest.mark.parametrize("command", [["random-search", "--n", "3"], ["enumerate"]])
def test_a_search_values_each_pattern_on_its_cases_as_simulate_does(tmp_path, capsys, command):
    """random-search and enumerate (all 256 patterns) of the harmonic lattice with friction and
    two load cases: the best's objectives are simulate's of that pattern, each off its own case's
    final stage, to the bit."""
    friction = "  friction: {mu: 0.3, mu_wall: 0.3, tangential: linear_history}\n"
    path = tmp_path / "search.yaml"
    path.write_text(SCENE.format(load="{start: 0.01, stop: 0.04, count: 4}", friction=friction)
                    + "afpo: {seed: 2}\n")
    capsys.readouterr()
    assert run_cli([command[0], str(path), *command[1:], "--json"]) == 0
    found = json.loads(capsys.readouterr().out)
    if command[0] == "enumerate":
        best = {"genome": found["optima"]["FL"]["genome"], "objectives": {"FL": found["optima"]["FL"]["value"]}}
    else:
        best = found["best"]
    assert run_cli(["simulate", str(path), "--genome", best["genome"], "--json"]) == 0
    mine = json.loads(capsys.readouterr().out)["results"][0]["objectives"]
    for name, value in best["objectives"].items():
        assert value == mine[name], name
    assert mine["FL"] != mine["FH"]
