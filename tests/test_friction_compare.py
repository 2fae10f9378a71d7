"""compare and fit-friction on a friction scene: the Instron exports read as a by-hand parse
does, the frictional ramp against what the friction issue measured with LAMMPS and in the lab,
the modulus scale's homogeneity, and fit-friction recovering a known mu from curves made with it."""
from __future__ import annotations

import csv
import json
import shutil

import numpy as np
import pytest

from granforce.experiments.compare_friction import fit_friction, read_instron
from granforce.config import load_config, scene_from_config
from granforce.dem.laws.friction import Friction
from granforce.dem.friction.ramp import frictional_ramp
from tests.conftest import REFERENCE, ROOT, run_cli

EXPERIMENTS = REFERENCE / "experiments"


def test_an_instron_export_reads_as_a_plain_parse_does():
    path = EXPERIMENTS / "fig4_output_force" / "vshape" / "exp_1.csv"
    lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
    data = np.array([[float(c.strip('"')) for c in ln.split(",")] for ln in lines[2:]])
    run = read_instron(path)
    np.testing.assert_array_equal(run.displacement_mm, data[:, 1])
    np.testing.assert_array_equal(run.force_N, data[:, 2])
    # travel from the first sample at >= 4 N to the first at >= 10 N, by a loop
    first = {}
    for disp, force in data[:, 1:]:
        for level in (4.0, 10.0):
            if level not in first and force >= level:
                first[level] = disp
    assert run.travel(4.0, 10.0) == pytest.approx(first[10.0] - first[4.0], abs=1e-12)


def test_compare_on_the_instron_ramp_matches_the_lab_and_lammps(tmp_path, capsys):
    plot = tmp_path / "cmp.png"
    assert run_cli(["compare", "--config", str(ROOT / "configs" / "friction_ramp.yaml"), "--json",
                    "--plot", str(plot)]) == 0
    payload = json.loads(capsys.readouterr().out)
    rows = {p["name"]: p for p in payload["packings"]}
    # the friction issue, with LAMMPS on the same scene: without friction every packing rearranges
    # inside the experiment's range, at 0.065-0.08, 0.10-0.11 and 0.13-0.145 F_i/(k D^2)
    kd2 = 0.349e6 * 0.012 ** 2
    for name, (lo, hi) in {"best solution C*": (0.065, 0.08), "Random 1": (0.10, 0.11),
                           "Random 2": (0.13, 0.145)}.items():
        assert lo - 1e-9 <= rows[name]["first_rearranged_N_mu0"] / kd2 <= hi + 1e-9, name
        # with mu = 0.3 none does, as in the lab
        assert rows[name]["first_rearranged_N_mu"] is None
    # the measured slopes are the paper's O0_exp (0.50, 0.32, 0.13 to two digits)
    for p in payload["packings"]:
        assert p["O0_exp"] == pytest.approx(p["O0_exp_paper"], abs=0.005)
    # C* and Random 1 within about 0.04 of the measured slope (the LAMMPS); Random 2 far off
    assert abs(rows["best solution C*"]["slope_mu"] - 0.50) < 0.05
    assert abs(rows["Random 1"]["slope_mu"] - 0.32) < 0.04
    assert 0.21 <= rows["Random 2"]["slope_mu"] <= 0.40
    # the Instron crosshead travelled 2.8-3.3 mm (mean of each packing's runs) from 4 to 10 N
    for p in payload["packings"]:
        assert 2.7 <= np.mean(p["travel_exp_mm"]) <= 3.4
        assert p["travel_sim_mm"] > 4.5    # the simulated packing is too compliant
    assert plot.stat().st_size > 10_000


