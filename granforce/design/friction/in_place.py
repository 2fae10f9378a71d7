"""A composed scene with friction switched in place (docs/switching.md, "With friction"): a box,
a periodic x, another contact law or a file of disks, its pattern changed under its load from its
own state, springs carried.

A's state is its relaxation as `simulate` relaxes it (granforce.dem.composed.friction.relax: the
ramp under a free top, the one relaxation in a box). Then every particle's k follows the stiffness
path (granforce.design.in_place_path: the linear schedule's equal steps, or the thermal one's) and
the packing follows it step by step: each step puts the new moduli in at once and relaxes the
state by the composed frictional md (``settle``: damped, springs carried, nudged off a saddle as
the relaxation is), at the last load. md is this scene's only frictional relaxer (the return map
of granforce.dem.friction.qs_kernel is the Hertz-Mindlin lattice's), so every step is an md step
and ``md_steps`` lists them all. B fresh is B's own relaxation from rest, the paper's protocol;
the two are compared contact by contact, normal and tangential force alike.

The result is granforce.design.in_place_friction's FrictionalInPlaceSwitch (and FrictionalCycles),
so that the command's JSON, file and figure are the paper scene's.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.composed import friction as cf
from granforce.dem.status import CONVERGED, REASONS
from granforce.design.in_place_friction import (NOT_SOLVED, FrictionalCycles, FrictionalInPlaceSwitch,
                                                FrictionalStep, chained_legs, contact_difference)
from granforce.design.in_place_path import StiffnessPath, linear_path
from granforce.errors import UserError
from granforce.genome import genome_to_str, parse_genome

STEPS = 50


def _bits(scene, genome) -> np.ndarray:
    """A genome given as a string or as 0/1 values, as 0/1 bits."""
    return parse_genome(genome, scene.n) if isinstance(genome, str) else np.asarray(genome, np.uint8)


def _relaxed(scene, k, friction, options: dict, what: str, genome):
    run = cf.relax(scene, k, friction, options.get("loads"), ramp_steps=options["ramp_steps"], tol=options["tol"],
                   max_steps=options["max_steps"])
    if not run.converged:
        last = run.stages[-1]
        raise UserError(f"{what} genome {genome_to_str(genome)}: its frictional relaxation reaches no rest "
                        f"({REASONS.get(last.status, last.status)}), so there is nothing to switch "
                        + ("from" if what == "start" else "to"))
    return run


def relaxed_state(scene, friction, genome, options: dict, what: str = "start"):
    """The pattern's relaxation (granforce.dem.composed.friction.relax with ``options``: loads,
    ramp_steps, tol, max_steps); refused where it reaches no rest."""
    g = _bits(scene, genome)
    return _relaxed(scene, scene.stiffness(g).astype(float), friction, options, what, g)


def switch_in_place_composed(scene, friction, genome_a, genome_b, options: dict, steps: int = STEPS,
                             path: StiffnessPath | None = None, start=None, fresh=True) -> FrictionalInPlaceSwitch:
    """Switch ``scene`` (a ComposedScene) with ``friction`` from A to B in place (module doc).
    ``options``: the relaxation's (loads under a free top, else None; ramp_steps, tol,
    max_steps); ``path``: the stiffness path (default linear in ``steps``); ``start``: A's state
    where the caller has it (a cycle's leg); ``fresh``: B's relaxation to set the end beside
    (True: made here; a ComposedFrictionalRun: given)."""
    a, b = _bits(scene, genome_a), _bits(scene, genome_b)
    k_a, k_b = scene.stiffness(a).astype(float), scene.stiffness(b).astype(float)
    path_ = linear_path(k_a, k_b, steps) if path is None else path
    if start is None:
        run_a = _relaxed(scene, k_a, friction, options, "start", a)
        start = run_a.stages[-1].state
        load = run_a.stages[-1].load
    else:
        load = float(-start.fext[-1]) if scene.free_top else 0.0
    stage_scene = cf.with_load(scene, load)
    unit = stage_scene.f_in or 1.0          # F_i under a free top, the law's units in a box
    # the stiffest modulus of the path sets md's step for every step of it
    dt = cf.md_step(scene, np.maximum(k_a, k_b))
    mirror = cf.mirror_of(scene)
    rng = np.random.default_rng(0)          # nudges off a saddle, seeded as the relaxation's

    def record(s, k, state, status, used, res, buckled, before):
        contacts = cf.contact_forces_of(scene, k, friction, state)
        changed = before is not None and contacts.keys() != before.keys()
        step = FrictionalStep(s, float(path_.fraction[s]), cf.floor_forces(scene, k, friction, state, unit),
                              int(status), float(res), changed, cf.sliding_contacts(scene, k, friction, state),
                              s > 0, int(used), 0, bool(buckled), state,
                              None if path_.times_s is None else float(path_.times_s[s]),
                              None if path_.molten is None else path_.molten[s].copy())
        return step, contacts

    state = start.copy()
    first, contacts = record(0, k_a, state.copy(), CONVERGED, 0, 0.0, False, None)
    steps_out = [first]
    for s in range(1, path_.steps + 1):
        k = path_.k[s].copy()
        state = state.copy()
        scale = cf.force_scale(stage_scene, k)
        status, used, res, buckled = cf.settle(scene, k, friction, state, load, 0, dt, options["tol"] * scale,
                                               options["max_steps"], rng, mirror)
        step, contacts = record(s, k, state, status, used, res / scale, buckled, contacts)
        steps_out.append(step)
    bottom = np.asarray(scene.bottom).copy()
    if fresh is False:
        return FrictionalInPlaceSwitch(genome_to_str(a), genome_to_str(b), path_.schedule, friction,
                                       _loads(options, load), tuple(steps_out), None, NOT_SOLVED,
                                       np.full(bottom.size, np.nan), bottom, unit, np.nan, path_)
    run_b = _relaxed(scene, k_b, friction, options, "target", b) if fresh is True else fresh
    last = run_b.stages[-1]
    diff = contact_difference(contacts, cf.contact_forces_of(scene, k_b, friction, last.state)) / unit
    return FrictionalInPlaceSwitch(genome_to_str(a), genome_to_str(b), path_.schedule, friction, _loads(options, load),
                                   tuple(steps_out), last.state, int(last.status), np.asarray(last.floor, float),
                                   bottom, unit, diff, path_)


def _loads(options: dict, load: float) -> np.ndarray:
    loads = options.get("loads")
    return np.array([load]) if loads is None else np.asarray(loads, float)


def cycle_in_place_composed(scene, friction, genome_a, genome_b, options: dict, cycles: int, steps: int = STEPS,
                            paths: tuple | None = None, start=None) -> FrictionalCycles:
    """A to B to A, ``cycles`` times, each leg from the leg before's end; each return's drift
    from A's own relaxed state (its largest contact force difference over the unit)."""
    legs = chained_legs(lambda here, there, path, begin: switch_in_place_composed(
        scene, friction, here, there, options, steps, path=path, start=begin), genome_a, genome_b, cycles, paths, start)
    k_a = scene.stiffness(_bits(scene, genome_a)).astype(float)
    own = cf.contact_forces_of(scene, k_a, friction, legs[0].path[0].state)
    drift = tuple(contact_difference(cf.contact_forces_of(scene, k_a, friction, leg.path[-1].state), own)
                  / leg.force_unit for leg in legs[1::2])
    return FrictionalCycles(tuple(legs), drift)
