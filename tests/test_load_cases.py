"""Load cases: each genome solved once per case; mirrored cases give mirrored results; point
loads balance the contact forces. The point-load tests run once the DEM kernels carry point
loads (branch i14s); until then the solver refuses them and these tests skip."""
from __future__ import annotations

import json

import numpy as np
import pytest

import granforce
from granforce.config import case_scenes, objective_specs, parse_config
from granforce.dem.geometry.network import contact_list
from granforce.genome import mirror_genome
from tests.conftest import ROOT, run_cli

ROUTER = ROOT / "configs" / "router.yaml"
C_STAR = "00100011001010100110001"


def _points_supported() -> bool:
    scene = granforce.paper_scene(0.002).with_loads(0.002, {18: (0.0, -0.002)})
    try:
        granforce.solve(scene, "0" * 23, granforce.SolverSettings(max_steps=10, probe=False))
    except NotImplementedError:
        return False
    return True


points = pytest.mark.skipif(not _points_supported(), reason="point loads not yet in the DEM kernels (i14s)")


def test_mirrored_enumeration_is_the_mirror_scene_solved(monkeypatch):
    """Every pattern of a small scene solved directly (no mirror pairs): the mirror image of
    the table (pattern i read off pattern mirror(i), every column at the mirrored particle) is
    the table again, as the scene is its own mirror image."""
    import granforce.design.exhaustive as en

    cfg = parse_config("scene: {rows: [3, 2, 3]}\nobjectives: [{name: a, kind: contact, particles: [1, 4]}]\n")
    scene = case_scenes(cfg)[0]
    monkeypatch.setattr(en, "mirror_symmetric", lambda s: False)
    spec, = objective_specs(cfg)
    enum = en.enumerate_patterns(scene, columns=en.columns_needed([spec], scene.rows))
    assert enum.solved == 256 and set(enum.extra) == {"contact_max_1", "contact_max_3", "contact_max_4",
                                                      "contact_max_5"}
    twin = en.mirrored_enumeration(enum)
    np.testing.assert_allclose(twin.forces, enum.forces, atol=1e-9)
    for key in enum.extra:
        np.testing.assert_allclose(twin.extra[key], enum.extra[key], atol=1e-9)
    assert en.mirror_cases(scene, scene)


def test_router_config_builds_two_mirrored_cases():
    from granforce.design.exhaustive import mirror_cases, mirror_symmetric

    cfg = parse_config(ROUTER.read_text())
    left, right = case_scenes(cfg)
    assert left.f_in == pytest.approx(0.004) and right.f_in == pytest.approx(0.004)
    assert not mirror_symmetric(left) and mirror_cases(left, right)
    a, b = objective_specs(cfg)
    assert (a.case, a.particles, b.case, b.particles) == (0, (4,), 1, (0,))


@points
def test_mirrored_load_cases_give_mirrored_results(capsys):
    rows = (5, 4, 5, 4, 5)
    genomes = [C_STAR, "10110011101001011100010", "01100101101110010011011"]
    cfg = parse_config(ROUTER.read_text())
    left, right = case_scenes(cfg)
    a = granforce.solve(left, genomes)
    b = granforce.solve(right, [mirror_genome(g, rows) for g in genomes])
    assert a.converged.all() and b.converged.all()
    np.testing.assert_allclose(a.forces, b.forces[:, ::-1], atol=1e-9)
    assert run_cli(["simulate", str(ROUTER), "--genome", C_STAR, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["cases"]) == {"left", "right"} and out["forces"] == out["cases"]["left"]["forces"]
    np.testing.assert_allclose(out["cases"]["left"]["forces"], a.forces[0], atol=1e-12)


@points
def test_force_balance_with_a_point_load():
    cfg = parse_config(ROUTER.read_text())
    left, _ = case_scenes(cfg)
    g = np.array([[int(c) for c in C_STAR]], np.uint8)
    r = granforce.solve(left, g)
    assert r.converged[0]
    contacts, loads = contact_list(left, g, r.q)
    net = np.zeros((23, 2))
    np.add.at(net, contacts.i, -contacts.force[:, None] * contacts.normal)
    inner = contacts.j >= 0
    np.add.at(net, contacts.j[inner], contacts.force[inner, None] * contacts.normal[inner])
    net += left.points / left.f_in
    assert np.abs(net).max() < 1e-9
    # the bottom wall carries the top load and the press: F_i
    assert loads.wall("bottom")[0].sum() == pytest.approx(1.0, abs=1e-9)
