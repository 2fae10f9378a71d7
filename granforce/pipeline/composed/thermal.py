"""``granforce thermal`` and ``granforce switch`` (the plan) on a composed scene (docs/scenes.md):
another contact law, a fixed top, a periodic x. The patterns are solved by the composed static
solver (granforce.dem.composed), and the heat model (granforce.design.heat) takes its contacts
from the solved state's contact list, the walls it touches included: the floor, the side walls
where there are any, the top wall, loaded or fixed. Forces under a loaded top are over F_i; in
a box of fixed size there is no F_i, and they are in the law's units (k_soft D, or k_soft D^2
under Hertz), as ``simulate`` reports them. With load_cases, ``thermal`` holds the first case's
state (its scene, or with friction its ramp), as it does on the paper's scene."""
from __future__ import annotations

import numpy as np

from granforce.errors import UserError


def composed_scene(cfg, command: str, friction: bool = False):
    """The config's composed scene; a static gate config, and friction unless ``friction``, are
    refused in one line."""
    from granforce.config.build import refuse_composed_friction, refuse_static_gate
    from granforce.config.composed import composed_scene_from_config

    refuse_static_gate(cfg)
    if not friction:
        refuse_composed_friction(cfg, command)
    return composed_scene_from_config(cfg)


def scene_keys(scene) -> dict:
    """The keys a composed scene's JSON adds (as ``simulate``'s): the scene and the force unit."""
    from granforce.pipeline.gates import scene_label

    from granforce.dem.composed.batch import force_unit_name

    return {"scene": scene_label(scene), "units": force_unit_name(scene)}


def composed_network(cfg, genome: str, source):
    """(scene, genome bits, q, thermal network) of a pattern solved by the composed static
    solver, or with friction relaxed along the scene's load path (granforce.dem.composed.friction,
    its last stage's state: the heat runs through the contacts the path left); a state that is no
    converged minimum is refused (its contacts are no equilibrium's)."""
    from granforce.config import thermal_params
    from granforce.config.build import composed_case_scenes
    from granforce.config.composed import composed_settings
    from granforce.dem.solve import solve
    from granforce.design.heat import network_of

    scene = composed_scene(cfg, "thermal", friction=True)
    if cfg.scene.friction is not None:
        bits, q = _relaxed(cfg, scene, genome, source)
    else:
        scene = composed_case_scenes(cfg)[0]   # the scene itself without load cases
        res = solve(scene, [genome], composed_settings(cfg))
        if not res.converged[0]:
            raise UserError(f"{source}: genome {genome}: the composed solver reaches no stable state "
                            f"({res.reason(0)}); its contacts are no equilibrium's")
        bits, q = res.genomes[0], res.q[0]
    return scene, bits, q, network_of(thermal_params(cfg), scene, bits, q)


def _relaxed(cfg, scene, genome: str, source) -> tuple:
    """(bits, q) of the pattern's frictional relaxation, as ``simulate`` relaxes it."""
    from granforce.genome import parse_genome

    return parse_genome(genome, scene.n), relaxed_stage(cfg, scene, genome, source).state.q


def relaxed_stage(cfg, scene, genome: str, source):
    """The last stage of the pattern's frictional relaxation, as ``simulate`` relaxes it (with
    load_cases, the first case's ramp); one that reaches no rest is refused (its contacts are no
    equilibrium's)."""
    from granforce.config.composed import case_paths, relax_options
    from granforce.dem.composed import friction as cf
    from granforce.genome import parse_genome

    bits = parse_genome(genome, scene.n)
    points = None
    if cfg.load_cases:
        _, loads, points = case_paths(cfg, scene)[0]
    else:
        loads = np.asarray(cfg.scene.loads(), dtype=float) if scene.free_top else None
    run = cf.relax(scene, scene.stiffness(bits), cfg.scene.friction.law(), loads, points=points,
                   **relax_options(cfg))
    last = run.stages[-1]
    if not run.converged:
        raise UserError(f"{source}: genome {genome}: the frictional relaxation reaches no rest at load "
                        f"{last.load:g} ({last.reason}); its contacts are no equilibrium's")
    return last


def refuse_plot(cfg, plot, command: str) -> None:
    """A figure drawn by the paper scene's plots, refused where it would misdraw the scene."""
    if plot is None or not cfg.scene.is_composed:
        return
    if command == "thermal":
        if cfg.scene.boundary.x == "periodic":
            raise UserError(f"--plot {plot}: the figure draws the packing between side walls; this scene has a "
                            "periodic x (read the temperatures with --json)")
        return
    raise UserError(f"--plot {plot}: the figure draws the paper solver's packings (its Hertz contact network, "
                    f"forces over F_i); this scene has {cfg.scene.composed_label} (read the plan with --json)")


def drawn_state(scene, q: np.ndarray) -> np.ndarray:
    """q as the paper scene's figures read it: the disks, then the top wall's y (a fixed top's
    height where the state has no top dof)."""
    out = np.empty(2 * scene.n + 1)
    out[:2 * scene.n] = q[:2 * scene.n]
    out[2 * scene.n] = q[2 * scene.n] if scene.free_top else scene.height
    return out
