"""enumerate, evolve and random-search on design configs, against brute force on a small
scene (rows 3, 2, 3: 256 patterns, each solved directly here)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from granforce.config import case_scenes, objective_specs, parse_config, pattern_constraints, solver_settings
from granforce.dem.geometry.network import particle_loads
from granforce.dem.solve import solve
from granforce.design.exhaustive import certify_optimum, columns_needed, enumerate_patterns, genomes_of, pareto_front
from tests.conftest import run_cli

SMALL = """
scene: {rows: [3, 2, 3]}
objectives:
  - {name: shield, kind: contact, particles: [5]}
  - {name: power, kind: count, of: soft}
"""


@pytest.fixture(scope="module")
def brute():
    """Every pattern of the small scene solved one by one, its contact report beside it."""
    scene = case_scenes(parse_config(SMALL))[0]
    g = genomes_of(np.arange(256), 8)
    r = solve(scene, g)
    assert r.converged.all()
    return scene, g, particle_loads(scene, g, r.q)


def _front(costs):
    """Brute-force non-dominated rows of a cost matrix (both columns minimised), one per point."""
    keep = []
    for i, c in enumerate(costs):
        if not any(np.all(o <= c) and np.any(o < c) for o in costs):
            if not any(np.array_equal(costs[k], c) for k in keep):
                keep.append(i)
    return sorted({tuple(costs[i]) for i in keep})


@pytest.mark.parametrize("constraints,allowed", [
    ("", lambda g: np.ones(len(g), bool)),
    ("constraints: {fixed: {5: soft}}", lambda g: g[:, 4] == 0),
    ("constraints: {bounds: [{kind: count, of: soft, min: 2, max: 5}]}",
     lambda g: ((g == 0).sum(1) >= 2) & ((g == 0).sum(1) <= 5)),
])
def test_contact_and_count_against_brute_force(brute, constraints, allowed):
    scene, g, loads = brute
    cfg = parse_config(SMALL + constraints)
    shield, power = objective_specs(cfg)
    enum = enumerate_patterns(scene, solver_settings(cfg), columns=columns_needed([shield]),
                              constraints=pattern_constraints(cfg))
    ok = allowed(g)
    # every stored column, mirror pairs included, is the direct solve's value
    np.testing.assert_allclose(enum.extra["contact_max_5"][ok], loads.contact_max[ok, 4], rtol=1e-9, atol=1e-12)
    assert np.all(np.isnan(enum.extra["contact_max_5"][~ok]))
    value = loads.contact_max[:, 4]
    cert = certify_optimum(scene, enum, shield)
    assert cert.value == pytest.approx(value[ok].min(), abs=1e-9)
    assert ok[int(np.sum(np.array(list(cert.genome), int) << np.arange(8)))]
    front = pareto_front(scene, [enum], [shield, power])
    soft = (g == 0).sum(axis=1)
    expect = _front(np.column_stack([np.round(value[ok], 8), soft[ok]]))
    got = sorted((round(p["objectives"]["shield"], 8), p["objectives"]["power"]) for p in front)
    assert got == [(a, int(b)) for a, b in expect]


def test_two_solved_objectives_front_against_brute_force(brute):
    scene, g, loads = brute
    cfg = parse_config("""
scene: {rows: [3, 2, 3]}
objectives:
  - {name: a, kind: contact, particles: [4], measure: sum}
  - {name: b, kind: force, particles: [3], sense: max}
""")
    a, b = objective_specs(cfg)
    enum = enumerate_patterns(scene, solver_settings(cfg), columns=columns_needed([a, b]))
    front = pareto_front(scene, [enum], [a, b])
    bottom3 = loads.wall("bottom")[:, 2]
    expect = _front(np.column_stack([np.round(loads.contact_sum[:, 3], 7), -np.round(bottom3, 7)]))
    got = sorted((round(p["objectives"]["a"], 7), -round(p["objectives"]["b"], 7)) for p in front)
    assert got == [tuple(e) for e in expect]


def test_enumerate_cli_json_shape(tmp_path, capsys):
    path = tmp_path / "small.yaml"
    path.write_text(SMALL + "constraints: {fixed: {5: soft}}\n")
    assert run_cli(["enumerate", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["allowed"] == 128 and out["solved"] == 128   # fixed 5 breaks the mirror symmetry
    assert out["optima"]["shield"]["sense"] == "min" and out["optima"]["shield"]["mirror"] is None
    assert out["optimum"]["genome"] == out["optima"]["shield"]["genome"]
    for p in out["front"]:
        assert set(p["objectives"]) == {"shield", "power"} and isinstance(p["objectives"]["power"], int)


DESIGN = SMALL + """
constraints:
  fixed: {5: soft}
  bounds: [{kind: count, of: soft, max: 4}, {kind: contact, particles: [2], max: 0.5}]
