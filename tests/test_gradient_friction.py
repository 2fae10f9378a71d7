"""evolve --algorithm gradient on a composed scene with friction (granforce.design.friction.gradient):
the greedy design ranked by the sticking tangent's dO/dk. Checked against every pattern of the box
relaxed by granforce.dem.composed.friction.relax and read in this file (the design's best is the
best of all 256, and its value that pattern's own floor force), a run killed mid-way and resumed
against the uninterrupted run (the current pattern relaxed again, not read back), the model
against central differences of re-relaxed patterns, and the paper scene's refusal."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from granforce.config.composed import composed_scene_from_config
from granforce.config.load import load_config, parse_config
from granforce.dem.composed import friction as cf
from tests.conftest import run_cli
from tests.test_gradient import _same_datasets

BOX = ("scene:\n  rows: [3, 2, 3]\n  contact: hertz\n  boundary: {x: walls, top: fixed, compression: 0.02}\n"
       "  friction: {mu: 0.3}\nsolver: {tol: 1.0e-10}\nafpo: {seed: 1}\n"
       "objectives:\n  - {name: F, kind: force, particles: [2]}\n")


def _own_best():
    """The best floor force on bottom disk 2 over all 256 patterns, each relaxed here."""
    cfg = parse_config(BOX)
    scene = composed_scene_from_config(cfg)
    best = (None, -np.inf)
    for idx in range(256):
        g = ((idx >> np.arange(8)) & 1).astype(np.uint8)
        run = cf.relax(scene, scene.stiffness(g), cfg.scene.friction.law(), None, tol=1e-10)
        if run.converged and run.stages[-1].floor[1] > best[1]:
            best = ("".join(map(str, g)), float(run.stages[-1].floor[1]))
    return best


def test_the_design_reaches_the_best_of_every_pattern_relaxed_here(tmp_path, capsys):
    path = tmp_path / "box.yaml"
    path.write_text(BOX)
    capsys.readouterr()
    assert run_cli(["evolve", str(path), "--algorithm", "gradient", "--evaluations", "40", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    genome, value = _own_best()
    assert out["best"]["genome"] == genome
    assert out["best"]["objectives"]["F"] == pytest.approx(value, rel=1e-12)
    assert out["adjoints"] >= 2 and out["algorithm"] == "gradient"


def test_the_model_is_central_differences_of_the_sticking_state():
    """The first-order model the design ranks by, against central differences of the sticking
    state re-solved by scipy with the springs held (tests/test_composed_friction_search.py's own
    forces): a frictional state is its path's, so a fresh relaxation at k_p +- h is another path."""
    from granforce.config.build import problem_from_config
    from granforce.design.friction.gradient import FrictionalPhysics
    from tests.test_composed_friction_search import resolved_gradient

    text = BOX.replace("contact: hertz", "contact: linear").replace("{mu: 0.3}",
                                                                    "{mu: 0.3, tangential: linear_history}")
    cfg = parse_config(text)
    prob = problem_from_config(cfg)
    physics = FrictionalPhysics(prob)
    g = np.array([0, 1, 0, 1, 1, 1, 1, 1], np.uint8)
    row, ok, run = physics.solve(g)
    model = physics.model(g, run)
    assert ok and model is not None and model.values[0] == pytest.approx(row[0], rel=1e-12)
    scene, friction, k = prob.scene, cfg.scene.friction.law(), prob.scene.stiffness(g).astype(float)
    fd = resolved_gradient(scene, k, friction, run.stages[-1].state, (1,), run.force_unit)
    assert np.abs(model.dk[0] - fd).max() < 1e-6 * np.abs(fd).max()


def test_a_killed_run_resumes_to_the_uninterrupted_run(tmp_path, monkeypatch):
    """The file is copied as it is on disk while step 3 is written; the resumed run relaxes its
    current pattern again (its springs are not in the file) and ends as the run never stopped."""
    from granforce.io import run_h5
    from granforce.pipeline.gradient_run import design

    path = tmp_path / "box.yaml"
    path.write_text(BOX)
    cfg, text = load_config(path)
    full = tmp_path / "full.h5"
    whole = design(cfg, text, 1, full, 40)
    killed = tmp_path / "killed.h5"
    real = run_h5.RunFile.append_generation

    def append(self, rec):
        if rec.generation == 3 and not killed.exists():
            self.h5.flush()
            shutil.copy(self.path, killed)
        return real(self, rec)

    monkeypatch.setattr(run_h5.RunFile, "append_generation", append)
    design(cfg, text, 1, tmp_path / "other.h5", 40)
    monkeypatch.undo()
    again = design(cfg, text, 1, killed, None, resume=True)
    assert again.resumed_from_generation == 2
    for key in ("best", "evaluations", "evaluations_to_best", "cache_hits", "extra"):
        assert getattr(again, key) == getattr(whole, key), key
    _same_datasets(full, killed)


@pytest.mark.parametrize("objective, words", [
    ("{name: S, kind: slope, particles: [3], loads: [0.01, 0.05]}", "slides contacts at its last state"),
    ("{name: O0, kind: force, particles: [3]}", "slides contacts at its last state"),
])
def test_the_paper_scene_s_ramp_is_refused(tmp_path, capsys, objective, words):
    """The Instron ramp's last state slides contacts (21-26 on 8 random patterns at mu = 0.3):
    no sticking tangent to rank by."""
    path = tmp_path / "paper.yaml"
    path.write_text("scene:\n  load: {start: 0.01, stop: 0.05, count: 5}\n  friction: {mu: 0.3}\n"
                    f"solver: {{method: md}}\nobjectives:\n  - {objective}\n")
    capsys.readouterr()
    assert run_cli(["evolve", str(path), "--algorithm", "gradient"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err, err
