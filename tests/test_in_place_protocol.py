"""In place as a protocol for design (`protocol: {in_place_from: GENOME}`, issue 34 item 3;
granforce.design.problems.in_place) against what lies outside it: the paper's own solver for
each pattern assembled fresh (frictionless, unique targets), the frictional switch in place run
directly (friction), the issue's LAMMPS numbers for C* to Random 2, and the refusals."""
from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from granforce.genome import NAMED_GENOMES, genome_to_str, parse_genome
from tests.conftest import run_cli

RANDOM_2 = "11001010011110111110111"   # Fig. 4's Random 2 (tests/test_friction_lammps.py)
O0 = "  - {name: O0, kind: force, particles: [3]}\n"
FRICTION = ("scene:\n  load: {start: 0.005, stop: 0.05, count: 10}\n  ramp_steps: 1000\n"
            "  friction: {mu: 0.3, mu_wall: 0.0, tangential: mindlin, kt_ratio: 1.0}\n"
            "solver: {method: md, tol: 1.0e-8}\n")


def _config(tmp_path, text: str, name: str = "c.yaml"):
    from granforce.config import load_config

    path = tmp_path / name
    path.write_text(text)
    return load_config(path)[0], str(path)


def _problem(cfg):
    from granforce.config import problem_from_config

    return problem_from_config(cfg, None, "evolve")


def test_frictionless_values_in_place_are_the_paper_solvers_fresh_values(tmp_path):
    """Without friction and with one stable state of the target, the state a switch in place from
    C* reaches is the target assembled fresh: every floor force, and so O0, O1 and O2, equal the
    paper solver's (granforce.dem.solve.solve, from the touching lattice) to 1e-9 F_i; C* itself
    is its own state."""
    import granforce
    from granforce.dem.scene import paper_scene

    cfg, _ = _config(tmp_path, "objectives:\n" + O0 + "  - {name: O1, kind: force, particles: [1, 3, 5]}\n"
                     "  - {name: O2, kind: force, particles: [2, 4]}\nprotocol: {in_place_from: 'C*'}\n")
    prob = _problem(cfg)
    assert prob.protocol == "in_place_from C*, 10 steps" and prob.start.steps == 10
    rng = np.random.default_rng(11)
    patterns = [parse_genome(NAMED_GENOMES[n]) for n in ("C*", "C2*", "C1*m")] + list(
        rng.integers(0, 2, (4, 23), dtype=np.uint8))
    genomes = np.array(patterns, dtype=np.uint8)
    values, ok = prob.evaluator(genomes)
    fresh = granforce.solve(paper_scene(), genomes).forces
    assert ok.all()
    for g, f in zip(genomes, fresh):
        end, converged = prob.start.end_forces(g)
        assert converged and np.abs(end - f).max() < 1e-9
    expect = np.column_stack([fresh[:, 2], np.cbrt(fresh[:, 0] * fresh[:, 2] * fresh[:, 4]),
                              np.sqrt(fresh[:, 1] * fresh[:, 3])])
    assert np.abs(values - expect).max() < 1e-9


@pytest.fixture(scope="module")
def friction_problem(tmp_path_factory):
    cfg, _ = _config(tmp_path_factory.mktemp("fr"), FRICTION + "objectives:\n" + O0 + "protocol: {in_place_from: 'C*'}\n")
    return cfg, _problem(cfg)


def test_friction_values_are_the_frictional_switch_run_directly(friction_problem):
    """A pattern's value under the protocol is the end of switch_in_place_frictional from C*'s own
    ramp (run here in one call, A's ramp inside it), to the bit; C* itself is its ramped state."""
    from granforce.config.build import base_scene
    from granforce.design.in_place_friction import switch_in_place_frictional

    cfg, prob = friction_problem
    scene, friction = base_scene(cfg), cfg.scene.friction.law()
    for target in (RANDOM_2, NAMED_GENOMES["C2*"]):
        direct = switch_in_place_frictional(scene, friction, "C*", target, 0.05, 10, loads=cfg.scene.loads(),
                                            ramp_steps=1000, tol=1e-8)
        assert not direct.failed
        end, ok = prob.start.end_forces(parse_genome(target))
        assert ok and np.abs(end - direct.forces_end).max() < 1e-12
        values, conv = prob.evaluator(parse_genome(target)[None, :])
        assert conv[0] and abs(values[0, 0] - direct.forces_end[2]) < 1e-12
    start, ok = prob.start.end_forces(parse_genome("C*"))
    assert ok and np.abs(start - direct.path[0].forces).max() < 1e-12


