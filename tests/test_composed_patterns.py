"""Soft/stiff patterns on composed scenes (docs/scenes.md, "One scene model"): evolve,
random-search, enumerate and sensitivity on a fixed box and on a loaded top with the harmonic
and linear laws, checked from outside the composed solver:

- every value a search or enumeration reports equals the floor force of scipy's energy minimum
  (tests/energy_reference.py) of that pattern, to 1e-9;
- the enumeration's optimum is the best of the 2^8 patterns, each solved by scipy;
- dO/dk_p by the adjoint equals central differences of fresh solves, to 1e-6 relative.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from granforce.config import load_config
from granforce.config.build import case_scenes, objective_specs, solver_settings
from granforce.dem.composed.static import static_state
from granforce.design.sensitivity.composed import composed_sensitivity
from granforce.genome import parse_genome
from tests.conftest import run_cli as run_in_process
from tests.energy_reference import minimise, wall_force

ROWS = [3, 2, 3]
SCENES = {
    "box": {"rows": ROWS, "contact": "harmonic", "boundary": {"x": "walls", "top": "fixed", "compression": 0.02}},
    "load": {"rows": ROWS, "contact": "linear"},
}


def _config(tmp_path, name, objectives=None) -> str:
    cfg = {"scene": SCENES[name],
           "objectives": objectives or [{"name": "F", "kind": "force", "particles": [2]}],
           "afpo": {"population": 8, "generations": 4, "seed": 3}}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return str(path)


class Run:
    def __init__(self, code, out, err):
        self.returncode, self.stdout, self.stderr = code, out, err


def run_cli(capsys, *args) -> Run:
    capsys.readouterr()
    code = run_in_process(list(args))
    got = capsys.readouterr()
    return Run(code, got.out, got.err)


def _scene(path):
    cfg, _ = load_config(path)
    return cfg, case_scenes(cfg, composed=True)[0]


def _reference_floor(scene, bits) -> np.ndarray:
    """Each disk's floor force / unit at scipy's energy minimum from the scene's start."""
    k = scene.stiffness(parse_genome(bits, scene.n))
    q, grad = minimise(scene.q0, radius=scene.radius, k=k, law=scene.laws.normal, rule=scene.laws.pair_rule,
                       periodic=scene.periodic, width=scene.width, height=scene.height,
                       load=scene.load if scene.free_top else 0.0, points=scene.points)
    assert grad < 1e-11
    unit = 1.0 if scene.f_in is None else scene.f_in
    return wall_force(q, scene.radius, k, scene.laws.normal, "bottom") / unit


@pytest.mark.parametrize("name", sorted(SCENES))
def test_search_values_are_the_energy_minimum(tmp_path, capsys, name):
    path = _config(tmp_path, name)
    _, scene = _scene(path)
    for command in (["evolve", path, "--json"], ["random-search", path, "--n", "4", "--json"]):
        r = run_cli(capsys, *command)
        assert r.returncode == 0, r.stderr
        best = json.loads(r.stdout)["best"]
        assert abs(best["objectives"]["F"] - _reference_floor(scene, best["genome"])[1]) < 1e-9


@pytest.mark.parametrize("name, every", [("box", 4), ("load", 4), pytest.param("box", 1, marks=pytest.mark.slow),
                                         pytest.param("load", 1, marks=pytest.mark.slow)])
