"""The commands docs/design.md and docs/vibration.md give for their numbers (issue 22 item 26):
every benchmark script they name exists and is listed in benchmarks/README.md, and the script
that picks a gate front's most even design picks the one the docs define and reproduces the
errors `granforce vibrate` gives for it."""
from __future__ import annotations

import json
import re
import subprocess
import sys

import h5py
import numpy as np

from tests.conftest import ROOT, run_cli

DOCS = [ROOT / "docs" / "design.md", ROOT / "docs" / "vibration.md", ROOT / "docs" / "gates.md"]


def test_every_benchmark_the_docs_name_exists_and_is_listed():
    listed = (ROOT / "benchmarks" / "README.md").read_text()
    named = sorted({m for doc in DOCS for m in re.findall(r"python (benchmarks/\w+\.py)", doc.read_text())})
    assert {"benchmarks/contact_report.py", "benchmarks/vibration_checks.py", "benchmarks/vibration_fronts.py",
            "benchmarks/vibration.py"} <= set(named)
    for script in named:
        assert (ROOT / script).is_file(), script
        assert f"`python {script}" in listed, script


def test_the_docs_drop_the_claims_without_a_command():
    text = " ".join(doc.read_text() for doc in DOCS)
    for gone in ("18 us a genome", "2.4 ms for its solve", "it reaches about 1e-13", "halves each factorisation"):
        assert gone not in text


def _worst(gains, targets=(1, 1, 1, 0)) -> float:
    return round(float(np.abs(np.array(targets) - np.array(gains)).max()), 4)


def test_most_even_design_of_a_gate_front(tmp_path, capsys):
    run = tmp_path / "poly.h5"
    config = str(ROOT / "configs" / "poly.yaml")
    assert run_cli(["evolve", config, "--seed", "2", "--population", "12", "--generations", "4", "--threads", "1",
                    "--out", str(run), "--json"]) == 0
    capsys.readouterr()
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "vibration_fronts.py"), config, str(run)],
                          capture_output=True, text=True, check=True)
    entry = json.loads(done.stdout)["runs"][0]
    with h5py.File(run) as h5:
        rows, values = h5["pareto_archive/genomes"][()], h5["pareto_archive/objectives"][()]
        best_inputs = json.loads(h5["best"].attrs["inputs"])
    # the most even point by hand: the smallest larger of the two errors, then the smaller other
    order = sorted(range(len(rows)), key=lambda i: (max(values[i]), min(values[i]), i))
    even = rows[order[0]]
    assert entry["front_points"] == len(rows) and entry["best"]["inputs"] == best_inputs
    assert entry["most_even"]["stiffness"] == " ".join(f"{v / 10:g}" for v in even[:30])
    assert entry["most_even"]["inputs"] == [int(even[30]) + 1, int(even[31]) + 1]
    assert entry["most_even"]["search_rounded"] == [round(float(v), 2) for v in values[order[0]]]
    for method in ("linear", "md"):
        args = ["vibrate", config, "--inputs", ",".join(map(str, entry["most_even"]["inputs"])), "--omegas", "10:20:10",
                "--method", method, "--stiffness", entry["most_even"]["stiffness"], "--json"]
        assert run_cli(args) == 0
        gains = json.loads(capsys.readouterr().out)["gains"]
        assert entry["most_even"][method] == [_worst(gains[0][0]), _worst(gains[1][0])]
    assert entry["most_even"]["command"].startswith(f"granforce vibrate {config} --inputs ")
