"""What a config of a composed scene builds (docs/scenes.md, docs/gates.md): the scene, its
design variables and the static gate problem. The schema is granforce.config.schema's."""
from __future__ import annotations

import numpy as np

from granforce.config.build import base_scene
from granforce.config.schema import Config, StaticGateObjective
from granforce.errors import UserError


def composed_scene_from_config(cfg: Config):
    """The config's lattice or disk file with its boundary, law and pair rule."""
    from granforce.dem.composed.scene import composed_from_scene
    from granforce.dem.geometry.boundary import Boundary
    from granforce.dem.laws import Laws

    s = cfg.scene
    base = base_scene(cfg)
    b = s.boundary
    top = "free" if b.top == "load" else "fixed"
    height = None
    if top == "fixed":
        # the packing's own height: the top of its highest disk at the start
        own = float(np.max((base.q0[1:2 * base.n:2] + base.radius)[base.active]))
        height = float(b.height) if b.height is not None else own - float(b.compression)
    width = float(base.width) - float(b.side_compression or 0.0)
    return composed_from_scene(base, laws=Laws(s.contact, s.pair_stiffness), boundary=Boundary(b.x, top),
                               height=height, width=width)


def solve_options(cfg: Config) -> dict:
    """The solver section's keys the composed solver takes (granforce.dem.composed.static)."""
    from granforce.dem.composed.static import MAX_FIRE, MAX_NEWTON, TOL

    given = cfg.solver.model_fields_set
    return {"tol": cfg.solver.tol if "tol" in given else TOL,
            "max_fire": cfg.solver.max_steps if "max_steps" in given else MAX_FIRE,
            "max_newton": cfg.solver.max_newton if "max_newton" in given else MAX_NEWTON}


def composed_settings(cfg: Config, threads: int | None = None):
    """The solver section as the composed batch's settings (granforce.dem.composed.batch)."""
    from granforce.dem.composed.batch import ComposedSettings

    return ComposedSettings(**solve_options(cfg), threads=threads)


def gene_space_from_config(cfg: Config, n: int):
    """The design section as bounds per particle (granforce.design.genes)."""
    from granforce.design.genes import GeneSpace

    d = cfg.design

    def bounds(value, default):
        if value is None:
            return default
        if isinstance(value, (int, float)):
            return float(value), float(value)
        return float(value.min), float(value.max)

    stiffness = (1.0, 1.0) if d.stiffness == "binary" else bounds(d.stiffness, (1.0, 1.0))
    k = np.array([stiffness] * n, dtype=float)
    e = np.array([bounds(d.expansion, (0.0, 0.0))] * n, dtype=float)
    for p, genes in d.particles.items():
        if genes.stiffness is not None:
            k[p - 1] = bounds(genes.stiffness, None)
        if genes.expansion is not None:
            e[p - 1] = bounds(genes.expansion, None)
    return GeneSpace(k[:, 0].copy(), k[:, 1].copy(), e[:, 0].copy(), e[:, 1].copy())


def gate_objectives(cfg: Config, name: str | None = None) -> list:
    """The config's gate objectives as specs, or the one named ``name`` (evolve --objective)."""
    from granforce.design.problems.static_gate import StaticGateSpec

    objectives = [o for o in cfg.objectives if isinstance(o, StaticGateObjective)]
    if name is not None:
        chosen = [o for o in objectives if o.name == name]
        if not chosen:
            raise UserError(f"--objective {name!r}: the config's objectives are {', '.join(o.name for o in objectives)}")
        objectives = chosen
    return [StaticGateSpec(o.name, o.truth, o.measure, o.output.bodies()) for o in objectives]


def static_gate_problem(cfg: Config, objective: str | None = None):
    """The static gate problem of a config (granforce.design.problems.static_gate)."""
    from granforce.design.gate_inputs import GateInputs
    from granforce.design.problems.static_gate import StaticGateProblem

    i = cfg.inputs
    if cfg.design.stiffness == "binary" and not cfg.design.continuous and i is not None and i.encoding == "press":
        # soft/stiff patterns pressed on the paper's scene, by the paper solver (docs/gates.md,
        # "Gates on the paper's scene, certified")
        from granforce.config.build import base_scene, solver_settings
        from granforce.design.problems.pattern_gate import PatternGateProblem

        return PatternGateProblem(base_scene(cfg), GateInputs(tuple(p - 1 for p in i.particles), i.encoding,
                                                              float(i.off), float(i.on)),
                                  gate_objectives(cfg, objective), solver_settings(cfg))
    scene = composed_scene_from_config(cfg)
    if cfg.design.stiffness == "binary" and not cfg.design.continuous:
        raise UserError("a static gate search of soft/stiff patterns is not yet served: give design.stiffness "
                        "{min, max} (docs/gates.md)")
    space = gene_space_from_config(cfg, scene.n)
    i = cfg.inputs
    inputs = GateInputs(tuple(p - 1 for p in i.particles), i.encoding, float(i.off), float(i.on))
    return StaticGateProblem(scene, space, inputs, gate_objectives(cfg, objective), solve_options=solve_options(cfg))


def relax_options(cfg) -> dict:
    """The solver and ramp keys the composed frictional md takes."""
    from granforce.dem.composed import friction as cf

    given = cfg.solver.model_fields_set
    s = cfg.scene
    return {"ramp_steps": s.ramp_steps if "ramp_steps" in s.model_fields_set else cf.RAMP_STEPS,
            "tol": cfg.solver.tol if "tol" in given else cf.TOL,
            "max_steps": cfg.solver.max_steps if "max_steps" in given else cf.MAX_MD_STEPS}


def case_paths(cfg, scene) -> list:
    """[(name, loads, point loads per stage)] of a composed frictional scene's load cases, as the
    paper scene's (granforce.config.build.friction_case_paths): each a ramp from the sweep's
    start, no press on, to the case's top in the sweep's count stages, its presses raised in
    proportion to the top load's rise (granforce.dem.friction.ramp.case_path)."""
    from granforce.dem.friction.ramp import case_path

    loads = cfg.scene.loads()
    out = []
    for case in cfg.load_cases:
        points = np.zeros((scene.n, 2))
        for p, force in case.points.items():
            points[p - 1] = force
        out.append((case.name, *case_path(loads[0], case.top_load(float(loads[-1])), len(loads), points)))
    return out
