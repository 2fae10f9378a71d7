"""The static lattice (issue 32, item 1): ``scene.lattice`` without ``scene.compression`` is the
vibration lattice's sites as a scene of equal disks of diameter 1, periodic in x, composed with
any top, law and friction (docs/scenes.md, "One scene model").

Checked against scipy's minimum of the energy written out in numpy (tests/energy_reference.py),
from the lattice's own sites: a stable pattern's state is that minimum; the uniform pattern's
symmetric state carries the load equally on every bottom disk (the period's symmetry) and is a
saddle, which scipy, nudged off it, leaves for a lower enthalpy: diagonal contacts alone (the
rows exactly touching along x carry nothing) form a rhombic network, a mechanism that the load
collapses.
"""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from granforce.config import parse_config
from granforce.config.composed import composed_scene_from_config
from granforce.dem.composed.static import static_state
from granforce.dem.geometry.boundary import BOTTOM
from tests.conftest import run_cli
from tests.energy_reference import energy_and_gradient, minimise, wall_force

LOAD = 0.05
COLUMNS = 4


def _cfg(**scene):
    base = {"lattice": {"rows": 3, "columns": COLUMNS}, "boundary": {"x": "periodic", "top": "load"}, "load": LOAD}
    base.update(scene)
    return parse_config(yaml.safe_dump({"scene": base}), "lattice.yaml")


def _reference(scene, k):
    return dict(radius=scene.radius, k=k, law="hertz", periodic=True, width=scene.width, load=LOAD)


def test_the_static_lattice_is_the_vibration_lattices_sites():
    cfg = _cfg()
    assert not cfg.scene.is_vibration and cfg.scene.is_composed
    scene = composed_scene_from_config(cfg)
    assert scene.n == 12 and scene.width == COLUMNS
    x, y = scene.positions[0::2], scene.positions[1::2]
    # rows at sqrt(3)/2 apart from y = 1/2, the odd row shifted by half a spacing, radius 1/2
    assert np.allclose(np.sort(np.unique(np.round(y, 12))), 0.5 + np.arange(3) * np.sqrt(3) / 2, atol=1e-12)
    assert np.allclose(scene.radius, 0.5)
    odd = np.isclose(y, 0.5 + np.sqrt(3) / 2)
    assert np.allclose(np.sort(x[odd]), np.arange(COLUMNS) + 0.5)
    assert np.allclose(np.sort(x[~odd & np.isclose(y, 0.5)]), np.arange(COLUMNS))


def test_a_stable_pattern_is_scipys_energy_minimum():
    cfg = _cfg()
    scene = composed_scene_from_config(cfg)
    k = np.where(np.arange(12) % 2 == 1, cfg.scene.k_ratio, 1.0)
    state = static_state(scene, k)
    assert state.converged, state.reason
    ref = _reference(scene, k)
    q0 = np.append(scene.positions, float(np.max(scene.positions[1::2] + scene.radius)))
    q, grad = minimise(q0, **ref)
    assert grad < 1e-12
    ours = state.wall_forces(BOTTOM)[scene.bottom] / LOAD
    theirs = wall_force(q, scene.radius, k, "hertz", "bottom")[scene.bottom] / LOAD
    assert abs(ours.sum() - 1.0) < 1e-10   # the floor carries the load
    assert np.max(np.abs(ours - theirs)) < 1e-9   # measured 3e-16


def test_the_uniform_lattice_is_a_saddle_that_scipy_leaves():
    cfg = _cfg()
    scene = composed_scene_from_config(cfg)
    k = np.ones(12)
    state = static_state(scene, k)
    assert not state.converged and "saddle" in state.reason
    floor = state.wall_forces(BOTTOM)[scene.bottom] / LOAD
    assert np.max(np.abs(floor - 1.0 / COLUMNS)) < 1e-9   # the period's symmetry: each column's share
    ref = _reference(scene, k)
    e_saddle, g = energy_and_gradient(state.q, **ref)
    assert np.max(np.abs(g)) < 1e-10   # an equilibrium of the independent energy too
    nudge = 1e-4 * np.random.default_rng(1).standard_normal(state.q.size)
    nudge[-1] = 0.0
    q, _ = minimise(state.q + nudge, **ref)
    assert energy_and_gradient(q, **ref)[0] < e_saddle - 1e-8   # measured 3.0e-8 lower


@pytest.mark.parametrize("scene, words", [
    ({"boundary": {"x": "walls", "top": "load"}}, "tile a period"),
    ({"rows": [3, 2, 3]}, "scene.rows belongs to the paper's lattice"),
    ({"lattice": {"rows": 3, "columns": 4, "spacing": 0.2}}, "spacing is the vibration scene's length unit"),
])
def test_what_the_static_lattice_refuses(tmp_path, capsys, scene, words):
    base = {"lattice": {"rows": 3, "columns": COLUMNS}, "boundary": {"x": "periodic", "top": "load"}, "load": LOAD}
    base.update(scene)
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump({"scene": base}))
    assert run_cli(["simulate", str(path), "--genome", "0" * 12, "--json"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and "c.yaml" in err[0]


def test_the_vibration_scene_keeps_its_bundle():
    cfg = parse_config(yaml.safe_dump({"scene": {"lattice": {"rows": 5, "columns": 6, "spacing": 0.1},
                                                 "boundary": {"x": "periodic", "top": "fixed"},
                                                 "contact": "harmonic", "pair_stiffness": "equal_same",
                                                 "compression": 0.1}}), "nand.yaml")
    assert cfg.scene.is_vibration and cfg.scene.disk_file is None