def test_one_ramp_serves_every_modulus_scale():
    """Moduli s k under s F: the displacements of k under F, up to md's drag time scale, which a
    quasi-static ramp hardly feels (the claim behind the modulus scale of compare and fit-friction)."""
    from granforce.dem.friction import md as fm
    from granforce.dem.relax.md import md_timestep
    from granforce.dem.scene import paper_scene

    scene = paper_scene(0.02)
    g = np.frombuffer(b"10101110100011111101111", np.uint8) - 48
    friction = Friction(0.3, 0.3)
    tops = []
    for s in (1.0, 2.0):
        k = scene.stiffness(g).astype(float) * s
        state = fm.start_state(scene, k, friction, 0.02 * s)
        for i, load in enumerate(np.array([0.02, 0.04, 0.06, 0.08]) * s):
            fm.advance(scene, k, friction, state, load, 0 if i == 0 else 1000, md_timestep(3.0 * s), 1e-9 * load,
                       2_000_000)
        tops.append(state.q.copy())
    # measured 2026-12-23: 4e-4 D for a disk, 3e-5 D for the top wall; the travels compared are 0.4 D
    assert np.abs(tops[0] - tops[1]).max() < 1e-3
    assert abs(tops[0][-1] - tops[1][-1]) < 1e-4


def _synthetic_experiments(tmp_path, mu: float, cfg, noise: float):
    """The three Fig. 4 packings with Fig. 4E tables made by the ramp at ``mu`` plus seeded
    noise (error column = the noise's size), and no Instron exports."""
    scene = scene_from_config(cfg)
    units = cfg.scene.units
    loads = cfg.scene.loads()
    rng = np.random.default_rng(5)
    rows = list(csv.DictReader(open(EXPERIMENTS / "fig4_configs.csv")))
    for r in rows:
        ramp = frictional_ramp(scene, r["genome"].strip(), Friction(mu, mu), loads, cfg.scene.ramp_steps, cfg.solver.tol)
        fi = np.asarray(units.force_N(loads))[1:-1]
        fo = np.interp(fi, units.force_N(loads), ramp.forces[:, 2] * units.force_N(loads))
        fo = fo + noise * rng.standard_normal(fo.size)
        out = tmp_path / r["summary_file"]
        out.parent.mkdir(parents=True, exist_ok=True)
        with open(out, "w") as fh:
            fh.write("Input Force [N],Output Force [N],Error\n")
            for a, b in zip(fi, fo):
                fh.write(f"{a:.6f},{b:.6f},{noise:.6f}\n")
    shutil.copy(EXPERIMENTS / "fig4_configs.csv", tmp_path / "fig4_configs.csv")
    return tmp_path


def test_fit_friction_recovers_the_mu_its_curves_were_made_with(tmp_path):
    cfg_path = tmp_path / "short.yaml"
    cfg_path.write_text("scene:\n  units: {k_soft_MPa: 0.349}\n  load: {start: 0.06, stop: 0.2, count: 8}\n"
                        "  ramp_steps: 300\n  friction: {mu: 0.3}\nsolver: {method: md, tol: 1.0e-8}\n")
    cfg, _ = load_config(cfg_path)
    folder = _synthetic_experiments(tmp_path / "exp", 0.45, cfg, noise=0.01)
    fit = fit_friction(folder, scene_from_config(cfg), cfg.scene.friction.law(), cfg.scene.loads(),
                       cfg.scene.ramp_steps, cfg.solver.tol, cfg.solver.max_steps, cfg.scene.units, threshold=3.0,
                       scan=(0.2, 0.45, 0.8))
    assert fit.mu == pytest.approx(0.45, abs=max(0.03, 3 * fit.mu_err))
    # the noise is the error bar: chi2 per point about 1, and every packing explained
    assert all(0.2 < c < 3.0 for c in fit.chi2.values()), fit.chi2
    assert fit.unexplained == []
    assert all(v.grid_mu == 0.45 and 0.2 < v.mu < 0.8 and v.chi2 <= v.grid_chi2 for v in fit.best_mu_alone.values())


def test_fit_friction_refuses_a_frictionless_config(capsys):
    assert run_cli(["fit-friction", str(ROOT / "configs" / "feasibility.yaml")]) == 2
    assert capsys.readouterr().err.strip() == (
        f"granforce: error: {ROOT / 'configs' / 'feasibility.yaml'}: fit-friction needs scene.friction (its "
        "tangential model and kt_ratio; mu is fitted): see configs/friction_ramp.yaml")


# ---- each packing's own best mu, and the joint fit, against chi2 computed here ----------------

