"""enumerate on friction scenes (granforce.pipeline.friction.enumeration): every allowed pattern
relaxed along its own path, its optimum the best of them. Checked against each pattern relaxed
here by granforce.dem.composed.friction.relax (and granforce.dem.friction.ramp.frictional_ramp on
the paper's scene) and valued by this file's own fit; an interrupted run resumed against the
uninterrupted one; the estimate's refusal on the paper's 2^23; the refusals in one line."""
from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from granforce.config.composed import composed_scene_from_config
from granforce.config.load import load_config, parse_config
from granforce.design.friction import enumeration
from granforce.dem.composed import friction as cf
from tests.conftest import run_cli
from tests.test_composed_friction_search import SLOPE, _own_slope, _text

# rows 2, 1, 2 as a file: 32 patterns (a composed scene takes no pattern constraints)
FIVE = "# width 2.0\nx,y,radius\n0.5,0.5,0.5\n1.5,0.5,0.5\n1.0,1.3660254037844386,0.5\n" \
       "0.5,2.232050807568877,0.5\n1.5,2.232050807568877,0.5\n"


def _patterns(n=5):
    idx = np.arange(1 << n)
    return ((idx[:, None] >> np.arange(n)) & 1).astype(np.uint8)


def _five(tmp_path, law, top, objectives) -> str:
    (tmp_path / "five.csv").write_text(FIVE)
    return _text(law, "walls", top, objectives=objectives, disks="five.csv")


def _run(args, capsys) -> dict:
    capsys.readouterr()
    assert run_cli(args) == 0
    return json.loads(capsys.readouterr().out)


def test_a_box_s_optimum_is_the_best_of_its_patterns_relaxed_here(tmp_path, capsys):
    """A fixed box, linear springs, mu = 0.3: the certified best floor force on bottom disk 2 is
    the largest of the 16 allowed patterns, each relaxed by cf.relax and read here."""
    text = _five(tmp_path, "linear", "fixed", "  - {name: F, kind: force, particles: [2]}\n")
    path = tmp_path / "box.yaml"
    path.write_text(text)
    out = _run(["enumerate", str(path), "--json"], capsys)
    cfg = load_config(path)[0]
    scene = composed_scene_from_config(cfg)
    own = []
    for g in _patterns():
        run = cf.relax(scene, scene.stiffness(g), cfg.scene.friction.law(), None, tol=1e-10)
        own.append(run.stages[-1].floor[1] if run.converged else np.nan)
    best = int(np.nanargmax(own))
    assert out["patterns"] == 32 and out["converged"] == int(np.isfinite(own).sum())
    assert out["optimum"]["genome"] == "".join(map(str, _patterns()[best]))
    assert out["optimum"]["value"] == pytest.approx(own[best], rel=1e-12)
    assert out["flagged"] is None and out["excluded"]["not converged"] == int(np.isnan(own).sum())


def test_a_ramp_s_best_slope_and_its_file(tmp_path, capsys):
    """Under a load ramp (harmonic, mu = 0.3): the best slope of 16 patterns is this file's fit of
    the best relaxation, and the file holds every pattern's value in the enumeration's order."""
    text = _five(tmp_path, "harmonic", "load", "  - {name: S, kind: slope, particles: [1, 2], loads: [0.01, 0.03]}\n")
    path = tmp_path / "ramp.yaml"
    path.write_text(text)
    out_h5, png = tmp_path / "e.h5", tmp_path / "e.png"
    out = _run(["enumerate", str(path), "--json", "--out", str(out_h5), "--plot", str(png)], capsys)
    cfg = load_config(path)[0]
    scene = composed_scene_from_config(cfg)
    own = np.array([_own_slope(scene, cfg.scene.friction.law(), g, cfg.scene.loads(), (0, 1)) for g in _patterns()])
    best = int(np.nanargmax(own))
    assert out["optima"]["S"]["genome"] == "".join(map(str, _patterns()[best]))
    assert out["optima"]["S"]["value"] == pytest.approx(own[best], rel=1e-12)
    with h5py.File(out_h5) as h5:
        assert h5.attrs["kind"] == "enumerate-friction" and h5.attrs["config_yaml"] == text
        np.testing.assert_array_equal(h5["genomes"][:], _patterns())
        np.testing.assert_allclose(h5["values"][:, 0], own, rtol=1e-12)
        assert h5["optima/S"].attrs["genome"] == out["optima"]["S"]["genome"]
    assert png.stat().st_size > 0
    assert not (tmp_path / "e.h5.progress").exists()


