"""What a config's ``protocol`` section builds (docs/switching.md, "In place as a protocol for
design"): the search problem whose every solve is a switch in place from ``in_place_from``'s
state (granforce.design.problems.in_place), and the refusals of a config it cannot serve.

The schema (granforce.config.schema.Config) calls ``protocol_problem`` as a config is read, so
that every refusal is one line before any solve; this module imports nothing of the schema."""
from __future__ import annotations

from granforce.errors import UserError
from granforce.genome import genome_to_str, parse_genome, resolve_named

KEY = "protocol.in_place_from"
FILE = "file"   # in_place_from's word for a file scene's own pattern
# the objectives a state in place gives: its floor forces, and the pattern's own counts and flips
SERVED = "force (on the bottom wall), count and flips"


def start_of(cfg) -> str:
    """The start pattern's bits (a name resolved as the command line resolves it)."""
    text = cfg.protocol.in_place_from
    if text == FILE:
        if cfg.scene.disk_file is None:
            raise UserError(f"key '{KEY}': {FILE} names the pattern of a scene's file of disks (scene.disks); "
                            "this scene has none: give a genome")
        return "0" * cfg.scene.n_particles   # every disk its file's own modulus (scene.stiffness of all soft)
    return genome_to_str(parse_genome(resolve_named(text) or text, cfg.scene.n_particles, what=f"key '{KEY}': genome"))


def protocol_problem(cfg) -> str | None:
    """Why a config's protocol cannot be run, in one line, or None."""
    s = cfg.scene
    if s.is_vibration:
        return ("key 'protocol': a switch in place changes soft/stiff patterns under a load; the vibration scene "
                "(scene.lattice) is not served")
    if cfg.is_static_gate:
        return ("key 'protocol': a static gate's designs are valued at each of its inputs, not switched in place; "
                "remove protocol or the gate objectives and inputs")
    try:
        start_of(cfg)
    except UserError as exc:
        return str(exc)
    if cfg.load_cases:
        return "key 'protocol': a search in place values one scene under one load; remove load_cases"
    if s.ensemble is not None:
        return "key 'protocol': a search in place switches one packing; remove scene.ensemble"
    if cfg.constraints.thermal:
        return f"key 'protocol': in place a pattern takes {SERVED} quantities; remove constraints.thermal"
    quantities = [(f"objectives.{c}", o) for c, o in enumerate(cfg.objectives)]
    quantities += [(f"constraints.bounds.{c}", b) for c, b in enumerate(cfg.constraints.bounds)]
    for key, q in quantities:
        kind = getattr(q, "kind", None)
        if kind in ("count", "flips") or (kind == "force" and q.wall_name == "bottom"):
            continue
        what = f"kind {kind}" + (f" on the {q.wall_name} wall" if kind == "force" else "")
        return (f"key '{key}': {what}; in place a pattern is valued by its end state's floor forces: "
                f"{SERVED} (protocol.in_place_from)")
    return None


def in_place_problem(cfg, threads: int | None = None):
    """The search problem of a config with ``protocol.in_place_from`` (the start's state solved
    or ramped here, once). Frictionless: the config's scene as a composed scene, with its
    composed solver keys; friction: the scene's ramp (scene.load, ramp_steps, ramp_solver,
    solver.tol, solver.max_steps) to its last load."""
    from granforce.config.build import bound_specs, check_satisfiable, objective_specs
    from granforce.design.problems.in_place import FrictionalStart, FrictionlessStart, InPlaceProblem

    problem = protocol_problem(cfg)
    if problem:   # the schema refuses these as the config is read; a config made in code is refused here
        raise UserError(f"the config: {problem}")
    start = start_of(cfg)
    p = cfg.protocol
    if cfg.scene.friction is None:
        # the composed solver follows the path: it takes solver.tol, max_steps (FIRE's cap) and max_newton
        given = [f"solver.{k}" for k in ("method", "probe", "threads") if k in cfg.solver.model_fields_set]
        given += ["executor"] if "executor" in cfg.model_fields_set else []
        if given:
            raise UserError(f"the config: key '{given[0]}': a search in place follows each step by the composed "
                            "solver's Newton, which takes solver.tol, solver.max_steps and solver.max_newton only; "
                            "remove it")
    if cfg.scene.friction is None and cfg.scene.disk_file is not None and not cfg.scene.is_composed:
        from granforce.config.build import base_scene
        from granforce.design.problems.in_place import FileOrigin

        # a lab's packing: the file's own state is the start, and the steps are chosen as the
        # contact network allows (protocol.steps is not read there)
        origin = FileOrigin(base_scene(cfg), start)
    elif cfg.scene.friction is None:
        from granforce.config.composed import composed_scene_from_config, solve_options

        origin = FrictionlessStart(composed_scene_from_config(cfg), start, p.steps, solve_options(cfg))
    else:
        from granforce.config.build import base_scene

        s = cfg.scene
        origin = FrictionalStart(base_scene(cfg), s.friction.law(), start, s.loads(), p.steps, s.ramp_steps,
                                 cfg.solver.tol, cfg.solver.max_steps, s.ramp_solver)
    # named as the config names it: the file's own pattern is "file", not its bits
    origin.label = FILE if p.in_place_from == FILE else None
    specs = objective_specs(cfg)
    solved = [c for c, q in enumerate(specs) if q.solved]
    flips = [c for c, q in enumerate(specs) if q.kind == "flips"]
    bi = len(specs) == 2 and len(solved) == 1 and len(flips) == 1
    value_bounds = [b for b in bound_specs(cfg) if b[0].solved]
    return InPlaceProblem(origin, specs, check_satisfiable(cfg), cfg.scene.n_particles, value_bounds,
                          flips[0] if bi else None)
