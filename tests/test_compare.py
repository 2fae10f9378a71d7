"""granforce compare (Fig. 4E): experimental slopes against the published O0_exp, simulated O0
against the authors' own optimum and an independent solver (../shared/reference/README.md)."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import granforce
from conftest import DATA, REFERENCE, run_cli
from granforce.experiments.compare import fit_slope, read_packings, read_summary

EXPERIMENTS = DATA / "experiments"


def test_slopes_above_4N_give_the_published_O0_exp():
    packings = read_packings(EXPERIMENTS)
    assert [p.name for p in packings] == ["best solution C*", "Random 1", "Random 2"]
    for p in packings:
        c = read_summary(EXPERIMENTS / p.summary_file)
        assert c.fi.size == 37 and c.fi.min() == pytest.approx(2.55, abs=0.02)
        s = fit_slope(c.fi, c.fo, 4.0)
        # the paper quotes two decimals: 0.50, 0.32, 0.13
        assert round(s.slope, 2) == pytest.approx(p.o_exp_paper, abs=1e-9), (p.name, s.slope)
        assert s.n == int((c.fi > 4.0).sum())


def test_slope_fit_is_ordinary_least_squares():
    x = np.linspace(0, 10, 41)
    y = 0.3 * x + 0.2 + 0.01 * np.sin(7 * x)
    s = fit_slope(x, y, 4.0)
    ref = np.polyfit(x[x > 4], y[x > 4], 1)
    assert s.slope == pytest.approx(ref[0], abs=1e-12) and s.intercept == pytest.approx(ref[1], abs=1e-12)


def test_simulated_O0_matches_the_published_optimum_and_the_independent_value(capsys):
    assert run_cli(["compare", "--experiments", str(EXPERIMENTS), "--no-sweep", "--json"]) == 0
    out = {p["name"]: p for p in json.loads(capsys.readouterr().out)["packings"]}
    with open(REFERENCE / "paper_optima.csv") as fh:
        c_star = next(float(r["value"]) for r in csv.DictReader(fh) if r["name"] == "C*")
    assert out["best solution C*"]["O0_sim"] == pytest.approx(c_star, abs=2e-8)   # 0.4753...
    assert out["Random 2"]["O0_sim"] == pytest.approx(0.2375, abs=1e-4)           # independent solver
    assert out["Random 1"]["O0_sim"] == pytest.approx(0.28, abs=0.005)            # the paper's 0.28
    assert all(p["sim_converged"] for p in out.values())
    assert out["Random 2"]["O0_exp"] == pytest.approx(0.13, abs=0.005)


def test_sweep_starts_from_the_static_solve_and_plots(tmp_path, capsys):
    plot = tmp_path / "fig4e.png"
    assert run_cli(["compare", "--experiments", str(EXPERIMENTS), "--sweep", "0.05,0.2,4", "--plot", str(plot),
                    "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    from granforce.config import Units

    units = Units()
    first = granforce.solve(granforce.paper_scene(0.05), [p["genome"] for p in out["packings"]])
    for k, p in enumerate(out["packings"]):
        assert p["sweep_loads_N"][0] == pytest.approx(float(units.force_N(0.05)))   # 0.05 k D^2 = 2.45 N
        assert p["sweep_O0"][0] == pytest.approx(first.forces[k, 2], abs=1e-9)
        assert len(p["sweep_network_changed"]) == 4
    assert plot.stat().st_size > 20_000


def test_bad_input(tmp_path, capsys):
    for args, word in [
        (["compare", "--experiments", str(tmp_path / "none")], "none"),
        (["compare", "--experiments", str(tmp_path)], "fig4_configs.csv"),
        (["compare", "--experiments", str(EXPERIMENTS), "--sweep", "0.2,0.05,4"], "--sweep"),
        (["compare", "--experiments", str(EXPERIMENTS), "--sweep", "0.05,0.2"], "--sweep"),
        (["compare", "--experiments", str(EXPERIMENTS), "--threshold", "20", "--no-sweep"], "threshold"),
    ]:
        capsys.readouterr()
        assert run_cli(args) == 2, args
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and word in err, (args, err)
    cfg = tmp_path / "sweep.yaml"
    cfg.write_text("scene:\n  load: {start: 0.01, stop: 0.1, count: 3}\n")
    capsys.readouterr()
    assert run_cli(["compare", "--experiments", str(EXPERIMENTS), "--config", str(cfg)]) == 2
    assert "sweep.yaml" in capsys.readouterr().err
