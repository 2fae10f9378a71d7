"""kind: power and constraints.thermal in simulate, enumerate and evolve, against the holding LP
solved pattern by pattern (granforce.thermal.hold on each solved packing)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from granforce.cli.app import main

# 8 disks (rows 3, 2, 3): 256 patterns; contacts 500 times the silicone's (and no wall losses), so that a stiff
# particle among soft ones melts and some patterns cannot be held
SMALL = """
scene: {rows: [3, 2, 3], k_ratio: 3.0, load: 0.01}
objectives:
  - {name: S4, kind: contact, particles: [4], measure: max, sense: min}
  - {name: power, kind: power}
constraints: {thermal: true}
thermal: {conductance: constant, contact_W_per_K: 0.2, walls: false}
afpo: {population: 12, generations: 6, seed: 2}
"""


def _run(args, capsys) -> dict:
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def small_truth():
    """Every pattern's holding power by the LP on its own solved packing (inf: not holdable)."""
    from granforce.config import parse_config, scene_from_config, thermal_params
    from granforce.dem.solve import solve
    from granforce.design.exhaustive import genomes_of
    from granforce.design.heat import network_of
    from granforce.thermal import hold

    cfg = parse_config(SMALL)
    scene = scene_from_config(cfg)
    params = thermal_params(cfg)
    genomes = genomes_of(np.arange(256), 8)
    res = solve(scene, genomes)
    assert res.converged.all()
    power = np.array([hold(network_of(params, scene, g, q), params, g == 0).power_W for g, q in zip(genomes, res.q)])
    return genomes, power


def test_simulate_reports_the_lps_holding_power_and_a_power_cap(tmp_path, capsys):
    from granforce.config import load_config, thermal_params
    from granforce.cli.thermal import solved_network
    from granforce.thermal import hold

    cfg = tmp_path / "p.yaml"
    cfg.write_text("objectives:\n  - {name: P, kind: power}\nconstraints:\n  bounds: [{kind: power, max: 40}]\n")
    p = _run(["simulate", str(cfg), "--genome", "C*", "--json"], capsys)
    c, _ = load_config(cfg)
    _, bits, _, net = solved_network(c, "00100011001010100110001")
    lp = hold(net, thermal_params(c), bits == 0).power_W
    assert p["objectives"]["P"] == pytest.approx(lp, rel=1e-7)
    assert p["bounds"]["power_W"]["value"] == pytest.approx(lp, rel=1e-7) and lp > 40 and p["feasible"] is False


def test_enumerate_counts_holdable_patterns_and_certifies_the_least_power(tmp_path, capsys, small_truth):
    genomes, power = small_truth
    holdable = np.isfinite(power)
    assert 0 < holdable.sum() < 256     # the case is a real test of the constraint
    cfg = tmp_path / "small.yaml"
    cfg.write_text(SMALL)
    p = _run(["enumerate", str(cfg), "--json"], capsys)
    assert p["allowed"] == int(holdable.sum())
    best = p["optima"]["power"]
    assert best["value"] == pytest.approx(power[holdable].min(), abs=1e-9)
    # the exact front of S4 against watts holds holdable patterns only, each at its LP power
    by_genome = {"".join(map(str, g)): w for g, w in zip(genomes, power)}
    for point in p["front"]:
        assert np.isfinite(by_genome[point["genome"]])
        assert point["objectives"]["power"] == pytest.approx(by_genome[point["genome"]], rel=1e-7, abs=1e-9)


def test_evolve_reports_only_holdable_designs(tmp_path, capsys, small_truth):
    import h5py

    genomes, power = small_truth
    by_genome = {"".join(map(str, g)): w for g, w in zip(genomes, power)}
    cfg = tmp_path / "small.yaml"
    cfg.write_text(SMALL)
    out = tmp_path / "run.h5"
    _run(["evolve", str(cfg), "--seed", "2", "--out", str(out), "--json"], capsys)
    with h5py.File(out) as h5:
        front = h5["pareto_archive"]
        rows = ["".join(map(str, g)) for g in front["genomes"][()]]
        values = front["objectives"][()]
    assert rows
    for g, (_, w) in zip(rows, values):
        assert np.isfinite(by_genome[g]) and w == pytest.approx(by_genome[g], rel=1e-7, abs=1e-9)
