"""evolve and random-search read each pattern's forces from an enumerate file's table instead of
solving it (`--forces`): the run must be the one the solver gives, and a table of another scene
or solver must be refused.

The enumeration solves one pattern of each mirror pair and stores the mirrored forces for the
other, so a table value is the solver's bit for bit for that one, and to round-off for its
mirror image (the solver is mirror-symmetric only to round-off)."""
from __future__ import annotations

import h5py
import numpy as np
import pytest

from tests.conftest import run_cli

SCENE = "scene: {rows: [4, 3, 4], k_ratio: 3.0, load: 0.01}\n"
OBJECTIVES = "objectives:\n  - {name: O, kind: force, particles: [2]}\n"
SHIELD = "objectives:\n  - {name: S, kind: contact, particles: [6], measure: max}\n"
AFPO = "afpo: {population: 16, generations: 12, seed: 1}\n"


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    d = tmp_path_factory.mktemp("table")
    # the table keeps the contact column of particle 6 beside the bottom-wall forces
    both = d / "both.yaml"
    both.write_text(SCENE + OBJECTIVES + SHIELD.replace("objectives:\n", "") + AFPO)
    assert run_cli(["enumerate", str(both), "--out", str(d / "e.h5"), "--json"]) == 0
    cfg = d / "small.yaml"
    cfg.write_text(SCENE + OBJECTIVES + AFPO)
    return d, cfg


def _datasets(path) -> dict:
    out = {}
    with h5py.File(path, "r") as h5:
        h5.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
        attrs = dict(h5.attrs)
    return out, attrs


def _same_run(solved, looked_up) -> None:
    a, attrs_a = _datasets(solved)
    b, attrs_b = _datasets(looked_up)
    assert sorted(a) == sorted(b)
    for name in a:
        if a[name].dtype.kind == "f":
            np.testing.assert_allclose(b[name], a[name], rtol=1e-12, atol=0, err_msg=name)
        else:
            assert np.array_equal(a[name], b[name]), name   # genomes, ages, ids, parents: the same search
    assert "values_from" not in attrs_a and "e.h5" in attrs_b["values_from"]


def test_table_values_are_the_solvers(table):
    import granforce
    from granforce.design.exhaustive import canonical_indices, genomes_of
    from granforce.io.enumerate_h5 import read_forces

    d, _ = table
    enum = read_forces(d / "e.h5", (4, 3, 4))
    scene = granforce.lattice_scene(rows=(4, 3, 4), k_ratio=3.0, load=0.01)
    canon = canonical_indices(11, (4, 3, 4))
    others = np.setdiff1d(np.arange(2048), canon)
    direct = granforce.solve(scene, genomes_of(np.arange(2048), 11))
    assert np.array_equal(enum.converged, direct.converged)
    assert np.array_equal(enum.forces[canon], direct.forces[canon])
    np.testing.assert_allclose(enum.forces[others], direct.forces[others], rtol=1e-12, atol=1e-15)


def test_evolve_from_the_table_is_the_solved_run(table, tmp_path):
    # particle 2's force has no mirror twin among the other patterns' values, so nothing ties to
    # round-off and the search takes the same path, genome for genome
    d, cfg = table
    assert run_cli(["evolve", str(cfg), "--out", str(tmp_path / "solved.h5"), "--json"]) == 0
    assert run_cli(["evolve", str(cfg), "--out", str(tmp_path / "table.h5"), "--forces", str(d / "e.h5"),
                    "--json"]) == 0
    _same_run(tmp_path / "solved.h5", tmp_path / "table.h5")


def test_a_contact_objective_reads_its_column(table, tmp_path):
    # particle 6 sits on the mirror axis: a pattern and its mirror image tie, exactly in the table
    # and to round-off in the solver, so the two searches may part; every value read must still
    # be the solver's
    import granforce
    from granforce.config import load_config, objective_specs
    from granforce.design.evaluate import simulate_genomes

    d, _ = table
    cfg = tmp_path / "shield.yaml"
    cfg.write_text(SCENE + SHIELD + AFPO)
    assert run_cli(["evolve", str(cfg), "--out", str(tmp_path / "table.h5"), "--forces", str(d / "e.h5"),
                    "--json"]) == 0
    with h5py.File(tmp_path / "table.h5", "r") as h5:
        genomes, values = h5["archive/genomes"][()], h5["archive/objectives"][()]
    config, _ = load_config(cfg)
    scene = granforce.lattice_scene(rows=(4, 3, 4), k_ratio=3.0, load=0.01)
    solved = simulate_genomes(scene, genomes, specs=objective_specs(config)).objectives
    assert len(genomes) > 100
    np.testing.assert_allclose(values, solved, rtol=1e-12, atol=0)


