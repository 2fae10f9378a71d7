"""Design configs beyond the paper's (issue 14): objectives of every kind, load cases and
constraints, and every bad input refused with one line naming its key."""
from __future__ import annotations

import math

import numpy as np
import pytest

from granforce.config import (bound_specs, case_scenes, check_satisfiable, objective_specs, parse_config,
                              pattern_constraints)
from granforce.errors import UserError

SHIELD = """
objectives:
  - {name: shield, kind: contact, particles: [12]}
  - {name: power, kind: count, of: soft}
constraints:
  fixed: {12: soft}
  bounds: [{kind: count, of: soft, max: 8}]
"""


def test_specs_of_every_kind():
    cfg = parse_config(SHIELD + "\nload_cases: [{name: a, top: 0.002}, {name: b, points: {19: [0, -0.002]}}]\n")
    shield, power = objective_specs(cfg)
    assert shield.kind == "contact" and shield.particles == (11,) and shield.measure == "max"
    assert not shield.maximize and not power.maximize       # both default to min
    assert power.kind == "count" and power.of == "soft" and len(power.particles) == 23
    (spec, lo, hi), = bound_specs(cfg)
    assert spec.kind == "count" and lo == -np.inf and hi == 8
    a, b = case_scenes(cfg)
    assert a.load == 0.002 and b.load == 0.01
    assert b.f_in == pytest.approx(0.012)   # top minus the points' fy (a press is negative)


def test_pattern_constraints_count_exactly():
    pc = pattern_constraints(parse_config(SHIELD))
    # particle 12 fixed soft, at most 8 soft in all: at most 7 of the other 22
    assert pc.count() == sum(math.comb(22, k) for k in range(8))
    g = pc.sample(np.random.default_rng(1), 3000)
    assert pc.satisfied(g).all() and np.all(g[:, 11] == 0)
    # uniform over the feasible set: the soft count follows comb(22, k) / total
    soft = (g == 0).sum(axis=1) - 1
    expect = np.array([math.comb(22, k) for k in range(8)], float)
    expect /= expect.sum()
    observed = np.bincount(soft, minlength=8) / len(g)
    assert np.abs(observed - expect).max() < 0.03


def test_flips_and_count_bounds_together_against_brute_force():
    cfg = parse_config("""
scene: {rows: [3, 2, 3]}
constraints:
  fixed: {4: stiff}
  bounds: [{kind: count, of: stiff, min: 3, max: 5}, {kind: flips, start: '10101010', max: 3}]
""")
    pc = pattern_constraints(cfg)
    idx = np.arange(256)
    g = ((idx[:, None] >> np.arange(8)) & 1).astype(np.uint8)
    start = np.array([1, 0, 1, 0, 1, 0, 1, 0])
    brute = (g[:, 3] == 1) & (g.sum(1) >= 3) & (g.sum(1) <= 5) & ((g != start).sum(1) <= 3)
    assert pc.count() == brute.sum()
    assert np.array_equal(pc.satisfied(g), brute)
    assert np.array_equal(np.concatenate(list(pc.feasible_indices(64))), idx[brute])
    children = pc.mutate(g[brute][:5].repeat(20, axis=0), 0.2, np.random.default_rng(0))
    assert pc.satisfied(children).all()


BAD = [
    ("objectives: [{name: a, kind: shield, particles: [12]}]", "objectives.0.kind"),
    ("objectives: [{name: a, kind: force, particles: [1], wall: floor}]", "objectives.0.wall"),
    ("objectives: [{name: a, kind: contact, particles: [12], measure: mean}]", "objectives.0.measure"),
    ("objectives: [{name: a, kind: count, of: hard}]", "objectives.0.of"),
    ("objectives: [{name: a, kind: contact, particles: [12], case: left}]", "objectives.0.case"),
    ("load_cases: [{name: l}]\nobjectives: [{name: a, kind: force, particles: [1], case: right}]",
     "no load case named 'right'"),
    ("objectives: [{name: a, kind: contact, particles: [24]}]", "particle 24 is not a particle number"),
    ("objectives: [{name: a, kind: force, particles: [12]}]", "particle 12 does not touch the bottom wall"),
    ("objectives: [{name: a, kind: force, wall: left, particles: [2]}]", "particle 2 does not touch the left wall"),
    ("objectives: [{name: a, kind: force, wall: top, particles: [18]}]", "particle 18 does not touch the top wall"),
    ("objectives: [{name: a, kind: contact, particles: [12], wall: top}]", "'wall' belongs to kind force"),
    ("scene: {vacancies: [19]}\nload_cases: [{name: a, points: {19: [0, -0.002]}}]", "load_cases.0.points.19"),
    ("load_cases: [{name: a, points: {40: [0, -0.002]}}]", "load_cases.0.points.40"),
    ("load_cases: [{name: a, top: 0.001, points: {19: [0, 0.002]}}]", "F_i = top - sum of the points' fy"),
    ("load_cases: [{name: a, top: 0}]", "load_cases.0.top"),
    ("scene: {load: {start: 0.01, stop: 0.02, count: 3}}\nload_cases: [{name: a}]", "cannot be combined"),
    ("constraints: {bounds: [{kind: contact, particles: [12]}]}", "needs 'max' and/or 'min'"),
    ("constraints: {fixed: {30: soft}}", "constraints.fixed.30"),
    ("constraints: {fixed: {3: wobbly}}", "constraints.fixed.3"),
    ("constraints: {fixed: {12: soft}, bounds: [{kind: count, of: soft, max: 0}]}", "no pattern satisfies"),
    ("constraints: {bounds: [{kind: count, of: stiff, min: 24}]}", "no pattern satisfies"),
]


@pytest.mark.parametrize("text,needle", BAD)
def test_bad_design_input_names_its_key(tmp_path, text, needle):
    from granforce.config import load_config

    path = tmp_path / "bad.yaml"
    path.write_text(text + "\n")
    with pytest.raises(UserError) as err:
        load_config(path)
    message = str(err.value)
    assert str(path) in message and needle in message, message
    assert "\n" not in message


@pytest.mark.parametrize("text,needle", [BAD[1], BAD[13], BAD[19]])
def test_bad_design_input_exits_2_from_the_cli(tmp_path, capsys, text, needle):
    from tests.conftest import run_cli

    path = tmp_path / "bad.yaml"
    path.write_text(text + "\n")
    assert run_cli(["simulate", str(path), "--genome", "C*", "--out", str(tmp_path / "x.h5")]) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and err.count("\n") == 1
    assert not (tmp_path / "x.h5").exists()


def test_check_satisfiable_passes_a_satisfiable_config():
    assert check_satisfiable(parse_config(SHIELD)).count() > 0
