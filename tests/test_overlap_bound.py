"""The contact law's range (docs/solver.md, "The contact law's range"): every solved state reports
its largest overlap, a state past OVERLAP_BOUND is no value to a search, and a load that no
equilibrium can carry within the range is refused before anything is solved."""
from __future__ import annotations

import json
import math

import h5py
import numpy as np
import pytest

import granforce
from granforce.dem.disks import disk_scene, parse_disks
from granforce.dem.scene import Scene, lattice_scene, paper_scene
from granforce.dem.solve import OVERLAP_BOUND, overlap_floor, overlap_max
from granforce.design.evaluate import simulate_genomes, sweep_load
from granforce.errors import UserError
from tests.conftest import ROOT, read_published, run_cli

C_STAR = "00100011001010100110001"
R = 0.5


def independent_overlap(scene, q) -> float:
    """The largest overlap of one state, pair by pair in plain Python (no numpy geometry)."""
    n = scene.n
    r = [float(v) for v in scene.radius]
    on = [i for i in range(n) if scene.active[i]]
    best = -math.inf
    for a in on:
        x, y = float(q[2 * a]), float(q[2 * a + 1])
        best = max(best, r[a] - x, x + r[a] - scene.width, r[a] - y, y + r[a] - float(q[2 * n]))
        for b in on:
            if b > a:
                best = max(best, r[a] + r[b] - math.hypot(float(q[2 * b]) - x, float(q[2 * b + 1]) - y))
    return best


def column(load: float, n: int = 3, width: float = 0.98) -> Scene:
    """n equal disks stacked straight up between side walls 0.98 D apart: every vertical contact
    carries the load, and the side walls hold the column straight (0.01 D each side)."""
    q0 = np.empty(2 * n + 1)
    q0[0:2 * n:2] = width / 2
    q0[1:2 * n:2] = R + np.arange(n)
    q0[2 * n] = float(n)
    return Scene((1,) * n, np.full(n, R), q0, np.ones(2 * n + 1), np.ones(n, bool), width, 3.0, load, np.array([0]))


def hertz_overlap(force: float, c: float) -> float:
    """F = c d^1.5, so d = (F / c)^(2/3)."""
    return (force / c) ** (2.0 / 3.0)


@pytest.mark.parametrize("genome,load", [("010", 0.01), ("000", 0.02), ("101", 0.05)])
def test_a_column_overlaps_as_the_hertz_law_says(genome, load):
    scene = column(load)
    r = granforce.solve(scene, genome)
    assert r.converged[0]
    k = [3.0 if b == "1" else 1.0 for b in genome]
    walls = [hertz_overlap(load, k[0] * math.sqrt(R)), hertz_overlap(load, k[2] * math.sqrt(R))]
    pairs = [hertz_overlap(load, k[a] * k[a + 1] / (k[a] + k[a + 1]) * math.sqrt(R / 2)) for a in (0, 1)]
    expected = max(walls + pairs + [0.01])
    assert abs(r.overlap_max[0] - expected) < 1e-12
    assert r.past_law[0] == (expected > OVERLAP_BOUND)
    assert r.usable[0] == (expected <= OVERLAP_BOUND)


def test_one_disk_meets_the_refusal_s_floor_and_a_heavier_load_is_refused():
    # one stiff disk between the floor and the top wall carries the load on each: the floor of
    # any equilibrium's overlap is reached exactly
    one = column(0.1, n=1)
    r = granforce.solve(one, "1")
    exact = hertz_overlap(0.1, 3.0 * math.sqrt(R))
    assert abs(r.overlap_max[0] - exact) < 1e-12
    assert abs(overlap_floor(one, 3.0) - exact) < 1e-15
    assert not r.past_law[0]
    heavy = column(0.3, n=1)   # (0.3 / (3 sqrt 0.5))^(2/3) = 0.271 D
    with pytest.raises(UserError, match=r"load 0\.3 .*at least 0\.271 D"):
        granforce.solve(heavy, "0")


