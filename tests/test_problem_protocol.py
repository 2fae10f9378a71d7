"""Every search problem a config builds meets granforce.search.problem.Problem: the soft/stiff
patterns, the friction ramp and the vibrating gates answer every member the searches read."""
from __future__ import annotations

from pathlib import Path

import pytest

from granforce.config import load_config, problem_from_config
from granforce.design.problems.friction import FrictionProblem
from granforce.design.problems.gate import GateProblem
from granforce.design.problems.patterns import PatternProblem
from granforce.search.problem import Problem

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
MEMBERS = sorted(name for name in vars(Problem) if not name.startswith("_"))


def test_the_protocol_writes_down_what_the_searches_read():
    assert {"n", "k", "names", "maximize", "primary", "flips", "bi_objective", "bound_limits", "feasible", "afpo",
            "evaluator", "constraints", "scene", "GENOME_KIND"} <= set(MEMBERS)
    assert all(getattr(Problem, name).__doc__ for name in MEMBERS)


@pytest.mark.parametrize("name,kind", [("feasibility", PatternProblem), ("friction_slope", FrictionProblem),
                                       ("nand", GateProblem)])
def test_every_problem_of_a_config_is_a_search_problem(name, kind):
    cfg, _ = load_config(CONFIGS / f"{name}.yaml")
    problem = problem_from_config(cfg)
    assert type(problem) is kind
    assert isinstance(problem, Problem)
    missing = [m for m in MEMBERS if not hasattr(problem, m)]
    assert not missing, missing
    assert len(problem.names) == len(problem.maximize) >= problem.k >= 1
    assert 0 <= problem.primary < problem.k
