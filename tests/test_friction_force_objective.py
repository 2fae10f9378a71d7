"""A force objective on the bottom wall of the paper scene with friction
(granforce.design.problems.friction): the floor force of the ramp's last state, as a composed
scene's is of its relaxation's last. Checked against frictional_ramp's own last forces, read in
this file: simulate's objectives, a random search's best, an enumeration's optimum, and the
TOPSIS pick of the force-against-flips front that `switch` plans to."""
from __future__ import annotations

import json

import numpy as np
import pytest

from granforce.config import scene_from_config
from granforce.config.load import parse_config
from granforce.dem.friction.ramp import frictional_ramp
from granforce.genome import NAMED_GENOMES
from tests.conftest import run_cli

PAPER = ("scene:\n  load: {start: 0.01, stop: 0.05, count: 5}\n  ramp_steps: 200\n  ramp_solver: quasistatic\n"
         "  friction: {mu: 0.3}\nsolver: {method: md, tol: 1.0e-10}\nafpo: {population: 6, generations: 3, seed: 1}\n"
         "objectives:\n  - {name: O0, kind: force, particles: [3]}\n")
C_STAR = NAMED_GENOMES["C*"]


def _o0(text: str, genome: str) -> float:
    cfg = parse_config(text)
    ramp = frictional_ramp(scene_from_config(cfg), genome, cfg.scene.friction.law(), cfg.scene.loads(),
                           ramp_steps=200, tol=1e-10, solver="quasistatic")
    return float(ramp.forces[-1, 2]) if ramp.converged.all() else float("nan")


def _json(capsys, args) -> dict:
    capsys.readouterr()
    assert run_cli([*args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_simulate_and_random_search_read_the_ramp_s_last_state(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    path.write_text(PAPER)
    sim = _json(capsys, ["simulate", str(path), "--genome", "C*"])
    assert sim["objectives"]["O0"]["value"] == pytest.approx(_o0(PAPER, C_STAR), abs=1e-14)
    rs = _json(capsys, ["random-search", str(path), "--n", "4", "--seed", "2"])
    genomes = np.random.default_rng(2).integers(0, 2, size=(4, 23), dtype=np.uint8)
    own = [_o0(PAPER, "".join(map(str, g))) for g in genomes]
    assert rs["best"]["objectives"]["O0"] == pytest.approx(np.nanmax(own), abs=1e-14)
    assert rs["best"]["objectives_md"]["O0"] == pytest.approx(np.nanmax(own), abs=2e-3)


def test_enumerate_certifies_the_largest_last_force(tmp_path, capsys):
    free = (19, 20, 21, 22)
    fixed = ", ".join(f"{p + 1}: {'stiff' if C_STAR[p] == '1' else 'soft'}" for p in range(23) if p not in free)
    text = PAPER + f"constraints: {{fixed: {{{fixed}}}}}\n"
    path = tmp_path / "c.yaml"
    path.write_text(text)
    got = _json(capsys, ["enumerate", str(path)])
    own = {}
    for bits in range(16):
        g = list(C_STAR)
        for b, p in enumerate(free):
            g[p] = str((bits >> b) & 1)
        own["".join(g)] = _o0(text, "".join(g))
    genome = max(own, key=lambda k: -np.inf if np.isnan(own[k]) else own[k])
    assert got["optimum"]["genome"] == genome and got["optimum"]["value"] == pytest.approx(own[genome], abs=1e-14)


def test_switch_plans_to_the_topsis_pick_of_the_paper_scene_s_front(tmp_path, capsys):
    from tests.test_switch_friction import largest_force_of_a_run

    text = PAPER + "  - {name: flips, kind: flips, start: 'C*'}\n"
    run, best, _ = largest_force_of_a_run(tmp_path, capsys, text)
    path = tmp_path / "c.yaml"
    path.write_text(text)
    p = _json(capsys, ["switch", str(path), "--run", str(run), "--weights", "0,1"])
    assert p["to"] == best and p["from"] == C_STAR
    assert p["objectives_after"]["O0"] == pytest.approx(_o0(text, best), abs=1e-14)