def _measured(name: str, threshold: float = 4.0):
    """F_i, F_o,3 and the error of a packing's Fig. 4E table above ``threshold``, by a plain parse."""
    row = next(r for r in csv.DictReader(open(EXPERIMENTS / "fig4_configs.csv")) if r["name"] == name)
    lines = (EXPERIMENTS / row["summary_file"].strip()).read_text().splitlines()
    data = np.array([[float(c) for c in ln.split(",")] for ln in lines[1:] if ln.strip()])
    keep = (data[:, 0] > threshold) & (data[:, 2] > 0)
    return row["genome"].strip(), data[keep, 0], data[keep, 1], data[keep, 2]


def _ramp(cfg, name: str, mu: float):
    """The package's ramp of packing ``name`` at ``mu`` (disks and walls): loads (N), F_o,3 / F_i."""
    from dataclasses import replace

    genome = _measured(name)[0]
    law = replace(cfg.scene.friction.law(), mu=mu, mu_wall=mu)
    loads = cfg.scene.loads()
    ramp = frictional_ramp(scene_from_config(cfg), genome, law, loads, cfg.scene.ramp_steps, cfg.solver.tol,
                           cfg.solver.max_steps)
    return np.asarray(cfg.scene.units.force_N(loads)), ramp.forces[:, 2]


def _chi2_rms_of(ramp, name: str, scale: float = 1.0):
    """chi2 per point and RMS (N) of a ramp against the measured curve, the ramp read at
    F_i / scale by linear interpolation."""
    loads_N, fo3 = ramp
    _, fi, fo, err = _measured(name)
    ok = np.isfinite(fo3)
    assert loads_N[ok].min() <= (fi / scale).min() and (fi / scale).max() <= loads_N[ok].max()
    sim = np.interp(fi / scale, loads_N[ok], fo3[ok]) * fi
    return float(np.mean(((sim - fo) / err) ** 2)), float(np.sqrt(np.mean((sim - fo) ** 2)))


def _chi2_rms(cfg, name: str, mu: float, scale: float = 1.0):
    return _chi2_rms_of(_ramp(cfg, name, mu), name, scale)


