"""granforce switch: the plan (particles, forces, energy) against published values and
independent counts, its output files, the search path, and bad input."""
from __future__ import annotations

import json
import subprocess
import sys

import h5py
import numpy as np
import pytest

from tests.conftest import ROOT, run_cli

C1M = "10101100101010111010100"   # C1*m, the Case III start (../shared/reference/README.md)
C1 = "10101100101010011100101"    # C1*
C2 = "01010111110101100101010"    # C2*
O1_C1 = 0.23472752951158674       # ../shared/reference/paper_optima.csv
O2_C2 = 0.34096061738698075
CASE3 = str(ROOT / "configs" / "case3.yaml")
CASE4 = str(ROOT / "configs" / "case4.yaml")


def write_run(path, genomes, start, values, force="O2", flips="O3", seed=7, groups=("front_archive", "front_final")):
    """A run file in the layout of `granforce evolve` (docs/afpo.md), written with plain h5py."""
    g = np.array([[int(c) for c in x] for x in genomes], np.uint8)
    s = np.array([int(c) for c in start], np.uint8)
    with h5py.File(path, "w") as h5:
        h5.attrs["seed"] = seed
        for name in groups:
            grp = h5.create_group(name)
            grp["genomes"] = g
            grp["flips"] = np.count_nonzero(g != s, axis=1).astype(np.int64)
            grp["value"] = np.asarray(values, float)
            grp.attrs.update({"force_objective": force, "flips_objective": flips, "start": start})
    return path


def _path_front(scene, start, target, parts):
    """Genomes on a path from start to target, flipping the differing particles left to right,
    with their simulated force objective; every point is kept (a front need not be convex)."""
    import granforce

    a = list(start)
    genomes = [start]
    for p in [i for i in range(len(start)) if start[i] != target[i]]:
        a[p] = target[p]
        genomes.append("".join(a))
    res = granforce.solve(scene, genomes)
    assert res.converged.all()
    return genomes, np.prod(res.forces[:, parts], axis=1) ** (1 / len(parts))


@pytest.fixture(scope="module")
def case3_run(tmp_path_factory):
    import granforce

    genomes, values = _path_front(granforce.paper_scene(), C1M, C2, [1, 3])
    assert abs(values[-1] - O2_C2) < 2e-8      # the front's end is the published optimum
    return write_run(tmp_path_factory.mktemp("run") / "case3.h5", genomes, C1M, values), genomes, values