def test_random_search_from_the_table_is_the_solved_sample(table, tmp_path):
    d, cfg = table
    assert run_cli(["random-search", str(cfg), "--n", "300", "--out", str(tmp_path / "solved.h5"), "--json"]) == 0
    assert run_cli(["random-search", str(cfg), "--n", "300", "--out", str(tmp_path / "table.h5"),
                    "--forces", str(d / "e.h5"), "--json"]) == 0
    _same_run(tmp_path / "solved.h5", tmp_path / "table.h5")


@pytest.mark.parametrize("config, words", [
    (SCENE.replace("3.0", "2.0") + OBJECTIVES + AFPO, "another scene"),
    (SCENE + "solver: {tol: 1.0e-10}\n" + OBJECTIVES + AFPO, "other solver settings"),
    (SCENE + SHIELD.replace("[6]", "[7]") + AFPO, "holds no column contact_max_7"),
])
def test_a_table_that_would_give_other_values_is_refused(table, tmp_path, capsys, config, words):
    d, _ = table
    cfg = tmp_path / "other.yaml"
    cfg.write_text(config)
    out = tmp_path / "run.h5"
    capsys.readouterr()
    assert run_cli(["evolve", str(cfg), "--out", str(out), "--forces", str(d / "e.h5")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err and "e.h5" in err
    assert not out.exists()


def test_not_an_enumerate_file_is_refused(table, tmp_path, capsys):
    d, cfg = table
    assert run_cli(["random-search", str(cfg), "--n", "20", "--out", str(tmp_path / "rs.h5"), "--json"]) == 0
    capsys.readouterr()
    for given, words in ((tmp_path / "rs.h5", "not an enumerate file"), (tmp_path / "missing.h5", "no such file")):
        assert run_cli(["random-search", str(cfg), "--n", "20", "--forces", str(given)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and words in err and str(given) in err


def test_a_vibration_search_refuses_a_table(table, capsys):
    """A table holds soft/stiff patterns; a vibration design is stiffnesses and inputs."""
    from tests.conftest import ROOT

    d, _ = table
    for cmd in (["evolve"], ["random-search", "--n", "5"]):
        assert run_cli([cmd[0], str(ROOT / "configs" / "nand.yaml"), *cmd[1:], "--forces", str(d / "e.h5")]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "vibration scene" in err and "e.h5" in err


def test_the_enumeration_bar_draws_before_its_total_is_known():
    # the first chunk of 2^23 patterns takes minutes, and the bar is drawn before it ends
    from granforce.cli.enumerate_patterns import progress_bar

    bar = progress_bar()
    task = bar.add_task("solve", total=None, count="")
    list(bar.get_renderables())
    bar.update(task, completed=3, total=10, count="3/10")
    list(bar.get_renderables())


def test_enumerate_certifies_an_objective_of_the_second_load_case(tmp_path, capsys):
    # the md re-solve of the certificate solves that case alone: the objective's case index
    # must then be 0 (the router crashed here after all 2^23 solves)
    import json

    cfg = tmp_path / "two.yaml"
    cfg.write_text("scene: {rows: [3, 2, 3], load: 0.002}\n"
                   "load_cases:\n  - {name: left, top: 0.002, points: {6: [0, -0.002]}}\n"
                   "  - {name: right, top: 0.002, points: {8: [0, -0.002]}}\n"
                   "objectives:\n  - {name: L, kind: force, particles: [3], case: left}\n"
                   "  - {name: R, kind: force, particles: [1], case: right}\n")
    assert run_cli(["enumerate", str(cfg), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    left, right = out["optima"]["L"], out["optima"]["R"]
    # the right case is the left one's mirror image: its optimum is the left optimum mirrored
    assert right["value"] == pytest.approx(left["value"], rel=1e-9)
    assert out["front"]
    # the right case solved nothing itself, and its certificate says where its values came from
    assert "all 256 patterns" in left["how"] and "mirror-image load case" in right["how"]
