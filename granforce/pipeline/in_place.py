"""Drive ``granforce switch --in-place`` from a config (docs/switching.md, "Switching in place"):
the stiffness path of the schedule (the thermal one from the plan's heat transient), the switch
or its cycles on the config's scene built as a composed scene, what --json prints of it, and
its figure."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np

from granforce.design.in_place import STEPS, InPlaceCycles, InPlaceSwitch, check_in_place, cycle_in_place, \
    switch_in_place
from granforce.design.in_place_path import linear_path, modulus_problem, thermal_path
from granforce.dem.status import REASONS
from granforce.errors import UserError
from granforce.genome import parse_genome

# how switch's refusals of a switch in place name the start, the target, the steps and the schedule
IN_PLACE_OPTIONS = ("the start (--from)", "the target", "--steps", "--schedule")


def check_in_place_config(cfg, source, *, in_place: bool, schedule: Optional[str]) -> None:
    """Refuse, in one line and before any solve, a config the switch in place cannot take: a
    ``switch.modulus`` curve that nothing reads or whose solid end is not the scene's k_ratio."""
    if cfg.switch.modulus is None:
        return
    if not in_place or schedule != "thermal":
        raise UserError(f"{source}: key 'switch.modulus': it is the thermal schedule's modulus law; switch reads it "
                        "with --in-place --schedule thermal only")
    problem = modulus_problem(cfg.switch.modulus, cfg.scene.k_ratio)
    if problem:
        raise UserError(f"{source}: key 'switch.modulus': {problem}")


def _heat_of(summary, back: bool):
    """The heat model's switch A to B (the plan's own), or B to A on the same packings' networks."""
    from granforce.design.heat import network_of
    from granforce.thermal import plan_switch

    plan, scene = summary.plan, summary.scene
    if not back:
        return plan.heat_plan
    a, b = parse_genome(plan.start), parse_genome(plan.target)
    net_a, net_b = (network_of(summary.thermal, scene, g, q) for g, q in ((a, plan.q_before), (b, plan.q_after)))
    return plan_switch(net_b, net_a, summary.thermal, (b == 0) & scene.active, (a == 0) & scene.active)


def in_place_paths(cfg, summary, scene, steps: int, schedule: str, both: bool) -> tuple:
    """The stiffness paths A to B (and, where ``both``, B to A) on the composed ``scene``; the
    thermal ones along the heat model's transients, refused where it cannot make the switch."""
    plan = summary.plan
    k_a, k_b = (scene.stiffness(parse_genome(g)) for g in (plan.start, plan.target))
    if schedule == "linear":
        return (linear_path(k_a, k_b, steps), linear_path(k_b, k_a, steps))[:1 + both]
    k_soft, k_stiff = scene.stiffness(np.zeros(scene.n)), scene.stiffness(np.ones(scene.n))
    paths = []
    for back in (False, True)[:1 + both]:
        ends = (k_b, k_a) if back else (k_a, k_b)
        paths.append(_thermal_leg(_heat_of(summary, back), back, ends, k_soft, k_stiff, steps, cfg.switch.modulus,
                                  scene.active))
    return tuple(paths)


def _thermal_leg(heat, back: bool, ends, k_soft, k_stiff, steps: int, modulus, follows):
    """One leg's stiffness path along the heat model's transient, refused where it cannot make it."""
    if not heat.feasible:
        way = "the way back to the start" if back else "this switch"
        raise UserError(f"--schedule thermal: the heat model cannot make {way} ({heat.reason}); --schedule "
                        "linear needs no heat model")
    return thermal_path(heat.transient, *ends, k_soft, k_stiff, steps, modulus, follows)


def in_place_from_config(cfg, summary, steps: Optional[int] = None, schedule: Optional[str] = None,
                         cycles: Optional[int] = None) -> InPlaceSwitch | InPlaceCycles:
    """The switch in place from the plan's start to its target on the config's scene, built as a
    composed scene, with the config's composed solver keys; ``cycles``: A to B to A that many
    times instead. ``steps`` and ``schedule`` default to STEPS and linear."""
    from granforce.config.composed import solve_options
    from granforce.dem.composed.scene import ComposedScene, composed_from_scene

    steps, schedule = STEPS if steps is None else steps, schedule or "linear"
    plan = summary.plan
    # a TOPSIS pick is known only now; a pick of the start itself is refused before any solve in place
    check_in_place(plan.start, plan.target, steps, schedule, what=IN_PLACE_OPTIONS)
    # the plan of a composed scene solved it as one already; the paper scene's is built as one
    scene = summary.scene if isinstance(summary.scene, ComposedScene) else composed_from_scene(summary.scene)
    paths = in_place_paths(cfg, summary, scene, steps, schedule, both=cycles is not None)
    if cycles is None:
        return switch_in_place(scene, plan.start, plan.target, solve_options=solve_options(cfg), path=paths[0])
    return cycle_in_place(scene, plan.start, plan.target, cycles, solve_options=solve_options(cfg), paths=paths)