afpo: {population: 12, generations: 6}
"""


def test_evolve_and_random_search_designs_satisfy_the_constraints(tmp_path, capsys, brute):
    scene, g, loads = brute
    path = tmp_path / "design.yaml"
    path.write_text(DESIGN)
    assert run_cli(["evolve", str(path), "--seed", "3", "--json", "--out", str(tmp_path / "run.h5")]) == 0
    evo = json.loads(capsys.readouterr().out)
    assert run_cli(["random-search", str(path), "--n", "40", "--seed", "3", "--json"]) == 0
    rs = json.loads(capsys.readouterr().out)
    import h5py

    with h5py.File(tmp_path / "run.h5") as h5:
        population = h5["population/genomes"][:].reshape(-1, 8)
        archive = h5["archive/genomes"][:]
        front = h5["final/front_genomes"][:]
    # by construction: every genome bred or drawn holds the pattern constraints
    for rows in (population, archive):
        assert np.all(rows[:, 4] == 0) and np.all((rows == 0).sum(axis=1) <= 4)
    # reported designs also keep the value bound (checked on the brute-force solves)
    for bits in [evo["best"]["genome"], rs["best"]["genome"]] + ["".join(map(str, f)) for f in front]:
        i = int(np.sum(np.array(list(bits), int) << np.arange(8)))
        assert g[i, 4] == 0 and (g[i] == 0).sum() <= 4 and loads.contact_max[i, 1] <= 0.5


def test_evolve_two_objective_front(tmp_path, capsys, brute):
    scene, g, loads = brute
    path = tmp_path / "two.yaml"
    path.write_text(SMALL + "afpo: {population: 12, generations: 12}\n")
    assert run_cli(["evolve", str(path), "--seed", "2", "--json", "--out", str(tmp_path / "two.h5")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["hypervolume_reference"] == [1.0, 9.0]
    points = []
    for p in out["front"]:
        i = int(np.sum(np.array(list(p["genome"]), int) << np.arange(8)))
        assert p["objectives"]["shield"] == pytest.approx(loads.contact_max[i, 4], abs=1e-9)
        assert p["objectives"]["power"] == int((g[i] == 0).sum())
        points.append((p["objectives"]["shield"], p["objectives"]["power"]))
    # TOPSIS on this front, both objectives costs by their sense, weights in config order
    assert run_cli(["topsis", str(tmp_path / "two.h5"), "--weights", "0.3,0.7", "--json"]) == 0
    pick = json.loads(capsys.readouterr().out)
    x = np.array([[p["objectives"]["shield"], p["objectives"]["power"]] for p in out["front"]], float)
    v = x / np.sqrt((x ** 2).sum(axis=0)) * [0.3, 0.7]
    d_best = np.sqrt(((v - v.min(axis=0)) ** 2).sum(axis=1))
    d_worst = np.sqrt(((v - v.max(axis=0)) ** 2).sum(axis=1))
    assert pick["choice"]["genome"] == out["front"][int(np.argmax(d_worst / (d_best + d_worst)))]["genome"]
    # a staircase: power falls as the shield value rises, and its area is the reported one
    points.sort()
    assert all(b[1] < a[1] for a, b in zip(points, points[1:]))
    right = [q[0] for q in points[1:]] + [1.0]
    assert out["hypervolume"] == pytest.approx(sum((r - s) * (9 - c) for (s, c), r in zip(points, right)))
    # no evaluated genome dominates a front point (the brute-force values of the whole scene)
    soft = (g == 0).sum(axis=1)
    exact = _front(np.column_stack([np.round(loads.contact_max[:, 4], 8), soft]))
    for s, c in points:
        assert not any(e[0] < round(s, 8) - 1e-9 and e[1] <= c for e in exact if e[1] == c)


def test_stored_table_of_fewer_patterns_is_refused(tmp_path, capsys):
    limited = tmp_path / "limited.yaml"
    limited.write_text(SMALL + "constraints: {fixed: {5: soft}}\n")
    table = tmp_path / "limited.h5"
    assert run_cli(["enumerate", str(limited), "--out", str(table), "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    # the same constraints reuse it; a config that allows more patterns is refused
    assert run_cli(["enumerate", str(limited), "--forces", str(table), "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["optima"]["shield"]["value"] == pytest.approx(first["optima"]["shield"]["value"], abs=1e-12)
    free = tmp_path / "free.yaml"
    free.write_text(SMALL)
    assert run_cli(["enumerate", str(free), "--forces", str(table)]) == 2
    assert "exclude patterns this config allows" in capsys.readouterr().err
