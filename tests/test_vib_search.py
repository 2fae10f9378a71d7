"""Gate objectives and searches on continuous designs (configs/nand.yaml, configs/poly.yaml):
the authors' fitness on their published design, their mutation operator, and evolve /
random-search / resume / vibrate --run on the design representation."""
from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from conftest import ROOT, run_cli
from granforce.config import load_config
from granforce.vibration.design import DesignSpace
from granforce.vibration.gate import GateSpec, gate_error
from granforce.config import gate_problem

NAND = str(ROOT / "configs" / "nand.yaml")
POLY = str(ROOT / "configs" / "poly.yaml")
S1 = [9.1, 6.1, 6.8, 2.3, 7.2, 9.5, 8.5, 7.3, 1.4, 6.6, 6.5, 6.2, 7.9, 8.1, 1.6, 7.4, 4.3, 3.8, 3.9, 8.1, 9.4, 5.8,
      4.9, 3.1, 9.4, 8.2, 6.3, 7.2, 5.9, 8.3]
S1_W10 = np.array([1.03551, 1.15364, 0.858433, 0.153346])  # published, frequency_sweep.csv


def cli_json(capsys, args):
    capsys.readouterr()
    assert run_cli(args + ["--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_gate_error_is_the_authors_fitness():
    spec = GateSpec("n", (1, 1, 1, 0), 10.0, 27, "worst", 2)
    # rounded: 1.04, 1.15, 0.86, 0.15 -> worst 0.15, mean (0.04 + 0.15 + 0.14 + 0.15) / 4 = 0.12
    assert gate_error(spec, S1_W10) == pytest.approx(0.15)
    assert gate_error(GateSpec("n", (1, 1, 1, 0), 10.0, 27, "mean", 2), S1_W10) == pytest.approx(0.12)
    assert gate_error(GateSpec("n", (1, 1, 1, 0), 10.0, 27), S1_W10) == pytest.approx(1.15364 - 1)


def genome_of(stiffness, in1, in2):
    return np.array([round(k * 10) for k in stiffness] + [in1, in2], dtype=np.uint8)


@pytest.mark.parametrize("method,tol", [("md", 1e-9), ("verlet", 1e-9), ("linear", 0.011)])
def test_problem_values_the_published_design(method, tol):
    cfg, _ = load_config(NAND)
    cfg = cfg.model_copy(update={"response": cfg.response.model_copy(update={"method": method})})
    prob = gate_problem(cfg)
    obj, conv = prob.evaluator(genome_of(S1, 29, 2)[None, :])
    assert conv[0]
    # the published gains give 0.15 after rounding; md is their protocol, linear is within a step
    assert abs(obj[0, 0] - 0.15) <= tol


def test_design_space_draws_and_mutates_like_the_authors():
    space = DesignSpace(30, 3, 27, (27,))
    rng = np.random.default_rng(5)
    pop = space.sample(rng, 400)
    assert space.satisfied(pop).all()
    assert pop[:, :30].min() >= 10 and pop[:, :30].max() <= 100
    kids = space.mutate(pop, 0.0, rng)
    assert space.satisfied(kids).all()
    changed = (kids != pop)
    assert (changed.sum(axis=1) == 1).all()                       # one change per child
    k_moves = changed[:, :30].any(axis=1)
    # a binomial(400, 0.75) is inside [270, 330] with probability > 0.999
    assert 270 <= k_moves.sum() <= 330
    dk = np.abs(kids[:, :30].astype(int) - pop[:, :30].astype(int)).sum(axis=1)[k_moves]
    assert dk.min() >= 1 and dk.max() <= 5
    # a step N(0, 1) in tenths, rounded and redrawn while 0: P(1 tenth) = P(0.5 <= |Z| < 1.5) /
    # P(|Z| >= 0.5) = 0.783 (clipping at the ends aside); 3 standard errors here are 0.07
    assert abs(np.bincount(dk)[1] / dk.size - 0.783) < 0.07


def test_evolve_json_best_resume_and_vibrate_run(tmp_path, capsys):
    short, direct = tmp_path / "short.h5", tmp_path / "direct.h5"
    base = ["evolve", NAND, "--seed", "3", "--population", "8", "--threads", "1"]
    a = cli_json(capsys, base + ["--generations", "4", "--out", str(short)])
    assert len(a["best"]["stiffness"]) == 30 and len(a["best"]["inputs"]) == 2
    assert a["evaluations"] + a["cache_hits"] >= 8 * 4
    s = cli_json(capsys, base + ["--generations", "7", "--out", str(short), "--resume"])
    d = cli_json(capsys, base + ["--generations", "7", "--out", str(direct)])
    assert s["resumed_from_generation"] == 3
    assert s["best"] == d["best"] and s["evaluations"] == d["evaluations"]
    with h5py.File(direct) as h5:
        assert json.loads(h5["best"].attrs["inputs"]) == d["best"]["inputs"]
        # one text form of a design, in the run file as in every table
        stiffness = " ".join(f"{k:g}" for k in d["best"]["stiffness"])
        assert h5["best"].attrs["genome"] == f"{stiffness} | inputs {d['best']['inputs'][0]},{d['best']['inputs'][1]}"
        assert h5["population/genomes"].shape[1:] == (8, 32)
    # the run's best, re-evaluated by vibrate, has the gate error the search reported
    v = cli_json(capsys, ["vibrate", NAND, "--run", str(direct)])
    g = np.round(np.array(v["gains"][0][0]), 2)
    assert np.max(np.abs(np.array([1, 1, 1, 0]) - g)) == pytest.approx(d["best"]["objectives"]["nand10"])


def test_random_search_and_two_frequency_front(capsys):
    r = cli_json(capsys, ["random-search", NAND, "--n", "30", "--seed", "2"])
    assert r["evaluations"] == 30 and len(r["best"]["stiffness"]) == 30
    p = cli_json(capsys, ["evolve", POLY, "--seed", "1", "--population", "8", "--generations", "3"])
    assert set(p["best"]["objectives"]) == {"nand10", "nand20"}
    assert p["front"] and all("stiffness" in e and "inputs" in e for e in p["front"])


def test_topsis_on_a_two_frequency_run_names_designs(tmp_path, capsys):
    run = tmp_path / "poly.h5"
    cli_json(capsys, ["evolve", POLY, "--seed", "1", "--population", "8", "--generations", "3", "--out", str(run)])
    t = cli_json(capsys, ["topsis", str(run), "--weights", "0.5,0.5"])
    with h5py.File(run, "a") as h5:
        assert h5.attrs["genome_kind"] == "vibration design"
        del h5.attrs["genome_kind"]   # as in a file written before the attribute: its config tells
    assert cli_json(capsys, ["topsis", str(run), "--weights", "0.5,0.5"]) == t
    c = t["choice"]
    assert len(c["stiffness"]) == 30 and all(1.0 <= k <= 10.0 for k in c["stiffness"])
    assert c["genome"].endswith(f"| inputs {c['inputs'][0]},{c['inputs'][1]}")
    # the pick, re-evaluated by vibrate, has the gate errors the front holds (rounded as the config)
    v = cli_json(capsys, ["vibrate", POLY, "--stiffness", " ".join(map(str, c["stiffness"])),
                          "--inputs", ",".join(map(str, c["inputs"])), "--omegas", "10:20:10"])
    worst = [np.max(np.abs(np.array([1, 1, 1, 0]) - np.round(np.array(v["gains"][f][0]), 2))) for f in (0, 1)]
    assert worst == pytest.approx([c["objectives"]["nand10"], c["objectives"]["nand20"]])