def _switch_json(r: InPlaceSwitch) -> dict:
    path = r.stiffness_path
    return {
        "steps": r.steps,
        "schedule": r.schedule,
        "modulus": None if path is None or path.modulus is None else [list(p) for p in path.modulus],
        "forces_end": r.forces_end.tolist(),
        "forces_fresh": r.forces_fresh.tolist(),
        "same_state": bool(r.same_state),
        "max_difference": float(r.max_difference),
        "fresh_status": r.fresh.reason,
        "rearranged": list(r.rearranged),
        "split": list(r.split),
        "failed": list(r.failed),
        "path": [{"step": p.step, "fraction": p.fraction, "time_s": p.time_s,
                  "molten": None if p.molten is None else p.molten.tolist(), "forces": p.forces.tolist(),
                  "converged": p.converged, "status": p.reason, "residual": p.residual, "changed": p.changed,
                  "split": p.split}
                 for p in r.path],
    }


def in_place_json(r: InPlaceSwitch | InPlaceCycles) -> dict:
    """``switch --in-place --json``'s ``in_place`` object (docs/switching.md): the switch A to B,
    and with --cycles every leg's end and each return's drift from A's own state."""
    if not isinstance(r, InPlaceCycles):
        return {**_switch_json(r), "cycles": None, "drift": None}
    legs = [{"leg": c + 1, "from": leg.start, "to": leg.target, "forces_end": leg.forces_end.tolist(),
             "max_difference": float(leg.max_difference), "same_state": bool(leg.same_state),
             "rearranged": list(leg.rearranged), "split": list(leg.split), "failed": list(leg.failed)}
            for c, leg in enumerate(r.legs)]
    return {**_switch_json(r.legs[0]), "cycles": legs, "drift": [float(d) for d in r.drift]}


def draw_in_place_legs(path: Path, switch, outputs=()) -> None:
    """The figure of draw_in_place for any switch in place or its cycles (a friction scene's
    included), ``outputs`` (0-based) the particles drawn bold."""
    from granforce.pipeline.switch import genome_name
    from granforce.plots.switching import in_place_figure

    legs = getattr(switch, "legs", None) or (switch,)
    in_place_figure(path, legs, outputs=outputs, names=(genome_name(legs[0].start), genome_name(legs[0].target)))


def draw_in_place(path: Path, summary, switch: InPlaceSwitch | InPlaceCycles) -> None:
    """The output forces along the switch in place (every leg of a cycle, end to end), the force
    objective's particles bold; with the thermal schedule against time, the molten fractions below."""
    from granforce.pipeline.switch import genome_name
    from granforce.plots.switching import in_place_figure

    legs = switch.legs if isinstance(switch, InPlaceCycles) else (switch,)
    in_place_figure(path, legs, outputs=summary.spec.particles,
                    names=(genome_name(legs[0].start), genome_name(legs[0].target)))


def friction_in_place_from_config(cfg, start: str, target: str, steps: Optional[int] = None,
                                  cycles: Optional[int] = None, schedule: Optional[str] = None):
    """The switch in place of a friction scene (granforce.design.in_place_friction): A ramped as
    the config's ramp (its loads, ramp_steps, ramp_solver, tolerance), then the schedule at the
    ramp's last load, springs carried; ``cycles``: A to B to A that many times. Returns (the
    switch or cycles, the heat model's SwitchHeat of A to B or None): the thermal schedule's heat
    plan is made on the networks of A's and B's ramped states."""
    from granforce.config import scene_from_config
    from granforce.design.in_place_friction import cycle_in_place_frictional, switch_in_place_frictional
    from granforce.pipeline.friction.states import ramp_options

    steps, schedule = STEPS if steps is None else steps, schedule or "linear"
    check_in_place(start, target, steps, schedule, what=IN_PLACE_OPTIONS)
    if cfg.scene.is_composed:
        return _composed_friction_in_place(cfg, start, target, steps, cycles, schedule)
    options = ramp_options(cfg)
    scene, friction = scene_from_config(cfg), cfg.scene.friction.law()
    load = float(options["loads"][-1])
    if schedule == "linear":
        if cycles is None:
            return switch_in_place_frictional(scene, friction, start, target, load, steps, **options), None
        return cycle_in_place_frictional(scene, friction, start, target, load, cycles, steps, **options), None
    from granforce.pipeline.friction.states import ramped_states

    states = ramped_states(scene, friction, (parse_genome(start, scene.n), parse_genome(target, scene.n)), options)
    paths, heat = _frictional_heat_paths(cfg, scene, start, target, steps, states, both=cycles is not None)
    if cycles is None:
        return switch_in_place_frictional(scene, friction, start, target, load, start=states[0], fresh=states[1],
                                          path=paths[0], **options), heat
    return cycle_in_place_frictional(scene, friction, start, target, load, cycles, paths=paths, start=states[0],
                                     **options), heat


