"""The certified global optima and exact fronts of the enumeration (granforce/reproduce/data), checked
against the published optima and re-solved with the paper's md, an independent relaxer."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import granforce
from granforce.design.objectives import evaluate, paper_objectives
from granforce.genome import mirror_genome
from granforce.genome import NAMED_GENOMES
from tests.conftest import CERTIFIED, DATA, REFERENCE

CERT = json.loads((CERTIFIED / "certified_enumeration.json").read_text())
SPECS = {s.name: s for s in paper_objectives()}
ROWS = (5, 4, 5, 4, 5)


def _published():
    with open(REFERENCE / "paper_optima.csv") as fh:
        return {r["objective"]: (r["genome"], float(r["value"])) for r in csv.DictReader(fh)}


def test_certified_optima_are_the_published_optima():
    """The paper's EA found the global optimum in every single-objective case."""
    for name, (genome, value) in _published().items():
        c = CERT["optima"][name]
        assert abs(c["value"] - value) < 2e-8
        assert genome in (c["genome"], c["mirror"])
        assert c["mirror"] == mirror_genome(c["genome"], ROWS)
    assert CERT["optima"]["O1"]["ties"] == 2  # C1* and its mirror C1*m tie exactly


def test_certified_values_re_solved_with_md():
    scene = granforce.paper_scene()
    md = granforce.SolverSettings(method="md", tol=1e-12)
    for name, c in CERT["optima"].items():
        r = granforce.solve(scene, [c["genome"]], md)
        assert abs(evaluate([SPECS[name]], r.genomes, r.forces)[0, 0] - c["value"]) < 1e-10


@pytest.mark.parametrize("case,force", [("front_case3", "O2"), ("front_case4", "O1")])
def test_exact_fronts(case, force):
    front = CERT[case]["front"]
    start = CERT[case]["from"]
    assert start == {"front_case3": NAMED_GENOMES["C1*m"], "front_case4": NAMED_GENOMES["C2*"]}[case]
    assert [p["flips"] for p in front] == list(range(20))       # 20 points, 0-19 flips, as the paper
    assert np.all(np.diff([p["value"] for p in front]) > 0)
    for p in front:
        assert sum(a != b for a, b in zip(p["genome"], start)) == p["flips"]
    scene = granforce.paper_scene()
    r = granforce.solve(scene, [p["genome"] for p in front], granforce.SolverSettings(method="md", tol=1e-12))
    np.testing.assert_allclose(evaluate([SPECS[force]], r.genomes, r.forces)[:, 0], [p["value"] for p in front],
                               atol=1e-10)


def test_the_authors_final_populations_never_beat_the_exact_front():
    exact = {("case3", p["flips"]): p["value"] for p in CERT["front_case3"]["front"]}
    exact |= {("case4", p["flips"]): p["value"] for p in CERT["front_case4"]["front"]}
    reached = {}
    with open(REFERENCE / "pareto_final_populations.csv") as fh:
        for r in csv.DictReader(fh):
            case, flips, value = r["case"], int(r["flips"]), float(r["objective"])
            ceiling = max(v for (c, f), v in exact.items() if c == case and f <= flips)
            assert value <= ceiling + 2e-8
            run = reached.setdefault((case, r["seed"]), set())
            if abs(value - exact.get((case, flips), np.inf)) < 2e-8:
                run.add(flips)
    assert len(reached) == 10
    # the issue quotes the authors' fronts as exact in only 2 of their 10 runs
    complete = [run for run, points in reached.items() if len(points) == 20]
    assert len(complete) <= 2


@pytest.mark.slow
def test_enumeration_reproduces_the_certificate(tmp_path):
    from tests.conftest import ROOT, run_cli

    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert run_cli(["enumerate", str(ROOT / "configs" / "enumerate.yaml"), "--json", "--max-minutes", "60"]) == 0
    got = json.loads(buf.getvalue())
    for name, c in CERT["optima"].items():
        assert abs(got["optima"][name]["value"] - c["value"]) < 1e-10
        assert got["optima"][name]["genome"] == c["genome"]
