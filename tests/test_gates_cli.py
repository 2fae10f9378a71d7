"""Static gates from the command line (docs/gates.md): simulate of one design, evolve and
random-search of the genes, their run files, and the refusals of bad genes and of sections that
do not fit together."""
from __future__ import annotations

import json
import math

import h5py
import numpy as np
import pytest

from tests.conftest import ROOT, run_cli

SIZE = str(ROOT / "configs" / "welch_size.yaml")
STIFFNESS = str(ROOT / "configs" / "welch_stiffness.yaml")
K = "1 2 3 4 5 6 7 8 9 10"
E = "0 0.01 0.02 0.03 0.04 0 0.01 0.02 0.03 0.04"


def _json(capsys, args):
    assert run_cli(args) == 0
    return json.loads(capsys.readouterr().out)


def test_simulate_reports_every_case_and_welch_values(capsys):
    p = _json(capsys, ["simulate", SIZE, "--stiffness", K, "--expansion", E, "--json"])
    assert list(p["cases"]) == ["00", "01", "10", "11"]
    assert all(c["converged"] and c["residual"] < 1e-12 for c in p["cases"].values())
    F = {c: v["output"] for c, v in p["cases"].items()}
    # their fitness, written out from their afpo.py
    assert p["objectives"]["AND"] == pytest.approx(math.log(F["11"] / ((F["01"] + F["10"] + F["00"]) / 3)), rel=1e-12)
    assert p["objectives"]["XOR"] == pytest.approx(math.log(((F["01"] + F["10"]) / 2) / ((F["00"] + F["11"]) / 2)),
                                                   rel=1e-12)
    # the size encoding writes the inputs' expansion, not the design's: case 11 of this design is
    # the design with e8 = e10 = 0.04
    e11 = E.split()
    e11[7] = e11[9] = "0.04"
    q = _json(capsys, ["simulate", SIZE, "--stiffness", K, "--expansion", " ".join(e11), "--json"])
    assert q["cases"]["11"]["output"] == F["11"]
    assert p["stiffness"] == [float(v) for v in K.split()] and p["expansion"] == [float(v) for v in E.split()]


@pytest.mark.parametrize("args, words", [
    (["--stiffness", "1 2 3", "--expansion", E], "expected 10 numbers"),
    (["--stiffness", K.replace("10", "11"), "--expansion", E], "within [0.5, 10]"),
    (["--stiffness", K.replace("5", "nan"), "--expansion", E], "finite"),
    (["--stiffness", K], "give 10 values"),
    (["--genome", "0101010101", "--stiffness", K, "--expansion", E], "--genome"),
])
def test_bad_designs_are_refused_in_one_line(capsys, args, words):
    assert run_cli(["simulate", SIZE, *args, "--json"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err


@pytest.mark.parametrize("section, value, words", [
    ("inputs", {"particles": [8, 10], "encoding": "press", "off": 0.0, "on": 0.01}, "a press needs a loaded top wall"),
    ("inputs", {"particles": [8, 11], "encoding": "size", "off": 0.0, "on": 0.04}, "not a particle number"),
    ("design", {"stiffness": "binary", "expansion": {"min": 0, "max": 0.04}}, "binary"),
    ("objectives", [{"name": "F", "kind": "force", "particles": [2]}], "gate objectives"),
    ("design", {"stiffness": {"min": 5, "max": 1}}, "above max"),
])
def test_sections_that_do_not_fit_are_refused(tmp_path, capsys, section, value, words):
    import yaml

    from granforce.config.load import read_yaml

    cfg = read_yaml((ROOT / "configs" / "welch_size.yaml").read_text())
    cfg[section] = value
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    assert run_cli(["simulate", str(path), "--stiffness", K, "--expansion", E, "--json"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err, err


def test_evolve_writes_run_files_and_resume_reads_them(tmp_path, capsys):
    out = str(tmp_path / "run{seed}.h5")
    args = ["evolve", STIFFNESS, "--objective", "XOR", "--seeds", "1-2", "--evaluations", "60", "--out", out, "--json"]
    first = _json(capsys, args)["runs"]
    assert [r["seed"] for r in first] == [1, 2]
    for r in first:
        assert r["evaluations"] <= 60 and 1 <= r["evaluations_to_best"] <= r["evaluations"]
        assert set(r["best"]["objectives"]) == {"AND", "OR", "XOR", "NAND"}
        with h5py.File(tmp_path / f"run{r['seed']}.h5") as h5:
            assert h5.attrs["seed"] == r["seed"] and "XOR" in h5.attrs["config_yaml"]
            values = h5["archive/values"][()][:, 0]
            assert np.nanmax(values) == pytest.approx(r["best"]["objectives"]["XOR"], abs=0)
            genes = h5["archive/genes"][()]
            assert np.all(genes >= h5["genes/lower"][()]) and np.all(genes <= h5["genes/upper"][()])
    # the same seed gives the same run; --resume reads the finished files instead
    again = _json(capsys, args[:-3] + ["--json"])["runs"]
    assert [r["best"] for r in again] == [r["best"] for r in first]
    resumed = _json(capsys, args + ["--resume"])["runs"]
    assert [r["best"]["genes"] for r in resumed] == [r["best"]["genes"] for r in first]
    assert run_cli(args) == 2 and "exists" in capsys.readouterr().err


def test_gradient_design_and_random_search_on_a_gate(capsys):
    g = _json(capsys, ["evolve", SIZE, "--objective", "NAND", "--algorithm", "gradient", "--evaluations", "30",
                       "--json"])
    assert g["algorithm"] == "gradient" and g["evaluations"] == 30
    r = _json(capsys, ["random-search", SIZE, "--n", "30", "--json"])
    assert r["algorithm"] == "random" and r["evaluations"] == 30
    # with four objectives the gradient design needs one named
    assert run_cli(["evolve", SIZE, "--algorithm", "gradient", "--json"]) == 2
    assert "--objective" in capsys.readouterr().err


def _their_value(seed: int, gate: str, encoding: str, stiffness: str, size: str) -> float:
    import csv

    for r in csv.DictReader((ROOT / "tests" / "data" / "welch2025" / "results.csv").open()):
        if (r["seed"], r["gate"], r["encoding"], r["stiffness"], r["size"]) == (str(seed), gate, encoding, stiffness, size):
            return float(r["fitness_gen_100"])
    raise KeyError(seed)


def test_their_best_nand_design_has_their_published_value(tmp_path, capsys):
    """Welch et al.'s best NAND of the size encoding with size genes only (seed 15; its expansions
    from their notebook, tests/data/README.md): granforce's value equals their table's to 1e-9.
    It sits at the edge of a state's basin: its expansions rounded to 6 decimals move the value
    by 6e-7, so they are given to the notebook's last digit."""
    import yaml

    from granforce.config.load import read_yaml

    cfg = read_yaml((ROOT / "configs" / "welch_size.yaml").read_text())
    cfg["design"]["stiffness"] = 10.0          # their fixed k where stiffness is no gene
    path = tmp_path / "size_only.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    # their notebook prints each disk's outline width, 200 (D - 1): these are the widths / 200
    widths = (6.832591520936759, 0.0, 6.912446532882877, 0.0, 8.0, 8.0, 0.0, 8.0, 0.0, 8.0)
    e = " ".join(repr(w / 200.0) for w in widths)
    p = _json(capsys, ["simulate", str(path), "--expansion", e, "--json"])
    assert p["objectives"]["NAND"] == pytest.approx(_their_value(15, "NAND", "size", "False", "True"), abs=1e-9)
    assert all(c["converged"] for c in p["cases"].values())
