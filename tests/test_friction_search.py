"""Design under friction: the slope objective along the ramp, polydispersity ensembles
(mean or worst over the draws), and evolve on a friction scene; each value against ramps run
and fitted here by hand."""
from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from granforce.config import load_config
from granforce.dem.laws.friction import Friction
from granforce.config import ensemble_scenes, friction_problem
from granforce.dem.friction.ramp import frictional_ramp
from tests.conftest import run_cli

RAMP = ("scene:\n  load: {start: 0.02, stop: 0.1, count: 5}\n  ramp_steps: 150\n"
        "  friction: {mu: MU}\nEXTRA"
        "solver: {method: md, tol: 1.0e-8}\n")


def _write(tmp_path, mu=0.3, extra="", objectives="  - {name: S3, kind: slope, particles: [3], loads: [0.04, 0.1]}\n",
           name="case.yaml"):
    p = tmp_path / name
    p.write_text(RAMP.replace("MU", str(mu)).replace("EXTRA", extra) + "objectives:\n" + objectives)
    return p


def _hand_slope(loads, forces):
    """Least-squares slope of F_o = forces * F_i against F_i, from the normal equations."""
    y = forces * loads
    x = loads - loads.mean()
    return float(np.sum(x * (y - y.mean())) / np.sum(x * x))


def test_a_slope_is_the_least_squares_slope_of_the_ramp(tmp_path):
    cfg, _ = load_config(_write(tmp_path, objectives="  - {name: S, kind: slope, particles: [2, 3], loads: [0.04, 0.1]}\n"
                                                     "  - {name: soft, kind: count, of: soft}\n"))
    prob = friction_problem(cfg)
    genomes = np.array([list(map(int, "00100011001010100110001")), list(map(int, "10101110100011111101111"))],
                       np.uint8)
    values, conv = prob.evaluator(genomes)
    assert conv.all()
    scene = ensemble_scenes(cfg)[0]
    for r, g in enumerate(genomes):
        text = "".join(map(str, g))
        ramp = frictional_ramp(scene, text, Friction(0.3, 0.3), cfg.scene.loads(), 150, 1e-8)
        sel = ramp.loads >= 0.04 - 1e-12
        expected = np.mean([_hand_slope(ramp.loads[sel], ramp.forces[sel, p]) for p in (1, 2)])
        assert values[r, 0] == pytest.approx(expected, abs=1e-12)
        assert values[r, 1] == 23 - g.sum()


def test_a_rearranged_ramp_is_no_value(tmp_path):
    # without friction C* rearranges near 0.07 (the LAMMPS runs of the friction issue): inside 0.04-0.1
    cfg, _ = load_config(_write(tmp_path, mu=0.0))
    values, conv = friction_problem(cfg).evaluator(np.array([list(map(int, "00100011001010100110001"))], np.uint8))
    assert not conv[0] and np.isnan(values[0, 0])


def test_over_an_ensemble_the_mean_or_the_worst_of_the_draws(tmp_path):
    extra = "  polydispersity: 0.02\n  seed: 7\n  ensemble: {size: 3}\n"
    mean_cfg, _ = load_config(_write(tmp_path, extra=extra, name="m.yaml",
                                     objectives="  - {name: S, kind: slope, particles: [3], loads: [0.04, 0.1]}\n"))
    worst_cfg, _ = load_config(_write(tmp_path, extra=extra, name="w.yaml",
                                      objectives="  - {name: S, kind: slope, particles: [3], loads: [0.04, 0.1], "
                                                 "over: worst}\n"))
    g = np.array([list(map(int, "10101110100011111101111"))], np.uint8)
    draws = []
    for seed in (7, 8, 9):
        from granforce.dem.scene import lattice_scene

        scene = lattice_scene(polydispersity=0.02, seed=seed, load=0.02)
        ramp = frictional_ramp(scene, "10101110100011111101111", Friction(0.3, 0.3), mean_cfg.scene.loads(), 150, 1e-8)
        sel = ramp.loads >= 0.04 - 1e-12
        draws.append(_hand_slope(ramp.loads[sel], ramp.forces[sel, 2]))
    assert len(set(draws)) == 3   # the draws differ
    assert friction_problem(mean_cfg).evaluator(g)[0][0, 0] == pytest.approx(np.mean(draws), abs=1e-12)
    assert friction_problem(worst_cfg).evaluator(g)[0][0, 0] == pytest.approx(min(draws), abs=1e-12)