def _only(tmp_path, names):
    """An experiments folder with only the packings ``names`` of fig4_configs.csv."""
    rows = list(csv.DictReader(open(EXPERIMENTS / "fig4_configs.csv")))
    with open(tmp_path / "fig4_configs.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            if r["name"] in names:
                w.writerow(r)
                out = tmp_path / r["summary_file"].strip()
                out.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy(EXPERIMENTS / r["summary_file"].strip(), out)
    return tmp_path


def test_a_packing_is_judged_at_its_lowest_chi2_refined_between_the_scan_points(tmp_path):
    """C* on the Instron ramp: over mu = 0.3, 0.5, 0.7 the RMS is lowest at 0.7, where chi2 per
    point is above 4, and chi2 is lowest at 0.5, where it is below 4 (the issue's 3.6). The fit
    must report the chi2 minimum (refined between 0.3 and 0.7) and not call C* unexplained."""
    cfg, _ = load_config(ROOT / "configs" / "friction_ramp.yaml")
    name, scan = "best solution C*", (0.3, 0.5, 0.7)
    here = {mu: _chi2_rms(cfg, name, mu) for mu in scan}
    by_chi2 = min(scan, key=lambda m: here[m][0])
    by_rms = min(scan, key=lambda m: here[m][1])
    assert by_rms != by_chi2 and here[by_rms][0] > 4.0 >= here[by_chi2][0], here   # the case of the bug
    fit = fit_friction(_only(tmp_path, [name]), scene_from_config(cfg), cfg.scene.friction.law(), cfg.scene.loads(),
                       cfg.scene.ramp_steps, cfg.solver.tol, cfg.solver.max_steps, cfg.scene.units, scan=scan)
    alone = fit.best_mu_alone[name]
    assert alone.grid_mu == by_chi2 and not alone.at_scan_edge
    assert alone.grid_chi2 == pytest.approx(here[by_chi2][0], rel=1e-9)
    # refined between the neighbours, no worse than the grid, and the ramp solved there says so
    assert 0.3 < alone.mu < 0.7 and alone.chi2 <= alone.grid_chi2
    chi2_at, rms_at = _chi2_rms(cfg, name, alone.mu)
    assert alone.chi2 == pytest.approx(chi2_at, rel=1e-9) and alone.rms_N == pytest.approx(rms_at, rel=1e-9)
    assert name not in fit.unexplained
    # the joint fit (here of C* alone) is no worse than the best of the scan
    assert fit.chi2[name] <= here[by_chi2][0] + 1e-9
    assert fit.chi2[name] == pytest.approx(_chi2_rms(cfg, name, fit.mu)[0], rel=1e-9)


@pytest.mark.parametrize("fit_scale", [False, True])
def test_the_joint_fit_and_each_packing_alone_are_no_worse_than_the_scan(tmp_path, fit_scale):
    """All three packings on a short ramp: chi2 computed here over the scan (and, with a modulus
    scale, over a grid of scales) bounds the joint fit's total chi2 from above; each packing's
    own best mu is its scan's lowest chi2, refined, with the chi2 the ramp gives there; and the
    packings called unexplained are exactly those whose chi2 per point there is above 4."""
    cfg_path = tmp_path / "short.yaml"
    cfg_path.write_text("scene:\n  units: {k_soft_MPa: 0.349}\n  load: {start: 0.06, stop: 0.2, count: 8}\n"
                        "  ramp_steps: 300\n  friction: {mu: 0.3}\nsolver: {method: md, tol: 1.0e-8}\n")
    cfg, _ = load_config(cfg_path)
    names = [r["name"] for r in csv.DictReader(open(EXPERIMENTS / "fig4_configs.csv"))]
    scan = (0.1, 0.3, 0.6, 1.0)
    fit = fit_friction(EXPERIMENTS, scene_from_config(cfg), cfg.scene.friction.law(), cfg.scene.loads(),
                       cfg.scene.ramp_steps, cfg.solver.tol, cfg.solver.max_steps, cfg.scene.units, fit_scale=fit_scale,
                       scan=scan)
    assert set(fit.chi2) == set(names)
    loads_N = np.asarray(cfg.scene.units.force_N(cfg.scene.loads()))
    fi_all = np.concatenate([_measured(n)[1] for n in names])
    lo, hi = max(1.0, fi_all.max() / loads_N.max()) * 1.001, fi_all.min() / loads_N.min() * 0.999
    scales = np.linspace(lo, hi, 12) if fit_scale else [1.0]
    ramps = {mu: {n: _ramp(cfg, n, mu) for n in names} for mu in scan}
    grid_total = min(sum(_chi2_rms_of(ramps[mu][n], n, s)[0] for n in names) for mu in scan for s in scales)
    assert sum(fit.chi2.values()) <= grid_total * (1 + 1e-9), (fit.mu, fit.scale, fit.chi2, grid_total)
    at_fit = {n: _chi2_rms_of(_ramp(cfg, n, fit.mu), n, fit.scale) for n in names}
    for n in names:
        assert fit.chi2[n] == pytest.approx(at_fit[n][0], rel=1e-9) and fit.rms_N[n] == pytest.approx(at_fit[n][1],
                                                                                                         rel=1e-9)
        alone = fit.best_mu_alone[n]
        on_scan = {mu: _chi2_rms_of(ramps[mu][n], n, fit.scale)[0] for mu in scan}
        assert alone.grid_mu == min(scan, key=on_scan.get)
        assert alone.grid_chi2 == pytest.approx(min(on_scan.values()), rel=1e-9)
        assert alone.at_scan_edge == (alone.grid_mu in (scan[0], scan[-1]))
        i = scan.index(alone.grid_mu)
        assert scan[max(i - 1, 0)] <= alone.mu <= scan[min(i + 1, len(scan) - 1)] and alone.chi2 <= alone.grid_chi2
        chi2_at, rms_at = _chi2_rms_of(_ramp(cfg, n, alone.mu), n, fit.scale)
        assert alone.chi2 == pytest.approx(chi2_at, rel=1e-9) and alone.rms_N == pytest.approx(rms_at, rel=1e-9)
        assert (n in fit.unexplained) == (chi2_at > 4.0)
        if min(on_scan.values()) <= 4.0:
            assert n not in fit.unexplained
