"""export and thermal of friction scenes under a load ramp (granforce.pipeline.friction.states):
the state is the ramp's last, springs and all. Checked against frictional_ramp's own last state
(the heat model's holding power on its contacts, computed here), force balance on the floor with
frictionless walls, the frictionless commands at mu = 0, `simulate`'s relaxation of a composed
scene, and the refusals."""
from __future__ import annotations

import json

import numpy as np
import pytest

from granforce.config import scene_from_config, thermal_params
from granforce.config.load import parse_config
from granforce.design.heat import network_of
from granforce.dem.friction.ramp import frictional_ramp
from granforce.genome import NAMED_GENOMES, parse_genome
from granforce.thermal.steady import hold
from tests.conftest import run_cli

PAPER = ("scene:\n  load: {start: 0.01, stop: 0.05, count: 5}\n  ramp_steps: 200\n  ramp_solver: quasistatic\n"
         "  friction: {FRICTION}\nsolver: {method: md, tol: 1.0e-10}\n")
C_STAR = NAMED_GENOMES["C*"]


def _json(capsys, args) -> dict:
    capsys.readouterr()
    assert run_cli([*args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def _ramp_end(text: str, genome: str):
    cfg = parse_config(text)
    scene = scene_from_config(cfg)
    ramp = frictional_ramp(scene, genome, cfg.scene.friction.law(), cfg.scene.loads(), ramp_steps=200, tol=1e-10,
                           solver="quasistatic")
    return cfg, scene.with_load(float(ramp.loads[-1])), ramp


def test_thermal_holds_the_ramp_s_last_state(tmp_path, capsys):
    text = PAPER.replace("{FRICTION}", "{mu: 0.3}")
    path = tmp_path / "c.yaml"
    path.write_text(text)
    got = _json(capsys, ["thermal", str(path), "--genome", "C*"])
    cfg, scene, ramp = _ramp_end(text, C_STAR)
    bits = parse_genome(C_STAR, scene.n)
    held = hold(network_of(thermal_params(cfg), scene, bits, ramp.q[-1]), thermal_params(cfg), bits == 0)
    assert got["power_W"] == pytest.approx(float(held.power_W), rel=1e-12)
    assert got["load"] == 0.05


def test_at_mu_zero_thermal_is_the_frictionless_one(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    path.write_text(PAPER.replace("{FRICTION}", "{mu: 0.0, mu_wall: 0.0}"))
    fr = _json(capsys, ["thermal", str(path), "--genome", "C*"])
    plain = tmp_path / "p.yaml"
    plain.write_text("scene: {load: 0.05}\n")
    ref = _json(capsys, ["thermal", str(plain), "--genome", "C*"])
    assert fr["power_W"] == pytest.approx(ref["power_W"], rel=1e-6)
    assert fr["contacts"] == ref["contacts"]


def test_export_writes_the_ramp_s_last_state(tmp_path, capsys):
    """mu = 0.3 between disks, frictionless walls: the floor forces are the ramp's, and the floor
    carries the whole top load (the side walls cannot hold any of it up)."""
    text = PAPER.replace("{FRICTION}", "{mu: 0.3, mu_wall: 0.0}")
    path = tmp_path / "c.yaml"
    path.write_text(text)
    vtp = tmp_path / "s.vtp"
    got = _json(capsys, ["export", str(path), "--genome", "C*", "--vtk", str(vtp)])
    _, _, ramp = _ramp_end(text, C_STAR)
    np.testing.assert_allclose(got["forces"], ramp.forces[-1], rtol=0, atol=1e-12)
    assert sum(got["forces"]) == pytest.approx(1.0, abs=1e-8)
    assert vtp.stat().st_size > 0 and "<VTKFile" in vtp.read_text()[:200]


def test_a_composed_ramp_exports_the_state_simulate_reports(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    path.write_text("scene:\n  rows: [3, 2, 3]\n  contact: harmonic\n  boundary: {x: walls, top: load}\n"
                    "  friction: {mu: 0.3, tangential: linear_history}\n  load: {start: 0.01, stop: 0.03, count: 3}\n"
                    "  ramp_steps: 50\nsolver: {tol: 1.0e-8}\n")
    sim = _json(capsys, ["simulate", str(path), "--genome", "01010101"])
    got = _json(capsys, ["export", str(path), "--genome", "01010101", "--vtk", str(tmp_path / "s.vtp")])
    assert got["forces"] == sim["results"][0]["forces"]


CASES = "load_cases:\n  - {name: plain}\n  - {name: press, top: 0.04, points: {21: [0.002, -0.01]}}\n"


@pytest.mark.parametrize("case", ["plain", "press"])
def test_export_of_a_load_case_writes_that_case_s_last_state(tmp_path, capsys, case):
    """`export --case` of a friction scene with load_cases: the state at the end of that case's
    ramp, as simulate reports it (its floor forces over the case's F_i); with frictionless walls
    the floor carries the top load and the press's downward part, F_i = 0.05 for the press."""
    path = tmp_path / "c.yaml"
    path.write_text(PAPER.replace("{FRICTION}", "{mu: 0.3, mu_wall: 0.0}") + CASES)
    vtp = tmp_path / "s.vtp"
    got = _json(capsys, ["export", str(path), "--genome", "C*", "--vtk", str(vtp), "--case", case])
    sim = _json(capsys, ["simulate", str(path), "--genome", "C*"])["cases"][case]
    assert got["case"] == case and got["f_in"] == sim["f_in"][-1]
    np.testing.assert_allclose(got["forces"], sim["forces"][-1], rtol=0, atol=1e-12)
    assert sum(got["forces"]) == pytest.approx(1.0, abs=1e-8)
    assert got["f_in"] == pytest.approx(0.05, abs=1e-15)   # plain: the sweep's stop; press: 0.04 + 0.01
    assert vtp.stat().st_size > 0 and "<VTKFile" in vtp.read_text()[:200]


def test_a_load_case_s_lammps_deck_is_refused_before_anything_is_written(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    path.write_text(PAPER.replace("{FRICTION}", "{mu: 0.3}") + CASES)
    deck, vtp = tmp_path / "d.data", tmp_path / "s.vtp"
    capsys.readouterr()
    assert run_cli(["export", str(path), "--genome", "C*", "--lammps", str(deck), "--vtk", str(vtp),
                    "--case", "press"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.strip() == (
        f"granforce: error: --lammps {deck}: the deck runs the ramp of {path}'s scene itself, without a load case's "
        "presses; --vtk writes the state of load case press")
    assert not deck.exists() and not vtp.exists()


def test_thermal_of_load_cases_holds_the_first_case_s_last_state(tmp_path, capsys):
    """With load_cases, thermal holds the state at the end of the first case's ramp (the
    frictionless thermal solves the first case too): its holding power is the heat model's on
    that ramp's last state, run here through the API from case_path."""
    from granforce.dem.friction.ramp import case_path

    text = PAPER.replace("{FRICTION}", "{mu: 0.3}")
    path = tmp_path / "c.yaml"
    path.write_text(text + "load_cases:\n  - {name: press, top: 0.04, points: {21: [0.002, -0.01]}}\n"
                    "  - {name: plain}\n")
    got = _json(capsys, ["thermal", str(path), "--genome", "C*"])
    cfg = parse_config(text)
    scene, loads = scene_from_config(cfg), cfg.scene.loads()
    pressed = scene.with_loads(0.04, {20: (0.002, -0.01)})
    path_loads, points = case_path(loads[0], 0.04, len(loads), pressed.points)
    ramp = frictional_ramp(scene, C_STAR, cfg.scene.friction.law(), path_loads, ramp_steps=200, tol=1e-10,
                           solver="quasistatic", points=points)
    bits = parse_genome(C_STAR, scene.n)
    held = hold(network_of(thermal_params(cfg), pressed, bits, ramp.q[-1]), thermal_params(cfg), bits == 0)
    assert got["case"] == "press" and got["load"] == 0.04
    assert got["power_W"] == pytest.approx(float(held.power_W), rel=1e-12)


COMPOSED_CASES = ("scene:\n  rows: [3, 2, 3]\n  contact: harmonic\n  boundary: {x: walls, top: load}\n"
                  "  friction: {mu: 0.3, mu_wall: 0.0, tangential: linear_history}\n"
                  "  load: {start: 0.01, stop: 0.03, count: 3}\n  ramp_steps: 50\nsolver: {tol: 1.0e-8}\n"
                  "load_cases:\n  - {name: left, points: {6: [0.0, -0.01]}}\n"
                  "  - {name: heavy, top: 0.035, points: {7: [0.004, -0.006]}}\n")


@pytest.mark.parametrize("case", ["left", "heavy"])
def test_a_composed_case_exports_the_last_state_simulate_ramps_it_to(tmp_path, capsys, case):
    """export --case of a composed scene with friction and load cases: the last state of that
    case's ramp, the floor forces simulate reports for it to the bit; with frictionless side walls
    the floor carries the case's F_i (its top load and the press's downward part)."""
    path = tmp_path / "c.yaml"
    path.write_text(COMPOSED_CASES)
    vtp = tmp_path / "s.vtp"
    got = _json(capsys, ["export", str(path), "--genome", "01010101", "--vtk", str(vtp), "--case", case])
    sim = _json(capsys, ["simulate", str(path), "--genome", "01010101"])["results"][0]["cases"][case]
    assert got["case"] == case and got["forces"] == sim["forces"]
    assert sum(got["forces"]) == pytest.approx(1.0, abs=1e-6)   # md's tol 1e-8 of the force scale
    assert vtp.stat().st_size > 0 and "<VTKFile" in vtp.read_text()[:200]


def test_a_composed_case_s_lammps_deck_is_refused_and_thermal_holds_the_first_case(tmp_path, capsys):
    """The deck runs the relaxation without a case's presses: refused in one line, nothing
    written. thermal holds the end of the first case's ramp: the heat model's holding power on
    that state, ramped here through the API along the case's path (case_path)."""
    from granforce.config.composed import composed_scene_from_config
    from granforce.dem.composed import friction as cf
    from granforce.dem.friction.ramp import case_path

    path = tmp_path / "c.yaml"
    path.write_text(COMPOSED_CASES)
    deck, vtp = tmp_path / "d.data", tmp_path / "s.vtp"
    capsys.readouterr()
    assert run_cli(["export", str(path), "--genome", "01010101", "--lammps", str(deck), "--vtk", str(vtp),
                    "--case", "heavy"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and len(captured.err.strip().splitlines()) == 1
    assert "without a load case's presses" in captured.err
    assert not deck.exists() and not vtp.exists()
    got = _json(capsys, ["thermal", str(path), "--genome", "01010101"])
    cfg = parse_config(COMPOSED_CASES)
    scene = composed_scene_from_config(cfg)
    points = np.zeros((scene.n, 2))
    points[5] = (0.0, -0.01)
    loads, stage_points = case_path(0.01, 0.03, 3, points)
    bits = parse_genome("01010101", scene.n)
    run = cf.relax(scene, scene.stiffness(bits), cfg.scene.friction.law(), loads, points=stage_points, ramp_steps=50,
                   tol=1e-8)
    assert run.converged
    held = hold(network_of(thermal_params(cfg), scene, bits, run.stages[-1].state.q), thermal_params(cfg), bits == 0)
    assert got["case"] == "left" and got["holdable"] == held.holdable
    assert got["heaters_W"] == pytest.approx(held.heaters_W.tolist(), rel=1e-12, abs=1e-15)