def test_evolve_on_a_friction_scene(tmp_path, capsys):
    cfg = _write(tmp_path)
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}.h5"
        assert run_cli(["evolve", str(cfg), "--seed", "3", "--population", "4", "--generations", "2", "--out", str(out),
                        "--json"]) == 0
        outs.append(json.loads(capsys.readouterr().out))
    assert outs[0]["best"] == outs[1]["best"]     # the same seed, the same run
    best = outs[0]["best"]
    with h5py.File(tmp_path / "run0.h5") as h5:
        genome = h5["best"].attrs["genome"]
        stored = float(h5["best/objectives"][0])
        assert "friction" in h5.attrs["config_yaml"] and int(h5.attrs["seed"]) == 3
    cfg_obj, _ = load_config(cfg)
    value, conv = friction_problem(cfg_obj).evaluator(np.array([list(map(int, genome))], np.uint8))
    assert conv[0] and value[0, 0] == pytest.approx(stored, abs=1e-12)
    assert best["genome"] == genome


def test_a_search_on_quasi_static_ramps_reports_mds_value_of_its_best(tmp_path, capsys):
    cfg = _write(tmp_path, extra="  ramp_solver: quasistatic\n")
    out = tmp_path / "run.h5"
    assert run_cli(["evolve", str(cfg), "--seed", "2", "--population", "4", "--generations", "2", "--out", str(out),
                    "--json"]) == 0
    best = json.loads(capsys.readouterr().out)["best"]
    cfg_obj, _ = load_config(cfg)
    scene = ensemble_scenes(cfg_obj)[0]
    ramps = {solver: frictional_ramp(scene, best["genome"], Friction(0.3, 0.3), cfg_obj.scene.loads(), 150, 1e-8,
                                     solver=solver) for solver in ("quasistatic", "md")}
    sel = ramps["md"].loads >= 0.04 - 1e-12
    by_hand = {solver: _hand_slope(r.loads[sel], r.forces[sel, 2]) for solver, r in ramps.items()}
    assert best["objectives"]["S3"] == pytest.approx(by_hand["quasistatic"], abs=1e-12)
    assert best["objectives_md"]["S3"] == pytest.approx(by_hand["md"], abs=1e-12)
    # the quasi-static ramp is md's to the accuracy tests/test_quasistatic_ramp.py holds
    assert abs(best["objectives"]["S3"] - best["objectives_md"]["S3"]) < 0.01
    with h5py.File(out) as h5:
        assert float(h5["best/objectives_md"][0]) == best["objectives_md"]["S3"]
        assert json.loads(h5.attrs["solver"])["ramp_solver"] == "quasistatic"


def test_a_random_search_on_quasi_static_ramps_reports_mds_value_of_its_best(tmp_path, capsys):
    cfg = _write(tmp_path, extra="  ramp_solver: quasistatic\n")
    assert run_cli(["random-search", str(cfg), "--n", "3", "--seed", "1", "--json"]) == 0
    best = json.loads(capsys.readouterr().out)["best"]
    cfg_obj, _ = load_config(cfg)
    ramp = frictional_ramp(ensemble_scenes(cfg_obj)[0], best["genome"], Friction(0.3, 0.3), cfg_obj.scene.loads(), 150,
                           1e-8)
    sel = ramp.loads >= 0.04 - 1e-12
    assert best["objectives_md"]["S3"] == pytest.approx(_hand_slope(ramp.loads[sel], ramp.forces[sel, 2]), abs=1e-12)


