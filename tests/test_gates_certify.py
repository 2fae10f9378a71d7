"""Gates on the paper's scene, certified (docs/gates.md; granforce.pipeline.gates_certify), on a
small lattice (rows [3, 2, 3], 2^8 patterns): the certified best margin of every gate at every
bottom disk equals a brute-force loop that solves every pattern in every case with
granforce.dem.solve.solve itself, AFPO reaches those optima, the mirror-read case equals its
direct solve, a killed enumeration resumes, and what is not served is refused in one line."""
from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from granforce.config import load_config
from granforce.dem.scene import lattice_scene
from granforce.dem.solve import solve
from granforce.errors import UserError

ROWS = (3, 2, 3)
LOAD, PRESS = 0.01, 0.002
INPUTS = (6, 8)        # the top corners, mirror images of each other (1-based)
# written out here, not read from the code: the output of cases 00, 01, 10, 11 ("01" = the
# first input off, the second on)
TRUTH = {"AND": (0, 0, 0, 1), "OR": (0, 1, 1, 1), "XOR": (0, 1, 1, 0), "NAND": (1, 1, 1, 0),
         "NOR": (1, 0, 0, 0), "XNOR": (1, 0, 0, 1)}
CASES = ("00", "01", "10", "11")

CONFIG = f"""
scene: {{rows: [3, 2, 3], k_ratio: 3.0, load: {LOAD}}}
design: {{stiffness: binary}}
inputs: {{particles: [{INPUTS[0]}, {INPUTS[1]}], encoding: press, off: 0.0, on: {PRESS}}}
objectives:
""" + "".join(f"  - {{name: {g}, kind: gate, truth: {g}, output: {{particle: 2, wall: bottom}}, measure: margin}}\n"
              for g in TRUTH) + "afpo: {population: 10, generations: 40, mutation_rate: 0.1, seed: 1}\n"


def _case_scene(case: str):
    base = lattice_scene(ROWS, 3.0, LOAD)
    points = {p - 1: (0.0, -PRESS) for bit, p in zip(case, INPUTS) if bit == "1"}
    return base.with_loads(LOAD, points) if points else base


@pytest.fixture(scope="module")
def brute():
    """Every pattern's floor forces (256, 4 cases, 3 disks) in k_soft D^2, solved directly."""
    genomes = np.array(list(itertools.product((0, 1), repeat=8)), dtype=np.uint8)[:, ::-1]  # index bit p = particle p
    forces = np.empty((256, 4, 3))
    ok = np.ones(256, bool)
    for c, case in enumerate(CASES):
        scene = _case_scene(case)
        r = solve(scene, genomes)
        assert r.f_in == pytest.approx(LOAD + PRESS * case.count("1"), abs=1e-15)
        forces[:, c] = r.forces * (LOAD + PRESS * case.count("1"))
        ok &= r.usable
    return genomes, forces, ok


def _margin(outs: np.ndarray, truth) -> np.ndarray:
    on = np.array(truth) == 1
    return np.abs(outs)[:, on].min(axis=1) - np.abs(outs)[:, ~on].max(axis=1)


@pytest.fixture(scope="module")
def certified(tmp_path_factory):
    from granforce.pipeline.gates_certify import run

    folder = tmp_path_factory.mktemp("certify")
    config = folder / "gates.yaml"
    config.write_text(CONFIG)
    summary = run(config, folder / "out", seeds=(1, 2, 3), evaluations=200, quiet=True, gradient_evaluations=80)
    assert json.loads((folder / "out" / "summary.json").read_text())["gates"] == summary["gates"]
    assert not (folder / "out" / "enumerate.h5.progress").exists()
    return config, summary


def test_best_margins_equal_brute_force(brute, certified):
    genomes, forces, ok = brute
    assert ok.all()
    _, summary = certified
    for gate, truth in TRUTH.items():
        for disk in (1, 2, 3):
            m = _margin(forces[:, :, disk - 1], truth)
            got = summary["gates"][gate]["outputs"][str(disk)]
            assert got["margin"] == pytest.approx(m.max(), abs=1e-9), (gate, disk)
            assert got["positive"] == int((m > 0).sum())
            assert got["possible"] == bool(m.max() > 0)
            # the certified pattern is one of the brute-force best
            at = int(got["genome"][::-1], 2)
            assert m[at] == pytest.approx(m.max(), abs=1e-9)
        best = max(_margin(forces[:, :, d], truth).max() for d in range(3))
        assert summary["gates"][gate]["possible"] == bool(best > 0)
    assert summary["impossible"] == [g for g, t in TRUTH.items()
                                     if max(_margin(forces[:, :, d], t).max() for d in range(3)) <= 0]
    assert summary["cases"]["01"]["solved"] == 0 and summary["cases"]["01"]["read_off"] == "10"


