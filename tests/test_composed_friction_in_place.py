"""switch --in-place of a composed scene with friction (granforce.design.friction.in_place): each
stiffness step relaxed by the composed frictional md from the step before, springs carried.
Checked against the frictionless composed solver at mu = 0 (the end is B's unique static state),
an analytic box (one disk pressed by a fixed lid: its force is k d whatever the path), the cycle's
legs chained end to start, a seed's bits twice, and the JSON's units."""
from __future__ import annotations

import json

import numpy as np
import pytest

from granforce.config.composed import composed_scene_from_config
from granforce.config.load import parse_config
from granforce.dem.composed.static import static_state
from granforce.design.friction.in_place import cycle_in_place_composed, switch_in_place_composed
from granforce.design.in_place import bottom_forces
from tests.conftest import run_cli

BOX = ("scene:\n  rows: [3, 2, 3]\n  contact: harmonic\n  boundary: {x: walls, top: fixed, compression: 0.02}\n"
       "  friction: {FRICTION}\nsolver: {tol: 1.0e-10}\n")
OPTIONS = {"loads": None, "ramp_steps": 0, "tol": 1e-10, "max_steps": 2_000_000}


def _box(friction="{mu: 0.3, tangential: linear_history}"):
    cfg = parse_config(BOX.replace("{FRICTION}", friction))
    return composed_scene_from_config(cfg), cfg.scene.friction.law()


def test_at_mu_zero_the_end_is_the_target_s_static_state():
    scene, friction = _box("{mu: 0.0, mu_wall: 0.0, tangential: linear_history}")
    r = switch_in_place_composed(scene, friction, "11111111", "01010101", OPTIONS, steps=10)
    b = np.array([0, 1, 0, 1, 0, 1, 0, 1], np.uint8)
    static = static_state(scene, scene.stiffness(b).astype(float), tol=1e-12)
    assert static.converged
    np.testing.assert_allclose(r.forces_end, bottom_forces(scene, static, 1.0), rtol=0,
                               atol=1e-8 * np.abs(r.forces_end).max())
    np.testing.assert_allclose(r.forces_end, r.forces_fresh, rtol=0, atol=1e-8 * np.abs(r.forces_end).max())
    assert r.same_state and not r.failed


def test_one_disk_under_a_fixed_lid_carries_k_d_whatever_its_path():
    """A 1-disk file in a box 2% shorter than the disk, linear law: the floor force is k (D - h)
    / 2 in k_soft D units before (stiff, k = 3) and after (soft, k = 1), the path notwithstanding
    (to the relaxation's tolerance, 1e-10 of the force scale)."""
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "one.csv").write_text("# width 1.0\nx,y,radius\n0.5,0.5,0.5\n")
        text = ("scene:\n  disks: one.csv\n  contact: linear\n  boundary: {x: walls, top: fixed, compression: 0.02}\n"
                "  friction: {mu: 0.3, tangential: linear_history}\nsolver: {tol: 1.0e-12}\n")
        (Path(tmp) / "c.yaml").write_text(text)
        from granforce.config.load import load_config

        cfg, _ = load_config(Path(tmp) / "c.yaml")
        scene = composed_scene_from_config(cfg)
    r = switch_in_place_composed(scene, cfg.scene.friction.law(), "1", "0", OPTIONS, steps=4)
    d = 1.0 - float(scene.height)   # the overlap the lid imposes, shared by floor and lid: the disk sits centred
    k_stiff, k_soft = float(scene.stiffness(np.ones(1))[0]), float(scene.stiffness(np.zeros(1))[0])
    # two walls in series on one disk: each contact k d/2 deep, the wall's spring the disk's own k
    assert r.path[0].forces[0] == pytest.approx(k_stiff * d / 2, rel=1e-8)
    assert r.forces_end[0] == pytest.approx(k_soft * d / 2, rel=1e-8)
    assert r.forces_fresh[0] == pytest.approx(k_soft * d / 2, rel=1e-8)


def test_cycles_chain_their_legs_and_a_run_is_the_same_twice():
    scene, friction = _box()
    c = cycle_in_place_composed(scene, friction, "11111111", "01010101", OPTIONS, cycles=1, steps=5)
    assert len(c.legs) == 2 and len(c.drift) == 1
    end, back = c.legs[0].path[-1].state, c.legs[1].path[0].state
    np.testing.assert_array_equal(end.q, back.q)
    again = cycle_in_place_composed(scene, friction, "11111111", "01010101", OPTIONS, cycles=1, steps=5)
    assert again.drift == c.drift
    np.testing.assert_array_equal(again.legs[1].forces_end, c.legs[1].forces_end)


def test_the_command_s_json_and_its_units(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    path.write_text(BOX.replace("{FRICTION}", "{mu: 0.3, tangential: linear_history}"))
    capsys.readouterr()
    assert run_cli(["switch", str(path), "--from", "11111111", "--to", "01010101", "--in-place", "--steps", "5",
                    "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    scene, friction = _box()
    r = switch_in_place_composed(scene, friction, "11111111", "01010101",
                                 {**OPTIONS, "tol": 1e-10, "ramp_steps": 1000}, steps=5)
    assert out["units"] == "k_soft D" and out["in_place"]["md_steps"] == [1, 2, 3, 4, 5]
    np.testing.assert_array_equal(out["in_place"]["forces_end"], r.forces_end)