def test_the_paper_s_states_at_its_load_are_far_inside_the_range():
    genomes, published = read_published("O0")
    sample = genomes[::50]
    scene = paper_scene()
    sim = simulate_genomes(scene, sample)
    r = sim.result
    for row in range(0, len(sample), 10):
        assert abs(r.overlap_max[row] - independent_overlap(scene, r.q[row])) < 1e-14
    # all 15,000 published patterns: 0.0215 to 0.0419 D (docs/solver.md)
    assert 0.02 < r.overlap_max.min() and r.overlap_max.max() < 0.045
    assert not r.past_law.any() and (r.usable == r.converged).all() and sim.converged.all()
    np.testing.assert_allclose(sim.objectives[:, 0], published[::50], atol=2e-8)
    assert sim.reason(0) is None


def test_a_crushed_paper_scene_is_no_value_to_a_search():
    from granforce.config import load_config, problem_from_config

    scene = paper_scene(0.5)
    genomes = [C_STAR, "0" * 23, "1" * 23]
    sim = simulate_genomes(scene, genomes)
    assert sim.result.converged.all()           # the model's equilibrium is found ...
    assert (sim.result.overlap_max > OVERLAP_BOUND).all() and sim.past_law.all()
    assert not sim.converged.any() and np.isnan(sim.objectives).all()   # ... and is no value
    assert "past the Hertz law's range" in sim.reason(0)
    cfg, _ = load_config(ROOT / "configs" / "feasibility.yaml")
    cfg = cfg.model_copy(update={"scene": cfg.scene.model_copy(update={"load": 0.5})})
    prob = problem_from_config(cfg)
    values, usable = prob.evaluator(np.array([[int(b) for b in g] for g in genomes], np.uint8))
    assert not usable.any()


def test_a_random_search_on_a_crushed_scene_finds_no_value(tmp_path):
    from granforce.config import load_config
    from granforce.pipeline.evolve import random_search

    path = tmp_path / "crushed.yaml"
    path.write_text((ROOT / "configs" / "feasibility.yaml").read_text().replace("load: 0.01", "load: 0.5"))
    cfg, text = load_config(path)
    with pytest.raises(UserError, match="no random genome converged"):
        random_search(cfg, text, seed=1, n=3)


