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
AFPO = "afpo: {population: 16, generations: 12, seed: 1}\n"


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    d = tmp_path_factory.mktemp("table")
    cfg = d / "small.yaml"
    cfg.write_text(SCENE + OBJECTIVES + AFPO)
    assert run_cli(["enumerate", str(cfg), "--out", str(d / "e.h5"), "--json"]) == 0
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
    from granforce.enumerate import canonical_indices, genomes_of, mirror_indices, table_values
    from granforce.io.enumerate_h5 import read_forces

    d, _ = table
    enum = read_forces(d / "e.h5", (4, 3, 4))
    scene = granforce.lattice_scene(rows=(4, 3, 4), k_ratio=3.0, load=0.01)
    canon = canonical_indices(11, (4, 3, 4))
    others = np.setdiff1d(np.arange(2048), canon)
    assert np.array_equal(mirror_indices(mirror_indices(others, (4, 3, 4)), (4, 3, 4)), others)
    direct = granforce.solve(scene, genomes_of(np.arange(2048), 11))
    forces, converged = table_values(enum, genomes_of(np.arange(2048), 11))
    assert np.array_equal(converged, direct.converged)
    assert np.array_equal(forces[canon], direct.forces[canon])
    np.testing.assert_allclose(forces[others], direct.forces[others], rtol=1e-12, atol=1e-15)


def test_evolve_from_the_table_is_the_solved_run(table, tmp_path):
    d, cfg = table
    assert run_cli(["evolve", str(cfg), "--out", str(tmp_path / "solved.h5"), "--json"]) == 0
    assert run_cli(["evolve", str(cfg), "--out", str(tmp_path / "table.h5"), "--forces", str(d / "e.h5"),
                    "--json"]) == 0
    _same_run(tmp_path / "solved.h5", tmp_path / "table.h5")


def test_random_search_from_the_table_is_the_solved_sample(table, tmp_path):
    d, cfg = table
    assert run_cli(["random-search", str(cfg), "--n", "300", "--out", str(tmp_path / "solved.h5"), "--json"]) == 0
    assert run_cli(["random-search", str(cfg), "--n", "300", "--out", str(tmp_path / "table.h5"),
                    "--forces", str(d / "e.h5"), "--json"]) == 0
    _same_run(tmp_path / "solved.h5", tmp_path / "table.h5")


@pytest.mark.parametrize("config, words", [
    (SCENE.replace("3.0", "2.0") + OBJECTIVES + AFPO, "another scene"),
    (SCENE + "solver: {tol: 1.0e-10}\n" + OBJECTIVES + AFPO, "other solver settings"),
    (SCENE + "objectives:\n  - {name: S, kind: contact, particles: [6], measure: max}\n" + AFPO, "contact report"),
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
