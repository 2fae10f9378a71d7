"""switch --from A --to B (the plan, not in place) on friction scenes
(granforce.pipeline.friction.switch): each packing relaxed fresh along the scene's ramp. Checked
against the ramp itself (granforce.dem.friction.ramp.frictional_ramp, and
granforce.dem.composed.friction.relax in a box), against the frictionless plan at mu = 0 (the same
packings, so the same forces to the ramp's tolerance and the same heat plan), and its refusals."""
from __future__ import annotations

import json

import numpy as np
import pytest

from granforce.config import scene_from_config
from granforce.config.composed import composed_scene_from_config
from granforce.config.load import parse_config
from granforce.dem.composed import friction as cf
from granforce.dem.friction.ramp import frictional_ramp
from granforce.genome import NAMED_GENOMES
from tests.conftest import run_cli

PAPER = ("scene:\n  load: {start: 0.01, stop: 0.05, count: 5}\n  ramp_steps: 200\n  ramp_solver: quasistatic\n"
         "  friction: {FRICTION}\nsolver: {method: md, tol: 1.0e-10}\n"
         "objectives:\n  - {name: S, kind: slope, particles: [3], loads: [0.01, 0.05]}\n")
BOX = ("scene:\n  rows: [3, 2, 3]\n  contact: linear\n  boundary: {x: walls, top: fixed, compression: 0.02}\n"
       "  friction: {mu: 0.3, tangential: linear_history}\nsolver: {tol: 1.0e-10}\n"
       "objectives:\n  - {name: F, kind: force, particles: [2]}\n")
C_STAR, C2 = NAMED_GENOMES["C*"], NAMED_GENOMES["C2*"]