def test_the_issue_s_load_is_refused_before_any_solve(tmp_path, capsys):
    path = tmp_path / "load5.yaml"
    path.write_text((ROOT / "configs" / "feasibility.yaml").read_text().replace("load: 0.01", "load: 5"))
    assert run_cli(["simulate", str(path), "--genome", "C*"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "load 5 " in err[0] and "0.15 D" in err[0]
    # all 23 disks stiff, each on the wall: (5 / (23 * 3 * sqrt 0.5))^(2/3) = 0.219 D
    assert "at least 0.219 D" in err[0]
    with pytest.raises(UserError, match="load 5 "):
        sweep_load(paper_scene(), C_STAR, np.array([0.01, 5.0]))


def _perturbed(scene, rng, spread=0.08):
    q = scene.q0.copy()
    q[:-1] += spread * rng.standard_normal(q.size - 1)
    return q


@pytest.mark.parametrize("rows,vacancies,poly", [((5, 4, 5, 4, 5), (), 0.0), ((5, 4, 5, 4, 5), (7, 16), 0.05),
                                                 (tuple(10 if r % 2 == 0 else 9 for r in range(11)), (3, 50), 0.03)])
def test_overlap_max_is_every_pair_and_wall_of_the_active_disks(rows, vacancies, poly):
    """Both ways overlap_max computes (all pairs at once up to 64 disks, a k-d tree a state above)
    against the plain loop, on perturbed states; a vacancy's disk is put on top of a neighbour,
    and its overlap must not count."""
    scene = lattice_scene(rows=rows, vacancies=vacancies, polydispersity=poly, seed=3)
    rng = np.random.default_rng(7)
    q = np.stack([_perturbed(scene, rng) for _ in range(5)])
    for v in vacancies:
        q[:, 2 * v:2 * v + 2] = q[:, 2 * (v + 1):2 * (v + 1) + 2]
    got = overlap_max(scene, q)
    for row in range(q.shape[0]):
        assert abs(got[row] - independent_overlap(scene, q[row])) < 1e-14
    q[1, 3] = np.nan
    assert np.isnan(overlap_max(scene, q)[1])


def test_a_large_packing_and_a_disk_file_report_their_overlaps():
    big = lattice_scene(rows=tuple(10 if r % 2 == 0 else 9 for r in range(11)), load=0.02)
    r = granforce.solve(big, ["0" * big.n])
    assert big.n >= 100 and r.converged[0]
    assert abs(r.overlap_max[0] - independent_overlap(big, r.q[0])) < 1e-14 and not r.past_law[0]
    # three floor disks and two resting in their notches (radii 0.4 to 0.6 D), moduli of their own
    text = ("# width 3\nx,y,radius,stiffness\n0.4,0.4,0.4,1\n1.5,0.6,0.6,2\n2.6,0.4,0.4,1\n"
            "0.628069,1.270623,0.5,1\n2.352388,1.213135,0.45,1.5\n")
    disks = disk_scene(parse_disks(text), 3.0, load=0.002)
    r = granforce.solve(disks, ["01010"])
    assert r.converged[0]
    assert abs(r.overlap_max[0] - independent_overlap(disks, r.q[0])) < 1e-14


def test_a_sweep_keeps_its_values_and_reports_each_step_s_overlap(tmp_path):
    sweep = sweep_load(paper_scene(), C_STAR, np.array([0.01, 0.2]))
    assert sweep.converged.all() and np.isfinite(sweep.forces).all()
    assert sweep.overlap_max[0] < 0.045 < OVERLAP_BOUND < sweep.overlap_max[1]
    cfg = tmp_path / "sweep.yaml"
    cfg.write_text("scene: {load: {start: 0.01, stop: 0.2, count: 2}}\n")
    out = tmp_path / "sweep.h5"
    assert run_cli(["simulate", str(cfg), "--genome", "C*", "--out", str(out)]) == 0
    with h5py.File(out) as h5:
        np.testing.assert_allclose(h5["overlap_max"][()], sweep.overlap_max, rtol=0, atol=1e-12)
        assert h5["overlap_max"].attrs["bound"] == OVERLAP_BOUND


def test_simulate_s_file_json_and_table_carry_the_flag(tmp_path, capsys):
    path = tmp_path / "crushed.yaml"
    path.write_text((ROOT / "configs" / "feasibility.yaml").read_text().replace("load: 0.01", "load: 0.5"))
    out = tmp_path / "one.h5"
    assert run_cli(["simulate", str(path), "--genome", "C*", "--out", str(out), "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["overlap_max"] > OVERLAP_BOUND and payload["past_contact_law"]
    assert not payload["converged"] and "past the Hertz law's range" in payload["reason"]
    with h5py.File(out) as h5:
        assert abs(h5["overlap_max"][0] - payload["overlap_max"]) < 1e-15
        assert h5["overlap_max"].attrs["bound"] == OVERLAP_BOUND and np.isnan(h5["objectives"][0, 0])
        assert "overlap_max" in h5.attrs["main_table"].split(",")
    assert run_cli(["simulate", str(path), "--genome", "C*"]) == 0
    table = capsys.readouterr().out
    assert "past the Hertz law's range" in table and "largest overlap" in table
    ok = tmp_path / "ok.h5"
    assert run_cli(["simulate", str(ROOT / "configs" / "feasibility.yaml"), "--genome", "C*", "--json",
                    "--out", str(ok)]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["overlap_max"] < 0.045 and not payload["past_contact_law"] and payload["converged"]
    with h5py.File(ok) as h5:
        assert abs(h5["overlap_max"][0] - payload["overlap_max"]) < 1e-15
