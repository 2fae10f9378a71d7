"""YAML case definitions, validated into typed models (docs/config.md): the sections in
``schema``, the reading and its refusals in ``load``, what a config builds (scenes, settings,
specs, search problems) in ``build``. Only this package reads YAML."""
from __future__ import annotations

from granforce.config.build import (HOLDABLE_MAX, bound_label, bound_specs, case_names, case_scenes, check_one_load,
                                    check_satisfiable, ensemble_scenes, friction_problem, gate_problem, gate_specs,
                                    objective_specs, pattern_constraints, problem_from_config, scene_from_config,
                                    solver_settings, start_genome, thermal_params, validate_config,
                                    vib_scene_from_config)
from granforce.config.load import config_yaml, expected_words, load_config, parse_config
from granforce.config.schema import Bound, Config, Objective, Quantity, SceneConfig, Units

__all__ = [
    "HOLDABLE_MAX", "Bound", "Config", "Objective", "Quantity", "SceneConfig", "Units", "bound_label", "bound_specs",
    "case_names", "case_scenes", "check_one_load", "check_satisfiable", "config_yaml", "ensemble_scenes",
    "expected_words", "friction_problem", "gate_problem", "gate_specs", "load_config", "objective_specs",
    "parse_config", "pattern_constraints", "problem_from_config", "scene_from_config", "solver_settings",
    "start_genome", "thermal_params", "validate_config", "vib_scene_from_config",
]