def test_a_best_that_md_moves_gives_way_to_the_next(tmp_path, brute):
    """Where the enumeration's table holds another state than md's for its best pattern (as the
    2^23 run found for XOR at disk 1: 2e-4 apart), the certified best is the best after md, over
    every pattern, not over the patterns md happened to re-solve: the table's best is raised
    here above every other, md (the brute-force solves) says otherwise, and the certified margin
    is the brute-force best."""
    from dataclasses import replace as dc_replace

    from granforce.pipeline.gates_certify import case_tables, certify_gates, load_problem

    genomes, forces, ok = brute
    config = tmp_path / "gates.yaml"
    config.write_text(CONFIG)
    _, _, problem = load_problem(config)
    tables, _ = case_tables(problem)
    truth = TRUTH["AND"]
    m = _margin(forces[:, :, 1], truth)
    worst = int(np.argmin(m))
    # the worst pattern's state in case 11, as a table that went to another state would hold it
    raised = tables["11"].forces.copy()
    raised[worst, 1] += 1.0
    tables = {**tables, "11": dc_replace(tables["11"], forces=raised)}

    def md(indices):
        return forces[indices], ok[indices]

    got = certify_gates(problem, tables, gates=("AND",), md=md)["gates"]["AND"]["outputs"]["2"]
    assert got["margin"] == pytest.approx(m.max(), abs=1e-12)
    assert got["default_margin"] == pytest.approx(m.max(), abs=1e-9)
    # the raised case-11 force, 1.0 F_i with F_i = 0.014 there, is the table's error md undid
    assert got["md_max_difference"] == pytest.approx(1.0 * (LOAD + 2 * PRESS), abs=1e-12) and got["candidates"] >= 2


def test_afpo_reaches_each_optimum(certified):
    _, summary = certified
    for gate in TRUTH:
        a = summary["afpo"][gate]
        assert a["optimum"] == summary["gates"][gate]["best"]["margin"]
        steps = [r["evaluations_to_optimum"] for r in a["seeds"]]
        assert a["reached"] >= 1 and any(s is not None and s <= 200 for s in steps), (gate, steps)
        for r in a["seeds"]:
            assert r["evaluations"] <= 200 and r["best"] <= a["optimum"] + 1e-9


def test_the_gradient_design_reaches_each_optimum(certified, brute):
    """The pattern gradient design of a press gate (greedy flips ranked by the margin's
    first-order model over the four cases, granforce.design.gate_gradient), as the certifier
    runs it to each optimum: some seed reaches the brute-force best of every gate at its best
    disk within 80 evaluations, adjoints counted (measured: 5-60), and every seed's best is a
    real pattern's margin."""
    genomes, forces, _ = brute
    _, summary = certified
    for gate, truth in TRUTH.items():
        g = summary["gradient"][gate]
        disk = g["particle"]
        assert g["optimum"] == summary["gates"][gate]["best"]["margin"]
        assert g["optimum"] == pytest.approx(_margin(forces[:, :, disk - 1], truth).max(), abs=1e-9)
        assert g["reached"] >= 1, (gate, g["seeds"])
        for r in g["seeds"]:
            at = int(r["genome"][::-1], 2)
            assert r["best"] == pytest.approx(_margin(forces[at:at + 1, :, disk - 1], truth)[0], abs=1e-9)
            assert r["evaluations"] <= 80 and r["evaluations_to_best"] <= r["evaluations"]


def _symmetric(genomes: np.ndarray) -> np.ndarray:
    """Which rows of (m, 8) are their own mirror image on rows [3, 2, 3] (written out here)."""
    image = genomes[:, [2, 1, 0, 4, 3, 7, 6, 5]]
    return (image == genomes).all(axis=1)


def test_mirror_searches_reach_the_symmetric_optima(certified, brute):
    """Where a gate's optimum is its own mirror image (AND and OR at disk 2 on this lattice), the
    searches over mirror-symmetric patterns run beside the others; each seed's best is a
    symmetric pattern's brute-force margin and some seed reaches the optimum."""
    genomes, forces, _ = brute
    _, summary = certified
    for name in ("afpo_mirror", "gradient_mirror"):
        assert set(summary[name]) == {"AND", "OR"}
        for gate, g in summary[name].items():
            disk = g["particle"]
            assert g["mirror"] and g["reached"] >= 1
            for r in g["seeds"]:
                bits = np.array([[int(c) for c in r["genome"]]], np.uint8)
                assert _symmetric(bits)[0]
                at = int(r["genome"][::-1], 2)
                assert r["best"] == pytest.approx(_margin(forces[at:at + 1, :, disk - 1], TRUTH[gate])[0], abs=1e-9)