def _plan(tmp_path, capsys, text, *args) -> dict:
    path = tmp_path / "c.yaml"
    path.write_text(text)
    capsys.readouterr()
    assert run_cli(["switch", str(path), *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_the_paper_scene_s_plan_is_each_pattern_s_own_ramp(tmp_path, capsys):
    """mu = 0.3: forces before and after are each pattern's frictional_ramp at its last load, and
    the slope is this file's least-squares fit of that ramp."""
    text = PAPER.replace("{FRICTION}", "{mu: 0.3}")
    p = _plan(tmp_path, capsys, text, "--from", "C*", "--to", "C2*")
    cfg = parse_config(text)
    scene = scene_from_config(cfg)
    for genome, forces, objectives in ((C_STAR, p["forces_before"], p["objectives_before"]),
                                       (C2, p["forces_after"], p["objectives_after"])):
        ramp = frictional_ramp(scene, genome, cfg.scene.friction.law(), cfg.scene.loads(), ramp_steps=200, tol=1e-10,
                               solver="quasistatic")
        np.testing.assert_allclose(forces, ramp.forces[-1], rtol=0, atol=1e-12)
        slope = np.polyfit(ramp.loads, ramp.forces[:, 2] * ramp.loads, 1)[0]
        assert objectives["S"] == pytest.approx(slope, rel=1e-10)
    a, b = np.array(list(C_STAR), int), np.array(list(C2), int)
    assert p["heat"] == (np.flatnonzero((a == 1) & (b == 0)) + 1).tolist()
    assert p["cool"] == (np.flatnonzero((a == 0) & (b == 1)) + 1).tolist()
    assert p["load"] == 0.05 and p["friction"]["mu"] == 0.3


def test_at_mu_zero_the_plan_is_the_frictionless_plan(tmp_path, capsys):
    """mu = mu_wall = 0: the same two packings as the frictionless plan at the ramp's last load,
    forces to the ramp's tolerance and the heat model's schedule the same."""
    fr = _plan(tmp_path, capsys, PAPER.replace("{FRICTION}", "{mu: 0.0, mu_wall: 0.0}"), "--from", "C*", "--to", "C2*")
    plain = ("scene: {load: 0.05}\nobjectives:\n  - {name: O, kind: force, particles: [3]}\n"
             "  - {name: flips, kind: flips, start: C*}\n")
    ref = _plan(tmp_path, capsys, plain, "--from", "C*", "--to", "C2*")
    np.testing.assert_allclose(fr["forces_before"], ref["forces_before"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(fr["forces_after"], ref["forces_after"], rtol=0, atol=1e-7)
    assert (fr["heat"], fr["cool"]) == (ref["heat"], ref["cool"])
    assert fr["energy_J"] == pytest.approx(ref["energy_J"], rel=1e-5)
    assert fr["duration_s"] == pytest.approx(ref["duration_s"], rel=1e-5)


def test_a_box_s_plan_is_each_pattern_s_relaxation(tmp_path, capsys):
    p = _plan(tmp_path, capsys, BOX, "--from", "11111111", "--to", "01010101")
    cfg = parse_config(BOX)
    scene = composed_scene_from_config(cfg)
    for genome, forces in (("11111111", p["forces_before"]), ("01010101", p["forces_after"])):
        g = np.array(list(genome), np.uint8)
        run = cf.relax(scene, scene.stiffness(g), cfg.scene.friction.law(), None, tol=1e-10)
        np.testing.assert_allclose(forces, run.stages[-1].floor, rtol=0, atol=1e-15)
    assert p["units"] == "k_soft D" and p["load"] is None


@pytest.mark.parametrize("args, words", [
    (["--from", "C*"], "--to: with scene.friction"),
    (["--from", "C*", "--to", "C2*", "--weights", "0.5,0.5"], "--weights: the switch plan of a friction scene"),
    (["--from", "C*", "--to", "C2*", "--plot", "x.png"], "--plot x.png: the plan's figure draws the frictionless"),
    (["--from", "C*", "--to", "C2*", "--steps", "5"], "--steps 5: it sets the switch in place; add --in-place"),
])
def test_what_the_friction_plan_refuses(tmp_path, capsys, args, words):
    path = tmp_path / "c.yaml"
    path.write_text(PAPER.replace("{FRICTION}", "{mu: 0.3}"))
    capsys.readouterr()
    assert run_cli(["switch", str(path), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err, err


BOX_FLIPS = ("scene:\n  rows: [3, 2, 3]\n  contact: harmonic\n  boundary: {x: walls, top: fixed, compression: 0.02}\n"
             "  friction: {mu: 0.3, tangential: linear_history}\nsolver: {tol: 1.0e-10}\n"
             "afpo: {population: 8, generations: 6, seed: 1}\nobjectives:\n  - {name: F, kind: force, particles: [2]}\n"
             "  - {name: flips, kind: flips, start: '11111111'}\n")


def largest_force_of_a_run(tmp_path, capsys, text: str) -> tuple:
    """(an evolve run file of ``text``, its front's largest-force genome, the front's size): the
    pick of TOPSIS with W = [0, 1]."""
    import h5py

    path = tmp_path / "front.yaml"
    path.write_text(text)
    run = tmp_path / "run.h5"
    capsys.readouterr()
    assert run_cli(["evolve", str(path), "--out", str(run)]) == 0
    with h5py.File(run) as h5:
        genomes, values = h5["front_archive/genomes"][()], h5["front_archive/value"][()]
    return run, "".join(map(str, genomes[int(np.argmax(values))])), len(values)


def test_a_composed_box_s_plan_is_the_topsis_pick_of_its_front(tmp_path, capsys):
    """Force against flips on a box with friction: `evolve` writes the front (as the frictionless
    patterns'), and `switch --run` plans to its TOPSIS pick: with W = [0, 1] the front's largest
    force, whose relaxation here gives the plan's forces; a fresh search of the same seed is
    that run."""
    run, best, candidates = largest_force_of_a_run(tmp_path, capsys, BOX_FLIPS)
    p = _plan(tmp_path, capsys, BOX_FLIPS, "--run", str(run), "--weights", "0,1")
    assert p["to"] == best and p["candidates"] == candidates and p["run"] == str(run)
    cfg = parse_config(BOX_FLIPS)
    scene = composed_scene_from_config(cfg)
    g = np.array(list(best), np.uint8)
    relaxed = cf.relax(scene, scene.stiffness(g), cfg.scene.friction.law(), None, tol=1e-10)
    np.testing.assert_allclose(p["forces_after"], relaxed.stages[-1].floor, rtol=0, atol=1e-15)
    fresh = _plan(tmp_path, capsys, BOX_FLIPS, "--weights", "0,1")
    assert fresh["to"] == best and fresh["seed"] == 1


def test_the_paper_scene_s_plan_needs_its_target_named(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    path.write_text(PAPER.replace("{FRICTION}", "{mu: 0.3}"))
    capsys.readouterr()
    assert run_cli(["switch", str(path), "--from", "C*", "--weights", "0,1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--to: with scene.friction" in err and "flips" in err


def test_the_plan_s_file_holds_what_the_json_says(tmp_path, capsys):
    import h5py

    text = PAPER.replace("{FRICTION}", "{mu: 0.3}")
    out = tmp_path / "plan.h5"
    p = _plan(tmp_path, capsys, text, "--from", "C*", "--to", "C2*", "--out", str(out))
    with h5py.File(out) as h5:
        assert h5.attrs["kind"] == "switch" and h5.attrs["config_yaml"] == text
        assert str(h5.attrs["source_run"]).startswith("none: the target named by --to")
        g = h5["plan"]
        assert (g.attrs["from"], g.attrs["to"]) == (p["from"], p["to"])
        np.testing.assert_array_equal(g["forces_after"][()], p["forces_after"])
        assert json.loads(g.attrs["objectives_after"]) == p["objectives_after"]
        assert g.attrs["energy_J"] == p["energy_J"]
