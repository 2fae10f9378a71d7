"""The state of a pattern on the paper's scene with friction, as the commands that read one state
take it: its frictional ramp along the config's ``scene.load`` (``ramp_steps``, ``ramp_solver``,
``solver.tol``) from the touching lattice to the ramp's last load, springs and all
(granforce.design.in_place_friction.ramped_state, frictional_ramp's steps). A composed scene's
is granforce.pipeline.composed.thermal.relaxed_stage."""
from __future__ import annotations

import numpy as np

from granforce.errors import UserError
from granforce.genome import genome_to_str, parse_genome


def ramp_options(cfg) -> dict:
    """The paper scene's ramp as the config gives it (granforce.design.in_place_friction's keywords)."""
    return dict(loads=np.asarray(cfg.scene.loads(), dtype=float), ramp_steps=cfg.scene.ramp_steps,
                tol=cfg.solver.tol, max_steps=cfg.solver.max_steps, ramp_solver=cfg.scene.ramp_solver)


def ramped_states(scene, friction, genomes, options: dict, whats=("start", "target")) -> list:
    """Each pattern's frictional state at the ramp's last load, from the touching lattice; a ramp
    that does not converge is refused (``whats`` name the patterns in that refusal)."""
    from granforce.dem.status import CONVERGED, REASONS
    from granforce.design.in_place_friction import ramped_state

    load = float(options["loads"][-1])
    states = []
    for g, what in zip(genomes, whats):
        state, status = ramped_state(scene, friction, g, load, **options)
        if status != CONVERGED:
            raise UserError(f"{what} genome {genome_to_str(g)}: its frictional ramp to {load} does not converge "
                            f"({REASONS.get(status, status)}), so the heat model has no packing to heat")
        states.append(state)
    return states


def ramped_end(cfg, genome: str) -> tuple:
    """(the scene at the ramp's last load, genome bits, the pattern's ramped state there)."""
    from granforce.config import scene_from_config

    options = ramp_options(cfg)
    scene = scene_from_config(cfg)
    bits = parse_genome(genome, scene.n)
    state = ramped_states(scene, cfg.scene.friction.law(), [bits], options, whats=("the",))[0]
    return scene.with_load(float(options["loads"][-1])), bits, state


def case_end(cfg, genome: str, case: int) -> tuple:
    """(the scene at load case ``case``'s top load and presses, genome bits, the pattern's state
    at the end of that case's ramp: simulate's, from the sweep's start with the presses raised
    with the load, granforce.config.build.friction_case_paths)."""
    from granforce.config.build import friction_case_paths
    from granforce.dem.friction.ramp import frictional_ramp_state

    scene, paths = friction_case_paths(cfg)
    name, loads, points = paths[case]
    bits = parse_genome(genome, scene.n)
    s = cfg.scene
    ramp, state = frictional_ramp_state(scene, genome_to_str(bits), s.friction.law(), loads, s.ramp_steps,
                                        cfg.solver.tol, cfg.solver.max_steps, solver=s.ramp_solver, points=points)
    if not ramp.converged.all():
        step = int(np.flatnonzero(~ramp.converged)[0])
        raise UserError(f"genome {genome_to_str(bits)}: load case {name}'s frictional ramp does not converge at "
                        f"step {step + 1} of {loads.size} ({ramp.reason(step)}); nothing was written")
    return scene.with_loads(float(loads[-1]), points[-1]), bits, state


def frictional_network(cfg, genome: str):
    """(scene at the ramp's last load, genome bits, q, thermal network) of the pattern's ramped
    state: the heat model on the contacts the ramp left (as pipeline.composed.thermal's). With
    load cases, the first case's ramp, as the frictionless thermal solves the first case."""
    from granforce.config import thermal_params
    from granforce.design.heat import network_of

    scene, bits, state = case_end(cfg, genome, 0) if cfg.load_cases else ramped_end(cfg, genome)
    return scene, bits, state.q, network_of(thermal_params(cfg), scene, bits, state.q)


def frictional_export(cfg, genome: str, vtk_out, case: int | None = None) -> dict:
    """The pattern's ramped state as VTK (each contact's normal and tangential spring force over
    the last load's F_i, granforce.pipeline.composed.export.state_vtk's layout): what export
    writes of the paper's scene with friction, or of load case ``case``'s ramp (case_end); the
    summary export prints."""
    from granforce.dem.friction.ramp import bottom_forces
    from granforce.design.in_place_friction import contact_forces
    from granforce.pipeline.composed.export import state_vtk

    scene, bits, state = ramped_end(cfg, genome) if case is None else case_end(cfg, genome, case)
    friction = cfg.scene.friction.law()
    k = scene.stiffness(bits).astype(float)
    contacts = contact_forces(scene, k, friction, state)
    n = scene.n
    i = np.array([a for a, _ in contacts], np.int64)
    j = np.array([b if b < n else -1 - (b - n) for _, b in contacts], np.int64)
    fn = np.array([f for f, _ in contacts.values()], float)
    ft = np.array([t for _, t in contacts.values()], float)
    if vtk_out is not None:
        state_vtk(scene, k, state.q, float(state.q[2 * n]), i, j, fn, ft, vtk_out)
    return {"contacts": len(contacts), "wall_contacts": int((j < 0).sum()), "load": float(scene.load),
            "f_in": float(scene.f_in), "units": "F_i", "forces": bottom_forces(scene, k, state.q, scene.f_in).tolist()}