def _composed_friction_in_place(cfg, start: str, target: str, steps: int, cycles, schedule: str):
    """friction_in_place_from_config on a composed scene (granforce.design.friction.in_place):
    A relaxed as simulate relaxes it, then each step relaxed by the composed frictional md."""
    from granforce.config.composed import composed_scene_from_config, relax_options
    from granforce.design.friction.in_place import cycle_in_place_composed, relaxed_state, switch_in_place_composed

    scene, friction = composed_scene_from_config(cfg), cfg.scene.friction.law()
    options = {"loads": np.asarray(cfg.scene.loads(), dtype=float) if scene.free_top else None, **relax_options(cfg)}
    if schedule == "linear":
        if cycles is None:
            return switch_in_place_composed(scene, friction, start, target, options, steps), None
        return cycle_in_place_composed(scene, friction, start, target, options, cycles, steps), None
    runs = [relaxed_state(scene, friction, g, options, what) for g, what in ((start, "start"), (target, "target"))]
    paths, heat = _frictional_heat_paths(cfg, scene, start, target, steps, [r.stages[-1].state for r in runs],
                                         both=cycles is not None)
    if cycles is None:
        return switch_in_place_composed(scene, friction, start, target, options, path=paths[0],
                                        start=runs[0].stages[-1].state, fresh=runs[1]), heat
    return cycle_in_place_composed(scene, friction, start, target, options, cycles, paths=paths,
                                   start=runs[0].stages[-1].state), heat


def _frictional_heat_paths(cfg, scene, start: str, target: str, steps: int, states, both: bool):
    """(the thermal paths A to B (and B to A where ``both``), the heat plan A to B): the heat
    model on the contact networks of the two frictional ``states`` (A's and B's)."""
    from granforce.config import thermal_params
    from granforce.design.heat import network_of
    from granforce.thermal import plan_switch

    thermal = thermal_params(cfg)
    genomes = parse_genome(start, scene.n), parse_genome(target, scene.n)
    nets = [network_of(thermal, scene, g, st.q) for g, st in zip(genomes, states)]
    soft = [(g == 0) & scene.active for g in genomes]
    k = [scene.stiffness(g).astype(float) for g in genomes]
    k_soft, k_stiff = scene.stiffness(np.zeros(scene.n)), scene.stiffness(np.ones(scene.n))
    paths, heats = [], []
    for back in (False, True)[:1 + both]:
        order = (1, 0) if back else (0, 1)
        heat = plan_switch(nets[order[0]], nets[order[1]], thermal, soft[order[0]], soft[order[1]])
        paths.append(_thermal_leg(heat, back, (k[order[0]], k[order[1]]), k_soft, k_stiff, steps, cfg.switch.modulus,
                                  scene.active))
        heats.append(heat)
    return tuple(paths), heats[0]


def _friction_switch_json(r) -> dict:
    f = r.friction
    return {
        "steps": r.steps, "schedule": r.schedule, "load": float(r.loads[-1]),
        "friction": {"mu": f.mu, "mu_wall": f.mu_wall, "tangential": f.tangential, "kt_ratio": f.kt_ratio},
        "forces_end": r.forces_end.tolist(), "forces_fresh": r.forces_fresh.tolist(),
        "same_state": bool(r.same_state), "max_difference": float(r.max_difference),
        "fresh_status": REASONS.get(r.fresh_status, f"status {r.fresh_status}"), "md_steps": list(r.md_steps), "rearranged": list(r.rearranged), "slid": [list(s) for s in r.slid],
        "failed": list(r.failed),
        "split": [],   # a step that the return map cannot take is md's, not halved
        "modulus": None if r.stiffness_path is None or r.stiffness_path.modulus is None
        else [list(p) for p in r.stiffness_path.modulus],
        "path": [{"step": p.step, "fraction": p.fraction, "time_s": p.time_s,
                  "molten": None if p.molten is None else p.molten.tolist(), "forces": p.forces.tolist(),
                  "converged": p.converged, "status": p.reason, "residual": p.residual, "changed": p.changed,
                  "sliding": p.sliding, "md": p.md, "md_steps": p.md_steps} for p in r.path],
    }


def friction_in_place_json(r) -> dict:
    """``switch --in-place --json``'s ``in_place`` object of a friction scene (docs/switching.md)."""
    from granforce.design.in_place_friction import FrictionalCycles

    if not isinstance(r, FrictionalCycles):
        return {**_friction_switch_json(r), "cycles": None, "drift": None}
    legs = [{"leg": c + 1, "from": leg.start, "to": leg.target, "forces_end": leg.forces_end.tolist(),
             "max_difference": float(leg.max_difference), "same_state": bool(leg.same_state),
             "md_steps": list(leg.md_steps), "rearranged": list(leg.rearranged), "slid": [list(s) for s in leg.slid],
             "failed": list(leg.failed)} for c, leg in enumerate(r.legs)]
    return {**_friction_switch_json(r.legs[0]), "cycles": legs, "drift": [float(d) for d in r.drift]}
