"""granforce fit-law: Hertz fits of the paper's Instron compressions (Fig. 3B/C).

Published targets (../shared/reference/README.md, the paper): k_soft about 0.34 ± 0.03 MPa,
k_stiff about 1 MPa (1.0-1.15), the empty shell about 0.2 MPa; above the Field's metal melting
point (62 C) a stiff particle turns soft."""
from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import DATA, run_cli
from granforce.errors import UserError
from granforce.experiments.instron import Trial, fit_trial, read_instron_csv, read_trials

STIFFNESS = DATA / "experiments" / "particle_stiffness"
TEMPS = [27, 35.8, 42.3, 52.6, 61.8, 66.5, 75.7]
GROUPS = "1-2,3-5,6-8,9-11,12-14,15-16,17-19"


def _synthetic(k_Pa, exponent=1.5, prefactor=None, n_pre=200, n=20000, step_mm=1e-4, R=6e-3):
    """A compression that is exactly F = 4/3 k sqrt(R) d^1.5 (or c d^n) from the sample before
    the first loaded one, d = half the crosshead travel."""
    x0 = 0.7
    travel = np.concatenate([np.zeros(n_pre), np.arange(1, n + 1) * step_mm])
    d_m = travel / 2 * 1e-3
    if prefactor is None:
        F = 4 / 3 * k_Pa * np.sqrt(R) * d_m**1.5
    else:
        F = prefactor * (d_m * 1e3) ** exponent
    t = np.arange(travel.size) * 0.02
    return Trial("synthetic", t, x0 + travel, F)


def test_recovers_the_modulus_of_an_exact_hertz_curve():
    tr = _synthetic(0.34e6)
    # contact_force 0: the first loaded sample is one step (5e-5 mm of d) after contact
    fit = fit_trial(tr, contact_force=0.0, window=(0.0, 1.5))
    assert fit.k_Pa == pytest.approx(0.34e6, rel=1e-3)
    assert fit.exponent == pytest.approx(1.5, abs=2e-3)
    assert fit.r2 > 0.99999


def test_free_exponent_sees_a_non_hertzian_law():
    tr = _synthetic(None, exponent=1.85, prefactor=5.0)
    fit = fit_trial(tr, contact_force=0.0, window=(0.0, 1.5))
    assert fit.exponent == pytest.approx(1.85, abs=2e-3)
    assert fit.prefactor == pytest.approx(5.0, rel=5e-3)
    assert fit.r2 < 0.999   # the fixed 3/2 law no longer fits it closely


@pytest.mark.parametrize("name, lo, hi", [
    ("softparticles", 0.31, 0.37),     # 0.34 ± 0.03 MPa
    ("stiffparticles1", 1.0, 1.2),     # about 1.0-1.15 MPa
    ("emptyparticles", 0.15, 0.25),    # about 0.2 MPa
])
def test_published_moduli(name, lo, hi):
    fits = [fit_trial(t) for t in read_trials(STIFFNESS / f"{name}.mat")]
    k = np.array([f.k_MPa for f in fits])
    assert lo < k.mean() < hi
    if name == "softparticles":
        assert k.std(ddof=1) < 0.04 and len(fits) == 7


def test_stiff_particles_are_less_hertzian_than_soft_ones():
    soft = np.mean([fit_trial(t).exponent for t in read_trials(STIFFNESS / "softparticles.mat")])
    stiff = np.mean([fit_trial(t).exponent for t in read_trials(STIFFNESS / "stiffparticles1.mat")])
    assert stiff > soft + 0.3 and stiff > 1.7


def test_heating_above_the_melting_point_softens(tmp_path, capsys):
    plot = tmp_path / "fig3.png"
    assert run_cli(["fit-law", str(STIFFNESS / "allstiffdata.mat"), "--groups", GROUPS, "--temperatures",
                    ",".join(map(str, TEMPS)), "--plot", str(plot), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    k = {T: g["k_mean_MPa"] for T, g in zip(TEMPS, out["groups"])}
    assert len(out["groups"]) == 7 and sum(len(g["trials"]) for g in out["groups"]) == 19
    for T in TEMPS:
        if T < 62:      # Field's metal still solid: stiff
            assert 0.95 < k[T] < 1.3, (T, k[T])
        else:           # molten core: as soft as a soft particle
            assert 0.31 < k[T] < 0.37, (T, k[T])
    assert plot.stat().st_size > 10_000


def test_cli_reports_k_ratio(capsys):
    assert run_cli(["fit-law", str(STIFFNESS / "softparticles.mat"), str(STIFFNESS / "stiffparticles1.mat"),
                    "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert 0.31 < out["k_mean_MPa"] < 0.37 and len(out["trials"]) == 7
    assert out["k_std_MPa"] == pytest.approx(np.std([t["k_MPa"] for t in out["trials"]], ddof=1))
    # the paper's scenes use k_stiff / k_soft = 3 (about 1 MPa / 0.34 MPa)
    assert abs(out["k_ratio"] - 3.0) < 0.4


def test_instron_csv_matches_an_independent_parse():
    path = DATA / "experiments" / "fig4_output_force" / "random1" / "random1_1_head.csv"
    lines = path.read_text().splitlines()
    assert lines[0] == "" and lines[2] == "(s),(mm),(N)"       # the export's quirks are in the copy
    raw = np.array([[float(v.strip('"')) for v in ln.split(",")] for ln in lines[3:]])
    tr = read_instron_csv(path)
    np.testing.assert_array_equal(np.stack([tr.time, tr.displacement, tr.force], 1), raw)


def test_csv_units_and_errors(tmp_path):
    p = tmp_path / "kn.csv"
    p.write_text('Time,Displacement,Force\n(s),(in),(kN)\n"0.0","1.0","0.002"\n"0.02","2.0","0.003"\n"0.04","3","0.004"\n')
    tr = read_instron_csv(p)
    np.testing.assert_allclose(tr.displacement, [25.4, 50.8, 76.2])
    np.testing.assert_allclose(tr.force, [2.0, 3.0, 4.0])
    p.write_text('Time,Displacement,Force\n(s),(mm),(N)\n"0.0","1.0","0.002"\n"0.02","x","0.003"\n')
    with pytest.raises(UserError, match="line 4"):
        read_instron_csv(p)
    p.write_text('Time,Force\n1,2\n')
    with pytest.raises(UserError, match="Displacement"):
        read_instron_csv(p)
    p.write_text('Time,Displacement,Force\n(s),(furlong),(N)\n1,2,3\n')
    with pytest.raises(UserError, match="furlong"):
        read_instron_csv(p)


def test_bad_input_is_one_line(tmp_path, capsys):
    soft = str(STIFFNESS / "softparticles.mat")
    for args, word in [
        (["fit-law", soft, "--window", "1.5,0.01"], "--window"),
        (["fit-law", soft, "--window", "a,b"], "--window"),
        (["fit-law", str(tmp_path / "nope.mat")], "nope.mat"),
        (["fit-law", soft, soft, "--groups", "1-2"], "--groups"),
        (["fit-law", soft, "--groups", "1-2,3-9"], "3-9"),
        (["fit-law", soft, "--groups", "1-2,3-4", "--temperatures", "20"], "--temperatures"),
        (["fit-law", soft, "--temperatures", "20"], "--groups"),
        (["fit-law", soft, "--radius", "0"], "--radius"),
    ]:
        capsys.readouterr()
        assert run_cli(args) == 2, args
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and word in err, (args, err)
    junk = tmp_path / "junk.mat"
    junk.write_text("not matlab")
    assert run_cli(["fit-law", str(junk)]) == 2
    assert "junk.mat" in capsys.readouterr().err