def test_friction_in_place_differs_from_fresh_as_lammps_does(friction_problem):
    """C* to Random 2 at mu 0.3, mu_wall 0, load 0.05 after the 0.005-a-step ramp, 10 stiffness
    steps: LAMMPS gives O0 0.230 in place and 0.249 fresh (issue 34). The protocol's value is the
    former; Random 2's own ramp from the touching lattice (frictional_ramp) the latter."""
    from granforce.config.build import base_scene
    from granforce.dem.friction.ramp import frictional_ramp

    cfg, prob = friction_problem
    values, ok = prob.evaluator(parse_genome(RANDOM_2)[None, :])
    fresh = frictional_ramp(base_scene(cfg), RANDOM_2, cfg.scene.friction.law(), cfg.scene.loads(), 1000, 1e-8)
    assert ok[0] and fresh.converged.all()
    assert abs(values[0, 0] - 0.230) < 3e-3
    assert abs(fresh.forces[-1, 2] - 0.249) < 3e-3
    assert fresh.forces[-1, 2] - values[0, 0] > 0.01


def test_a_path_that_fails_is_no_value():
    """A candidate whose switch ends on no minimum is NaN and not converged, as a failed solve."""
    from granforce.design.objectives import ObjectiveSpec
    from granforce.design.problems.in_place import InPlaceProblem
    from granforce.search.constraints import PatternConstraints

    class Start:
        genome = "000"
        scene = type("S", (), {"bottom": np.arange(2)})()

        def end_forces(self, g):
            return (np.array([0.4, 0.6]), True) if g[0] == 0 else (np.array([0.5, 0.5]), False)

        def describe(self):
            return {}

    prob = InPlaceProblem(Start(), [ObjectiveSpec("F", "force", (1,)), ObjectiveSpec("n", "count", (0, 1, 2))],
                          PatternConstraints(3, {}, ()), 3)
    values, ok = prob.evaluator(np.array([[0, 1, 1], [1, 0, 0]], np.uint8))
    assert ok.tolist() == [True, False]
    assert values[0].tolist() == [0.6, 1.0] and np.isnan(values[1]).all()
    assert prob.feasible(values).tolist() == [True, False]