def test_a_search_of_a_space_smaller_than_its_budget_ends(certified, brute):
    """A mirror AFPO on this lattice has 5 orbit genes, 32 patterns: given 1,000 evaluations it
    ends having solved at most those 32, not waiting for patterns that do not exist, its best
    the brute-force best over the symmetric patterns."""
    from granforce.pipeline.gates_certify import afpo_to_optimum, load_problem

    genomes, forces, _ = brute
    config, _ = certified
    cfg, _, problem = load_problem(config)
    r = afpo_to_optimum(cfg, problem, "AND", 2, None, [1], 1000, mirror=True)["seeds"][0]
    assert r["evaluations"] <= 32
    best = _margin(forces[_symmetric(genomes), :, 1], TRUTH["AND"]).max()
    assert r["best"] == pytest.approx(best, abs=1e-9)


def test_evolve_runs_the_gradient_design_of_a_press_gate(tmp_path, brute):
    from granforce.pipeline.gates import run_seed

    _, forces, _ = brute
    config = tmp_path / "gates.yaml"
    config.write_text(CONFIG)
    cfg, text = load_config(config)
    runs = [run_seed(cfg, text, seed, "gradient", "AND", 100) for seed in (1, 2, 3)]
    assert max(r["best"]["objectives"]["AND"] for r in runs) == pytest.approx(_margin(forces[:, :, 1],
                                                                                      TRUTH["AND"]).max(), abs=1e-9)
    assert all(r["evaluations"] <= 100 and r["evaluations_to_best"] <= r["evaluations"] for r in runs)


def test_afpo_of_evolve_reaches_the_optimum(tmp_path, brute):
    """The search `granforce evolve CONFIG --objective AND` runs (granforce.pipeline.gates.run_seed)."""
    from granforce.pipeline.gates import run_seed

    _, forces, _ = brute
    config = tmp_path / "gates.yaml"
    config.write_text(CONFIG)
    cfg, text = load_config(config)
    for gate in ("AND", "XOR"):
        optimum = _margin(forces[:, :, 1], TRUTH[gate]).max()
        runs = [run_seed(cfg, text, seed, "afpo", gate, 200) for seed in (1, 2, 3)]
        best = max(r["best"]["objectives"][gate] for r in runs)
        assert best == pytest.approx(optimum, abs=1e-9), gate
        assert all(r["evaluations"] <= 200 for r in runs)
        assert set(runs[0]["best"]["objectives"]) == set(TRUTH)


def test_mirror_read_case_equals_direct_solve(tmp_path, brute):
    from granforce.pipeline.gates_certify import case_tables, load_problem

    genomes, forces, _ = brute
    config = tmp_path / "gates.yaml"
    config.write_text(CONFIG)
    _, _, problem = load_problem(config)
    tables, _ = case_tables(problem)
    assert tables["01"].solved == 0 and tables["10"].solved == 256
    read = tables["01"].forces * (LOAD + PRESS)
    np.testing.assert_allclose(read, forces[:, 1], rtol=0, atol=1e-9)
    assert tables["01"].converged.all()


def test_killed_enumeration_resumes(tmp_path):
    from granforce.pipeline.gates_certify import case_tables, load_problem

    config = tmp_path / "gates.yaml"
    config.write_text(CONFIG)
    _, text, problem = load_problem(config)
    whole, _ = case_tables(problem, chunk=32)
    out = tmp_path / "enumerate.h5"
    calls = [0]

    def stop(done, total):
        calls[0] += 1
        if calls[0] == 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        case_tables(problem, out, text, progress=stop, chunk=32)
    with pytest.raises(UserError, match="--resume"):
        case_tables(problem, out, text, chunk=32)
    again, store = case_tables(problem, out, text, resume=True)
    for c in CASES:
        np.testing.assert_array_equal(again[c].forces, whole[c].forces)
        np.testing.assert_array_equal(again[c].converged, whole[c].converged)
    store.remove()


def test_refusals(tmp_path):
    from granforce.pipeline.gates import run_seed
    from granforce.pipeline.gates_certify import run

    config = tmp_path / "gates.yaml"
    config.write_text(CONFIG)
    cfg, text = load_config(config)
    with pytest.raises(UserError, match="max-minutes"):
        run(config, tmp_path / "out", max_minutes=1e-9, quiet=True)
    for bad, key in ((CONFIG.replace("encoding: press, off: 0.0", "encoding: size, off: 0.0"), "design.stiffness"),
                     (CONFIG.replace("wall: bottom}", "wall: left}", 1), "objectives.0.output"),
                     (CONFIG + "constraints: {fixed: {1: stiff}}\n", "constraints")):
        (tmp_path / "bad.yaml").write_text(bad)
        with pytest.raises(UserError, match=key.replace(".", r"\.")) as exc:
            load_config(tmp_path / "bad.yaml")
        assert str(exc.value).count("\n") == 0, str(exc.value)