@pytest.mark.parametrize("body,message", [
    ("scene: {load: 0.01}\nobjectives:\n  - {name: S, kind: slope, particles: [3], loads: [0.04, 0.1]}\n",
     "key 'objectives.0': a slope is measured along the frictional ramp; it needs scene.friction and a scene.load sweep"),
    (RAMP.replace("MU", "0.3").replace("EXTRA", "") + "objectives:\n  - {name: S, kind: slope, particles: [3], loads: [0.01, 0.3]}\n",
     "key 'objectives.0.loads': [0.01, 0.3] must be an increasing range inside the scene.load sweep (0.02 to 0.1)"),
    (RAMP.replace("MU", "0.3").replace("EXTRA", "") + "objectives:\n  - {name: O, kind: force, particles: [3], wall: top}\n",
     "key 'objectives.0': a friction scene's states follow the load path; measure it with kind slope, or a force on "
     "the bottom wall at the path's end, not force on the top wall"),
    (RAMP.replace("MU", "0.3").replace("EXTRA", "") + "objectives:\n  - {name: S, kind: slope, particles: [3], loads: [0.04, 0.1], over: worst}\n",
     "key 'objectives.0.over': needs scene.ensemble (the draws it is taken over)"),
    (RAMP.replace("MU", "0.3").replace("EXTRA", "  ensemble: {size: 3}\n") + "objectives:\n  - {name: S, kind: slope, particles: [3], loads: [0.04, 0.1]}\n",
     "key 'scene': ensemble needs polydispersity > 0: every draw of a monodisperse packing is the same"),
    ("scene: {polydispersity: 0.01, ensemble: {size: 3}}\n",
     "key 'scene': ensemble needs scene.friction (its draws are ramps; docs/config.md)"),
    (RAMP.replace("MU", "0.3").replace("EXTRA", "") + "objectives:\n  - {name: S, kind: slope, particles: [7], loads: [0.04, 0.1]}\n",
     "key 'objectives.0.particles': particle 7 does not touch the bottom wall (those that do: [1, 2, 3, 4, 5])"),
])
def test_bad_design_input_gives_one_line(tmp_path, capsys, body, message):
    p = tmp_path / "bad.yaml"
    p.write_text(body)
    assert run_cli(["evolve", str(p), "--out", str(tmp_path / "x.h5")]) == 2
    assert capsys.readouterr().err.strip() == f"granforce: error: {p}: {message}"
    assert not (tmp_path / "x.h5").exists()


def test_a_slope_search_counts_rearranged_ramps_apart_from_unconverged(tmp_path, capsys):
    """The new-user issue, item 4: a pattern whose ramp converged at every step but rearranged
    inside the slope's range is excluded with that reason, not counted as not converged; each
    such archive row is checked against `simulate`'s own ramp of the pattern."""
    from tests.conftest import ROOT

    config = str(ROOT / "configs" / "friction_slope.yaml")
    run = tmp_path / "slope.h5"
    assert run_cli(["evolve", config, "--seed", "1", "--population", "8", "--generations", "2", "--out", str(run),
                    "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    with h5py.File(run) as h5:
        genomes, reason = h5["archive/genomes"][:], h5["archive/reason"][:]
        converged = h5["archive/converged"][:]
        codes = json.loads(h5["archive/reason"].attrs["codes"])
    assert codes["2"] == "rearranged inside a slope's range" and codes["1"] == "not converged"
    assert summary["rearranged"] == int((reason == 2).sum()) > 0
    assert summary["not_converged"] == int((reason == 1).sum())
    assert np.array_equal(reason == 0, converged)
    lo, hi = 0.08, 0.2   # the config's slope range
    for g in genomes[reason == 2][:2]:
        assert run_cli(["simulate", config, "--genome", "".join(map(str, g)), "--json"]) == 0
        ramp = json.loads(capsys.readouterr().out)
        loads = np.array(ramp["loads"])
        inside = (loads >= lo - 1e-12) & (loads <= hi + 1e-12)
        assert all(np.array(ramp["converged"])[loads <= hi + 1e-12])
        assert any(np.array(ramp["rearranged"])[inside])