def test_enumeration_optimum_is_the_best_of_every_pattern(tmp_path, capsys, name, every):
    """Each scene against one in four of its 256 patterns and the optimum, solved by scipy (none
    beats the optimum, which is scipy's own value); all 256 under -m slow (6 s a scene on an idle
    machine, measured: nothing beats it)."""
    path = _config(tmp_path, name)
    _, scene = _scene(path)
    r = run_cli(capsys, "enumerate", path, "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["patterns"] == 256 and out["converged"] == 256
    values = {}
    indices = sorted(set(range(0, 256, every)) | {int(
        sum(int(b) << p for p, b in enumerate(out["optimum"]["genome"])))})
    for index in indices:
        bits = "".join(str((index >> p) & 1) for p in range(scene.n))
        values[bits] = _reference_floor(scene, bits)[1]
    best = max(values.values())
    assert abs(out["optimum"]["value"] - best) < 1e-9    # nothing scipy solved beats it
    assert abs(values[out["optimum"]["genome"]] - best) < 1e-9


@pytest.mark.parametrize("name", sorted(SCENES))
def test_the_gradient_design_reaches_the_enumerations_optimum(tmp_path, capsys, name):
    """`evolve --algorithm gradient` on a composed scene (its first-order model the composed
    adjoint, granforce.design.sensitivity.composed): every seed's best is scipy's floor force of
    its pattern (1e-9), within its budget of 60 evaluations, adjoints counted; the best of three
    seeds is the enumeration's optimum (which the test above checks against scipy); a run
    stopped at 30 evaluations and resumed to 60 is the run made at once."""
    path = _config(tmp_path, name)
    _, scene = _scene(path)
    r = run_cli(capsys, "evolve", path, "--algorithm", "gradient", "--seeds", "1-3", "--evaluations", "60", "--json")
    assert r.returncode == 0, r.stderr
    runs = json.loads(r.stdout)["runs"]
    for run in runs:
        assert run["evaluations"] <= 60 and run["adjoints"] > 0
        assert abs(run["best"]["objectives"]["F"] - _reference_floor(scene, run["best"]["genome"])[1]) < 1e-9
    r = run_cli(capsys, "enumerate", path, "--json")
    optimum = json.loads(r.stdout)["optimum"]["value"]
    assert abs(max(run["best"]["objectives"]["F"] for run in runs) - optimum) < 1e-9
    whole, part = tmp_path / "whole.h5", tmp_path / "part.h5"
    once = run_cli(capsys, "evolve", path, "--algorithm", "gradient", "--evaluations", "60", "--out", str(whole),
                   "--json")
    assert run_cli(capsys, "evolve", path, "--algorithm", "gradient", "--evaluations", "30", "--out", str(part),
                   "--json").returncode == 0
    again = run_cli(capsys, "evolve", path, "--algorithm", "gradient", "--evaluations", "60", "--out", str(part),
                    "--resume", "--json")
    assert again.returncode == 0, again.stderr
    a, b = json.loads(once.stdout), json.loads(again.stdout)
    assert (a["best"], a["evaluations"]) == (b["best"], b["evaluations"])


@pytest.mark.parametrize("name", sorted(SCENES))
def test_sensitivity_is_the_central_difference(tmp_path, capsys, name):
    path = _config(tmp_path, name, [{"name": "F", "kind": "force", "particles": [1, 2]}])
    cfg, scene = _scene(path)
    spec = objective_specs(cfg)[0]
    # the box's differences solved to 1e-13: at the default 1e-12 their round-off alone is 1e-6 of
    # the derivative there (measured; 8e-9 at 1e-13), which would hide an adjoint error of that
    # size. Under the load 1e-12 leaves 7e-8, and a tighter one is past the round-off of F_i.
    options = solver_settings(cfg).options()
    if scene.f_in is None:
        options["tol"] = 1e-13
    bits = "01011101"
    r = run_cli(capsys, "sensitivity", path, "--genome", bits, "--json")
    assert r.returncode == 0, r.stderr
    dk = np.array(json.loads(r.stdout)["dk"])
    k = scene.stiffness(parse_genome(bits, scene.n)).astype(float)

    def value(kk):
        state = static_state(scene, kk, **options)
        assert state.converged
        return composed_sensitivity(scene, state, kk, spec).value

    for p in range(scene.n):
        h = 1e-4 * k[p]
        up, down = k.copy(), k.copy()
        up[p] += h
        down[p] -= h
        fd = (value(up) - value(down)) / (2 * h)
        assert abs(dk[p] - fd) < 1e-6 * max(1e-3, abs(fd)), (p, dk[p], fd)


def test_a_contact_objective_on_a_composed_scene_is_refused(tmp_path, capsys):
    path = _config(tmp_path, "box", [{"name": "C", "kind": "contact", "particles": [4]}])
    r = run_cli(capsys, "evolve", path, "--json")
    assert r.returncode == 2
    assert "kind contact" in r.stderr and "force (on the bottom wall), count and flips" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