def test_evolve_and_random_search_say_which_protocol_made_the_values(tmp_path, capsys):
    """The run's JSON (its best) and the run file (attribute 'protocol', and the 'solver' JSON)."""
    _, path = _config(tmp_path, "objectives:\n" + O0 + "protocol: {in_place_from: 'C*', steps: 5}\n"
                      "afpo: {population: 4, generations: 2, seed: 1}\n")
    out = tmp_path / "run.h5"
    assert run_cli(["evolve", path, "--json", "--out", str(out)]) == 0
    best = json.loads(capsys.readouterr().out)["best"]
    assert best["protocol"] == "in_place_from C*, 5 steps"
    with h5py.File(out) as h5:
        assert h5.attrs["protocol"] == "in_place_from C*, 5 steps"
        solver = json.loads(h5.attrs["solver"])
        assert solver["in_place_from"] == NAMED_GENOMES["C*"] and solver["steps"] == 5
        assert "protocol:" in h5.attrs["config_yaml"]
    assert run_cli(["random-search", path, "--n", "3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["best"]["protocol"] == "in_place_from C*, 5 steps"


GENOME = "00100011001010100110001"


@pytest.mark.parametrize("text, words", [
    ("objectives:\n" + O0 + "protocol: {in_place_from: 'C9'}\n",
     "key 'protocol.in_place_from': genome 'C9': not a named packing"),
    ("objectives:\n" + O0 + "protocol: {in_place_from: '0101'}\n", "key 'protocol.in_place_from': genome"),
    ("objectives:\n" + O0 + "protocol: {in_place_from: 'C*', steps: 0}\n", "key 'protocol.steps'"),
    ("scene:\n  lattice: {rows: 5, columns: 6, spacing: 0.1}\n  boundary: {x: periodic, top: fixed}\n"
     "  contact: harmonic\n  pair_stiffness: equal_same\n  compression: 0.1\n"
     "objectives:\n  - {name: g, kind: gate, truth: NAND, omega: 10, output: 28}\n"
     "protocol: {in_place_from: 'C*'}\n", "key 'protocol': a switch in place changes soft/stiff patterns"),
    ("scene:\n  rows: [3, 4, 3]\n  contact: linear\n  boundary: {x: walls, top: fixed, compression: 0.01}\n"
     "design:\n  stiffness: {min: 0.5, max: 10.0}\n"
     "inputs: {particles: [8, 10], encoding: stiffness, off: 0.5, on: 10.0}\n"
     "objectives:\n  - {name: AND, kind: gate, truth: AND, output: {particle: 2, wall: bottom}}\n"
     "protocol: {in_place_from: '0000000000'}\n", "key 'protocol': a static gate's designs"),
    ("objectives:\n  - {name: c, kind: contact, particles: [12]}\nprotocol: {in_place_from: 'C*'}\n",
     "key 'objectives.0': kind contact; in place a pattern is valued by its end state's floor forces"),
    (FRICTION + "objectives:\n  - {name: S, kind: slope, particles: [3], loads: [0.01, 0.05]}\n"
     "protocol: {in_place_from: 'C*'}\n", "key 'objectives.0': kind slope"),
    ("load_cases:\n  - {name: a, top: 0.02}\nobjectives:\n" + O0 + "protocol: {in_place_from: 'C*'}\n",
     "key 'protocol': a search in place values one scene under one load"),
    # a friction scene's contact objective keeps its refusal (a force on the bottom wall is read at the path's end)
    (FRICTION + "objectives:\n  - {name: C, kind: contact, particles: [12]}\n",
     "a friction scene's states follow the load path"),
])
def test_bad_input_is_refused_in_one_line_before_any_solve(tmp_path, capsys, monkeypatch, text, words):
    import granforce.dem.composed.static as static

    def no_solve(*a, **k):
        raise AssertionError("solved before refusing")

    monkeypatch.setattr(static, "static_state", no_solve)
    path = tmp_path / "c.yaml"
    path.write_text(text)
    assert run_cli(["evolve", str(path), "--json", "--population", "2", "--generations", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"granforce: error: {path}: ") and words in err, err


def test_the_gradient_design_in_place_values_each_pattern_at_its_switch_s_end(tmp_path, capsys):
    """Frictionless: the gradient design under the protocol (its model the static adjoint at each
    switch's end, granforce.design.gradient.InPlacePhysics), from a random start with 60
    evaluations. Every pattern it solved is valued at the paper solver's fresh state of that
    pattern (one stable state: the switch ends there) to 1e-9 F_i, and its best is the best of them."""
    import granforce
    from granforce.dem.scene import paper_scene

    _, path = _config(tmp_path, "objectives:\n" + O0 + "protocol: {in_place_from: 'C*'}\n")
    out = tmp_path / "g.h5"
    assert run_cli(["evolve", path, "--algorithm", "gradient", "--evaluations", "60", "--seed", "2", "--json",
                    "--out", str(out)]) == 0
    got = json.loads(capsys.readouterr().out)
    with h5py.File(out) as h5:
        genomes, values = h5["archive/genomes"][()], h5["archive/objectives"][()][:, 0]
    fresh = granforce.solve(paper_scene(), genomes)
    ok = fresh.converged & ~fresh.multistable
    assert ok.sum() >= 20 and np.abs(values[ok] - fresh.forces[ok, 2]).max() < 1e-9
    assert got["best"]["objectives"]["O0"] == pytest.approx(np.nanmax(values), abs=0)
    assert got["adjoints"] >= 2


def test_the_gradient_design_refuses_the_frictional_protocol_in_one_line(tmp_path, capsys):
    _, path = _config(tmp_path, FRICTION + "objectives:\n" + O0 + "protocol: {in_place_from: 'C*'}\n")
    assert run_cli(["evolve", path, "--algorithm", "gradient", "--json"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "key 'protocol': --algorithm gradient in place" in err
    assert genome_to_str(parse_genome("C*")) == GENOME
