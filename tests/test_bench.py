"""granforce bench measures error against md, an independent relaxer run to 1e-12."""
from __future__ import annotations

import json

from tests.conftest import run_cli


def test_bench_json_reports_every_relaxer_with_measured_error(capsys, tmp_path):
    png = tmp_path / "b.png"
    assert run_cli(["bench", "--n", "6", "--no-scaling", "--json", "--plot", str(png)]) == 0
    report = json.loads(capsys.readouterr().out)
    rows = {(r["method"], r["tol"]): r for r in report["rows"]}
    assert {m for m, _ in rows} == {"newton", "fire", "md", "static", "flow"}
    # tight Newton agrees with the paper's md to well below 1e-9 in F_o/F_i
    assert rows[("newton", 1e-12)]["max_error"] < 1e-9
    # a loose FIRE tolerance is visibly worse: the error is measured, not assumed
    assert rows[("fire", 1e-4)]["max_error"] > 1e-7
    assert png.stat().st_size > 5000


def test_bench_refuses_a_load_sweep(tmp_path, capsys):
    """bench times one load; a sweep config used to be benched at its first load, silently."""
    from tests.conftest import ROOT

    sweep = ROOT / "configs" / "sweep.yaml"
    assert run_cli(["bench", str(sweep), "--n", "3"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"granforce: error: {sweep}: bench solves at one load, but scene.load is a sweep (start/stop/count)"