def _switch(args, capsys):
    assert run_cli(["switch", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_plan_to_the_force_optimum(case3_run, capsys):
    path = case3_run[0]
    p = _switch([CASE3, "--run", str(path), "--weights", "0,1"], capsys)
    assert {"from", "to", "heat", "cool", "forces_before", "forces_after", "energy_J"} <= set(p)
    assert p["from"] == C1M and p["to"] == C2
    # particles counted independently from the two strings (1 = stiff, particle p = character p-1)
    heat = [i + 1 for i, (a, b) in enumerate(zip(C1M, C2)) if a == "1" and b == "0"]
    cool = [i + 1 for i, (a, b) in enumerate(zip(C1M, C2)) if a == "0" and b == "1"]
    assert p["heat"] == heat and p["cool"] == cool and p["changes"] == 19 == len(heat) + len(cool)
    # forces from the simulator against published values: C1*m has C1*'s O1 (it is its mirror),
    # C2* is the published O2 optimum
    fb, fa = np.array(p["forces_before"]), np.array(p["forces_after"])
    assert abs(np.prod(fb[[0, 2, 4]]) ** (1 / 3) - O1_C1) < 2e-8
    assert abs(np.sqrt(fa[1] * fa[3]) - O2_C2) < 2e-8
    assert abs(fb.sum() - 1) < 1e-10 and abs(fa.sum() - 1) < 1e-10     # the bottom wall carries F_i
    # the heat model's switch: every heater's energy is at least what holding the start and the
    # melting of the nine new soft cores take (their latent heat), and nothing stiff melts
    from granforce.thermal import ThermalParams

    th = ThermalParams()
    assert p["thermal_feasible"] and p["energy_J"] > len(heat) * th.latent
    assert p["energy_J"] > p["holding_W_before"] * p["molten_s"] * 0.99
    assert max(p["peak_stiff_C"].values()) <= th.melt_C - th.margin_C


def test_mirror_start_has_mirrored_forces(case3_run, capsys, scene):
    import granforce

    p = _switch([CASE3, "--run", str(case3_run[0]), "--weights", "1,0"], capsys)
    # W = [1, 0] keeps the start: nothing to do, nothing spent
    assert p["to"] == p["from"] == C1M and p["heat"] == [] and p["cool"] == [] and p["energy_J"] == 0
    assert p["forces_after"] == p["forces_before"]
    c1 = granforce.solve(scene, C1).forces[0]
    np.testing.assert_allclose(p["forces_before"], c1[::-1], atol=1e-9)


def test_start_is_always_a_candidate(case3_run, tmp_path, capsys):
    _, genomes, values = case3_run
    # a front whose search never evaluated the start (as in 3 of the authors' 5 Case III runs)
    no_start = write_run(tmp_path / "no_start.h5", genomes[1:], C1M, values[1:])
    p = _switch([CASE3, "--run", str(no_start), "--weights", "1,0"], capsys)
    assert p["to"] == C1M and p["start_added"] and p["candidates"] == len(genomes)
    assert abs(p["value_before"] - values[0]) < 1e-12
    p = _switch([CASE3, "--run", str(case3_run[0]), "--weights", "1,0"], capsys)
    assert not p["start_added"] and p["candidates"] == len(genomes)
    # topsis ranks the stored front as it is: its W = [1, 0] pick is the 1-flip member
    assert run_cli(["topsis", str(no_start), "--weights", "1,0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["choice"]["flips"] == 1


def test_switch_time_and_energy_from_the_heat_model(case3_run, tmp_path, capsys):
    """With no conduction between particles each heated particle is an RC node: it warms to the
    melting point in tau ln(P / (P - g dT0)), tau = C / g, then melts in L / (P - g dT0); the
    particles that stay soft draw g (T0 + margin - T_a) each all the while."""
    import math

    cfg = tmp_path / "energy.yaml"
    cfg.write_text((ROOT / "configs" / "case3.yaml").read_text() + "thermal:\n  conductance: constant\n"
                   "  contact_W_per_K: 0.0\n  walls: false\n  heater_max_W: 4.0\n")
    p = _switch([str(cfg), "--run", str(case3_run[0]), "--weights", "0,1"], capsys)
    heated = p["heat"]
    assert len(heated) == 9                 # nine particles of C1*m go soft in C2*
    assert p["schedule"] == [{"heat": heated, "power_W": 4.0}]
    from granforce.thermal import ThermalParams

    th = ThermalParams(heater_max_W=4.0)
    g, c, latent = th.loss, th.capacity, th.latent
    d0 = th.melt_C - th.ambient_C
    melt = c / g * math.log(4.0 / (4.0 - g * d0)) + latent / (4.0 - g * d0)
    assert p["molten_s"] == pytest.approx(melt, rel=1e-6)
    keep = sum(1 for a, b in zip(C1M, p["to"]) if a == "0" and b == "0")
    assert p["duration_s"] == pytest.approx(max(melt, p["solidified_s"]), rel=1e-6)
    holding = keep * g * th.soft_rise_K
    assert p["energy_J"] == pytest.approx((9 * 4.0 + holding) * melt + (p["holding_W_after"]) *
                                          (p["duration_s"] - melt), rel=1e-5)
    assert max(p["peak_stiff_C"].values()) == pytest.approx(th.ambient_C, abs=1e-9)


def test_compromise_matches_topsis_and_files(case3_run, tmp_path, capsys):
    path, genomes, values = case3_run
    out, png = tmp_path / "plan.h5", tmp_path / "plan.png"
    p = _switch([CASE3, "--run", str(path), "--out", str(out), "--plot", str(png)], capsys)
    assert run_cli(["topsis", str(path), "--weights", "0.5,0.5", "--json"]) == 0
    t = json.loads(capsys.readouterr().out)
    assert p["to"] == t["choice"]["genome"] and p["score"] == t["choice"]["score"]
    # the plan's force value is the front's value for that genome, re-simulated
    assert abs(p["value_after"] - values[genomes.index(p["to"])]) < 1e-10
    assert png.stat().st_size > 10_000
    with h5py.File(out) as h5:
        assert h5.attrs["kind"] == "switch" and h5.attrs["seed"] == 7
        assert h5.attrs["config_yaml"] == (ROOT / "configs" / "case3.yaml").read_text()
        assert h5["plan"].attrs["to"] == p["to"]
        assert list(h5["plan/heat"][()]) == p["heat"] and list(h5["plan/cool"][()]) == p["cool"]
        np.testing.assert_array_equal(h5["plan/forces_after"][()], p["forces_after"])
    # the plan file carries the fronts, so it is itself a valid input of topsis
    assert run_cli(["topsis", str(out), "--weights", "0.5,0.5", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["choice"] == t["choice"]


def test_search_is_reproducible_and_consistent(tmp_path, capsys):
    cfg = tmp_path / "small.yaml"
    cfg.write_text("objectives:\n  - {name: O1, kind: force, particles: [1, 3, 5]}\n"
                   "  - {name: O4, kind: flips, start: 'C2*'}\n"
                   "afpo: {population: 12, generations: 6, seed: 3}\n")
    a = _switch([str(cfg), "--seed", "4"], capsys)
    b = _switch([str(cfg), "--seed", "4"], capsys)
    assert a == b and a["seed"] == 4 and a["run"] is None
    assert a["from"] == C2 and a["changes"] == sum(x != y for x, y in zip(a["from"], a["to"]))
    f = np.array(a["forces_after"])
    assert abs(np.prod(f[[0, 2, 4]]) ** (1 / 3) - a["value_after"]) < 1e-14
    other = _switch([str(cfg), "--seed", "4", "--from", "C1*m", "--weights", "1,0"], capsys)
    # W = [1, 0] keeps the start: switch adds it to the candidates when the search never met it
    assert other["from"] == other["to"] == C1M and other["changes"] == 0


# ---------------------------------------------------------------- bad input

@pytest.mark.parametrize("args, words", [
    (["--weights", "0.5"], "--weights"),
    (["--weights=-1,2"], "negative"),
    (["--weights", "0,0"], "positive"),
    (["--weights", "x,1"], "--weights"),
    (["--from", "0101"], "--from"),
    (["--from", "C3*"], "--from"),
    (["--seed", "1"], "--seed"),
])
def test_bad_options(case3_run, args, words, capsys):
    assert run_cli(["switch", CASE3, "--run", str(case3_run[0]), *args]) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1


def test_bad_runs_and_configs(case3_run, tmp_path, capsys):
    run = str(case3_run[0])
    assert run_cli(["switch", CASE4, "--run", run]) == 2                 # a Case III run, a Case IV config
    assert "starts from" in capsys.readouterr().err
    empty = tmp_path / "empty.h5"
    with h5py.File(empty, "w") as h5:
        h5["x"] = 1
    assert run_cli(["switch", CASE3, "--run", str(empty)]) == 2
    assert "holds no front" in capsys.readouterr().err
    assert run_cli(["switch", str(ROOT / "configs" / "feasibility.yaml"), "--run", run]) == 2
    assert "one force objective and one flips objective" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    for text, words in (("switch: {weights: [-1, 1]}\n", "switch.weights"), ("switch: {power: 3}\n", "switch.power"),
                        ("switch: {normalize: l1}\n", "switch.normalize"), ("objectives: [\n", "YAML")):
        bad.write_text(text)
        assert run_cli(["switch", str(bad), "--run", run]) == 2
        err = capsys.readouterr().err
        assert words in err and err.count("\n") == 1


def test_other_scene_is_refused_and_leaves_no_file(case3_run, tmp_path, capsys):
    cfg = tmp_path / "stiffer.yaml"
    cfg.write_text((ROOT / "configs" / "case3.yaml").read_text().replace("k_ratio: 3.0", "k_ratio: 2.5"))
    out = tmp_path / "plan.h5"
    assert run_cli(["switch", str(cfg), "--run", str(case3_run[0]), "--weights", "0,1", "--out", str(out)]) == 2
    assert "another scene" in capsys.readouterr().err
    assert not out.exists() and not list(tmp_path.glob("*.partial"))


def test_existing_output_is_kept(case3_run, tmp_path, capsys):
    out = tmp_path / "plan.h5"
    out.write_bytes(b"keep me")
    assert run_cli(["switch", CASE3, "--run", str(case3_run[0]), "--out", str(out)]) == 2
    assert "--overwrite" in capsys.readouterr().err and out.read_bytes() == b"keep me"
    assert run_cli(["switch", CASE3, "--run", str(case3_run[0]), "--out", str(out), "--overwrite"]) == 0
    with h5py.File(out) as h5:
        assert "plan" in h5


def test_one_line_on_stderr_from_a_real_process(tmp_path):
    proc = subprocess.run([sys.executable, "-c", "from granforce.cli.app import main; main()", "switch", CASE3,
                           "--run", str(tmp_path / "nothing.h5")], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "nothing.h5" in proc.stderr and "Traceback" not in proc.stderr


# ---------------------------------------------------------------- the paper's runs (make validate)

def _authors_best(case: str) -> dict:
    import csv

    from tests.conftest import REFERENCE

    best: dict = {}
    with open(REFERENCE / "pareto_final_populations.csv") as fh:
        for r in csv.DictReader(fh):
            if r["case"] == case:
                k = int(r["flips"])
                best[k] = max(best.get(k, -1.0), float(r["objective"]))
    return best


@pytest.mark.slow
@pytest.mark.parametrize("case, seed", [(c, s) for c in ("case3", "case4") for s in (1, 2, 3)])
def test_paper_runs(case, seed, tmp_path, capsys):
    """P = 100, G = 500 (issue 5): a front of at least 20 points, never below the authors' own
    final populations, and the TOPSIS picks of W = [1, 0] and [0, 1]."""
    from granforce.config import load_config
    from granforce.pipeline.evolve import evolve

    cfg, text = load_config(ROOT / "configs" / f"{case}.yaml")
    out = tmp_path / f"{case}_s{seed}.h5"
    evolve(cfg, text, seed=seed, out_path=out)
    with h5py.File(out) as h5:
        flips, values = h5["front_archive/flips"][()], h5["front_archive/value"][()]
    assert len(set(zip(flips.tolist(), values.tolist()))) >= 20
    best = _authors_best(case)
    for k, v in best.items():
        if k <= 19:
            assert values[flips <= k].max() >= v - 2e-8, f"{k} flips"
    start, optimum, value = (C1M, {C2}, O2_C2) if case == "case3" else (C2, {C1, C1M}, O1_C1)
    assert run_cli(["topsis", str(out), "--weights", "1,0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["choice"]["genome"] == start
    assert run_cli(["topsis", str(out), "--weights", "0,1", "--json"]) == 0
    c = json.loads(capsys.readouterr().out)["choice"]
    assert c["genome"] in optimum and abs(c["objectives"]["O2" if case == "case3" else "O1"] - value) < 2e-8