def test_an_interrupted_enumeration_resumes_to_the_same_file(tmp_path, capsys, monkeypatch):
    """Stopped after two chunks of eight (Ctrl-C in the third), `--resume` ends with the values of
    the run that was never stopped, bit for bit."""
    text = _five(tmp_path, "linear", "fixed", "  - {name: F, kind: force, particles: [2]}\n")
    path = tmp_path / "box.yaml"
    path.write_text(text)
    monkeypatch.setattr(enumeration, "CHUNK", 8)
    whole = tmp_path / "whole.h5"
    _run(["enumerate", str(path), "--json", "--out", str(whole)], capsys)
    real, calls = enumeration.value_patterns, [0]

    def stop_in_the_third_chunk(problem, indices):
        if indices.size > 1:   # a chunk, not the estimate's single patterns
            calls[0] += 1
            if calls[0] == 3:
                raise KeyboardInterrupt
        return real(problem, indices)

    monkeypatch.setattr(enumeration, "value_patterns", stop_in_the_third_chunk)
    cut = tmp_path / "cut.h5"
    capsys.readouterr()
    assert run_cli(["enumerate", str(path), "--json", "--out", str(cut)]) == 130
    assert "--resume" in capsys.readouterr().err and not cut.exists()
    assert sorted(p.name for p in (tmp_path / "cut.h5.progress").glob("*.npz")) == [
        "case0_000000000000.npz", "case0_000000000003.npz", "case0_000000000011.npz"]
    monkeypatch.setattr(enumeration, "value_patterns", real)
    _run(["enumerate", str(path), "--json", "--out", str(cut), "--resume"], capsys)
    with h5py.File(whole) as a, h5py.File(cut) as b:
        np.testing.assert_array_equal(a["values"][:], b["values"][:])
        np.testing.assert_array_equal(a["reason"][:], b["reason"][:])


def test_the_paper_scene_s_2_to_the_23_is_refused_with_its_estimate(tmp_path, capsys):
    """The paper's scene with friction: 2^23 ramps are refused with the estimate, no file made;
    four free particles are enumerated, their best slope the largest of the quasi-static ramps
    fitted here, and valued again by md's ramp."""
    from granforce.dem.friction.ramp import frictional_ramp
    from granforce.config import scene_from_config

    base = ("scene:\n  load: {start: 0.01, stop: 0.05, count: 5}\n  ramp_steps: 200\n  ramp_solver: quasistatic\n"
            "  friction: {mu: 0.3}\nsolver: {method: md, tol: 1.0e-8}\n"
            "objectives:\n  - {name: S, kind: slope, particles: [3], loads: [0.01, 0.05]}\n")
    path = tmp_path / "paper.yaml"
    path.write_text(base)
    out = tmp_path / "p.h5"
    capsys.readouterr()
    assert run_cli(["enumerate", str(path), "--out", str(out), "--max-minutes", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "2^23 patterns" in err and "--max-minutes 1" in err
    assert not out.exists() and not (tmp_path / "p.h5.progress").exists()

    c_star = "00100011001010100110001"
    free = (19, 20, 21, 22)   # particles 20-23, the top row's last four
    fixed = ", ".join(f"{p + 1}: {'stiff' if c_star[p] == '1' else 'soft'}" for p in range(23) if p not in free)
    path.write_text(base + f"constraints: {{fixed: {{{fixed}}}}}\n")
    got = _run(["enumerate", str(path), "--json"], capsys)
    cfg = parse_config(path.read_text())
    scene = scene_from_config(cfg)
    own = []
    for bits in range(16):
        g = list(c_star)
        for b, p in enumerate(free):
            g[p] = str((bits >> b) & 1)
        ramp = frictional_ramp(scene, "".join(g), cfg.scene.friction.law(), cfg.scene.loads(), ramp_steps=200,
                               tol=1e-8, solver="quasistatic")
        usable = ramp.converged.all() and not ramp.rearranged.any()   # the slope's range is the whole ramp
        own.append(("".join(g), np.polyfit(ramp.loads, ramp.forces[:, 2] * ramp.loads, 1)[0] if usable else np.nan))
    genome, value = max(own, key=lambda t: -np.inf if np.isnan(t[1]) else t[1])
    assert got["optimum"]["genome"] == genome
    assert got["optimum"]["value"] == pytest.approx(value, rel=1e-10)
    assert got["optima"]["S"]["candidates"] == 1 and got["optima"]["S"]["md_max_difference"] < 2e-3


@pytest.mark.parametrize("extra, args, words", [
    ("", ["--forces", "x.h5"], "--forces x.h5: an enumeration table holds frictionless solves"),
    ("", ["--scheduler", "tcp://127.0.0.1:1"], "a friction scene's patterns are relaxed here"),
    ("load_cases:\n  - {name: a, top: 0.02}\n", [], "key 'load_cases'"),
])
def test_what_a_friction_enumeration_refuses(tmp_path, capsys, extra, args, words):
    path = tmp_path / "c.yaml"
    path.write_text(_five(tmp_path, "harmonic", "load", SLOPE.replace("1, 3", "1, 2")) + extra)
    capsys.readouterr()
    assert run_cli(["enumerate", str(path), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err, err


def test_an_enumeration_with_no_value_says_why_and_keeps_nothing(tmp_path, capsys):
    """md capped at 10 steps: no relaxation converges, so there is no optimum to certify."""
    text = _five(tmp_path, "linear", "fixed", "  - {name: F, kind: force, particles: [2]}\n").replace(
        "solver: {tol: 1e-10}", "solver: {tol: 1e-10, max_steps: 10}")
    assert "max_steps: 10" in text
    path = tmp_path / "c.yaml"
    path.write_text(text)
    out = tmp_path / "e.h5"
    capsys.readouterr()
    assert run_cli(["enumerate", str(path), "--out", str(out), "--json"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no pattern of the 32 has a value (32 not converged" in err, err
    assert not out.exists() and not (tmp_path / "e.h5.progress").exists()
