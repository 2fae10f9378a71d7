"""Switching in place (docs/switching.md, "Switching in place"): a packing changes its pattern
under its load, from its own state, as the hardware switches it, not assembled afresh.

From pattern A's static state (solved from the scene's start, the paper's protocol) every
particle's stiffness follows a path to its new modulus (granforce.design.in_place_path: the
``linear`` schedule's equal steps, or the ``thermal`` schedule's steps along the heat model's
transient), and the packing follows quasi-statically: each step is one static solve of the
composed solver (granforce.dem.composed.static) from the step before. A step must end on a
minimum (converged, not a saddle); where it does not, its increment is halved, up to
``MAX_SPLIT`` times, and the result says which steps needed it and which still failed.

The end state is set beside B solved freshly from the scene's start by the same solver: where B
has one stable state and nothing rearranges irreversibly (no friction), the two are the same.
Cycles (A to B to A, K times) chain switches, each from the end of the one before.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from granforce.dem import status as st
from granforce.dem.composed.scene import ComposedScene
from granforce.dem.composed.batch import force_unit
from granforce.dem.composed.static import ComposedState, static_state
from granforce.dem.geometry.boundary import BOTTOM
from granforce.design.in_place_path import StiffnessPath, linear_path
from granforce.errors import UserError
from granforce.genome import genome_to_str, parse_genome

SCHEDULES = ("linear", "thermal")
STEPS = 50             # the default number of stiffness steps
MAX_SPLIT = 4          # halvings of a failing step: down to 1/16 of its stiffness increment
SAME_STATE_TOL = 1e-6  # every contact force within this x F_i: the same state


@dataclass(frozen=True, eq=False)
class InPlaceStep:
    step: int                # 0 is A's own state; 1..steps the switch
    fraction: float          # of the way from A's stiffnesses to B's (thermal: of the stiffness travel)
    forces: np.ndarray       # F_o,p / F_i on the bottom wall
    status: int              # granforce.dem.status code: CONVERGED where every solve of the step ended
                             # on a minimum, else the first failure's
    reason: str              # the status in words
    residual: float          # max |F| / F_i at the step's state
    changed: bool            # the contact network is not the one of the step before
    split: int               # halvings the step needed (0: it went in one solve)
    state: ComposedState
    time_s: float | None = None          # seconds into the switch, where the schedule has a time
    molten: np.ndarray | None = None     # (n,) molten fractions, where the heat model gives them
    stiffness: np.ndarray | None = None  # (n,) every particle's k at the step

    @property
    def converged(self) -> bool:
        return self.status == st.CONVERGED


class PathReport:
    """What a switch in place reports of its ``path`` (each step's ``forces``, ``changed`` and
    ``converged``), whatever the solver: the frictionless one here, the frictional one of
    granforce.design.in_place_friction. A subclass says whether its fresh state converged."""

    @property
    def steps(self) -> int:
        return len(self.path) - 1

    @property
    def forces_end(self) -> np.ndarray:
        return self.path[-1].forces

    @property
    def same_state(self) -> bool:
        return self.path[-1].converged and self.fresh_converged and self.max_difference <= SAME_STATE_TOL

    @property
    def rearranged(self) -> tuple:
        return tuple(p.step for p in self.path if p.changed)

    @property
    def failed(self) -> tuple:
        """Steps that ended on no minimum even at the finest split: the path past them is suspect."""
        return tuple(p.step for p in self.path if not p.converged)


@dataclass(frozen=True, eq=False)
class InPlaceSwitch(PathReport):
    start: str
    target: str
    schedule: str
    path: tuple              # InPlaceStep, step 0 (A) to step ``steps``
    fresh: ComposedState     # B solved from the scene's start (in a cycle's return, A's own state)
    forces_fresh: np.ndarray  # its F_o,p / F_i on the bottom wall
    bottom: np.ndarray       # the particles (0-based) whose floor forces ``forces`` gives, in order
    force_unit: float        # what the forces are divided by (F_i where the scene has a load)
    max_difference: float    # largest |contact force| difference, end against fresh, / force_unit
    stiffness_path: StiffnessPath | None = None   # what the switch followed

    @property
    def fresh_converged(self) -> bool:
        return self.fresh.converged

    @property
    def split(self) -> tuple:
        return tuple(p.step for p in self.path if p.split)



@dataclass(frozen=True, eq=False)
class InPlaceCycles:
    legs: tuple              # InPlaceSwitch: A to B, B to A, ... (2K), each from the end of the one before

    @property
    def cycles(self) -> int:
        return len(self.legs) // 2

    @property
    def drift(self) -> tuple:
        """Each return's largest contact force difference from A's own state (/ force_unit)."""
        return tuple(leg.max_difference for leg in self.legs[1::2])


def bottom_forces(scene: ComposedScene, state: ComposedState, unit: float) -> np.ndarray:
    """The floor forces of the scene's reported bottom particles, over ``unit``."""
    return state.wall_forces(BOTTOM)[scene.bottom] / unit


def _contacts(state: ComposedState) -> dict:
    """{(body, body): normal force}, a pair keyed the same whichever way the list holds it."""
    i, j = state.contact_i, state.contact_j
    keys = zip(np.minimum(i, j).tolist(), np.maximum(i, j).tolist())
    return dict(zip(keys, state.contact_force.tolist()))


def contact_difference(a: ComposedState, b: ComposedState) -> float:
    """The largest difference of any contact's force between two states, a contact one of them
    lacks counted at zero force (the scene's force units)."""
    ca, cb = _contacts(a), _contacts(b)
    return max((abs(ca.get(key, 0.0) - cb.get(key, 0.0)) for key in ca.keys() | cb.keys()), default=0.0)


def _increment(solve, k_lo, k_hi, before, lo, hi, depth):
    """The state at ``hi`` of the way from k_lo to k_hi, from the state ``before`` at ``lo``: one
    solve, or, where it ends on no minimum, two halves, each split again as it needs,
    ``MAX_SPLIT`` halvings at most. Returns (state, halvings used, the first solve that still
    ended on no minimum, else the state); a half that fails still hands its state on, so the
    state is at ``hi``."""
    # the step's own k at its end, not k_lo + (k_hi - k_lo) rounded: the path's k exactly
    state = solve(k_hi if hi == 1.0 else k_lo + (k_hi - k_lo) * hi, before)
    if state.converged or depth == MAX_SPLIT:
        return state, depth, state
    mid = 0.5 * (lo + hi)
    first, d1, worst1 = _increment(solve, k_lo, k_hi, before, lo, mid, depth + 1)
    second, d2, worst2 = _increment(solve, k_lo, k_hi, first, mid, hi, depth + 1)
    return second, max(d1, d2), worst1 if not worst1.converged else worst2


def first_step(scene: ComposedScene, path: StiffnessPath, state, unit: float) -> InPlaceStep:
    """Step 0 of ``path``: the state it starts from."""
    return InPlaceStep(0, float(path.fraction[0]), bottom_forces(scene, state, unit), state.status, state.reason,
                       state.residual / unit, False, 0, state, *_extras(path, 0))


def _extras(path: StiffnessPath, s: int) -> tuple:
    return (None if path.times_s is None else float(path.times_s[s]),
            None if path.molten is None else path.molten[s].copy(), path.k[s].copy())


def follow_path(scene: ComposedScene, path: StiffnessPath, start: InPlaceStep, unit: float,
                solve: Callable | None = None, solve_options: dict | None = None) -> tuple:
    """Steps 1..S of ``path`` from step 0 ``start``, each solved from the one before (module doc).
    ``solve(k, state_before) -> state``: the static increment (default: the composed solver's
    Newton from the state before, with ``solve_options``); a state with a ``q``, a ``status``, a
    ``residual``, its contacts and floor forces as granforce.dem.composed.static.ComposedState's."""
    options = dict(solve_options or {})
    if solve is None:
        def solve(k, before):
            return static_state(scene, k, start=before.q, **options)
    steps = [start]
    for s in range(1, path.steps + 1):
        before = steps[-1].state
        # a failed step still hands on its state: the flag says the path past it is suspect
        state, halvings, worst = _increment(solve, path.k[s - 1], path.k[s], before, 0.0, 1.0, 0)
        changed = _contacts(state).keys() != _contacts(before).keys()
        steps.append(InPlaceStep(s, float(path.fraction[s]), bottom_forces(scene, state, unit), worst.status,
                                 worst.reason, state.residual / unit, changed, halvings, state, *_extras(path, s)))
    return tuple(steps)


def check_in_place(start: str, target: str | None, steps, schedule: str | None,
                   what=("the start", "the target", "steps", "schedule")) -> None:
    """Refuse, in one line, a switch in place that cannot be made (``what``: how the caller names
    the start, the target, the steps and the schedule); a target of None is not yet known, a
    schedule of None the caller's own path."""
    if schedule is not None and schedule not in SCHEDULES:
        raise UserError(f"{what[3]} {schedule}: switching in place serves the linear and thermal schedules")
    if not (isinstance(steps, (int, np.integer)) and not isinstance(steps, bool) and steps >= 1):
        raise UserError(f"{what[2]} {steps}: switching in place takes at least one step")
    if target is not None and start == target:
        raise UserError(f"{what[1]} {target}: it is {what[0]}; switching in place needs a target that differs")


def check_cycles(cycles, what: str = "cycles") -> None:
    if not (isinstance(cycles, (int, np.integer)) and not isinstance(cycles, bool) and cycles >= 1):
        raise UserError(f"{what} {cycles}: cycling in place takes at least one cycle (A to B to A)")


def _solve_start(scene, k_a, genome, options) -> ComposedState:
    state = static_state(scene, k_a, **options)
    if not state.converged:
        raise UserError(f"start genome {genome}: the composed solver reaches no stable state from the "
                        f"scene's start ({state.reason}), so there is nothing to switch from")
    return state


def switch_in_place(scene: ComposedScene, genome_a, genome_b, steps: int = STEPS, schedule: str = "linear",
                    solve_options: dict | None = None, *, path: StiffnessPath | None = None,
                    start: ComposedState | None = None, fresh: ComposedState | None = None) -> InPlaceSwitch:
    """Switch ``scene`` (a frictionless composed scene) from pattern A to pattern B in place:
    A's state, then the stiffness ``path`` (default: the linear schedule's ``steps``), each step
    solved from the one before (module doc). ``start``: the state to switch from (default: A
    solved from the scene's start); ``fresh``: B's state to compare the end with (default: B
    solved from the scene's start). ``solve_options``: keywords of
    granforce.dem.composed.static.static_state (tol, max_fire, max_newton), for every solve."""
    a = parse_genome(genome_a, scene.n, what="start genome")
    b = parse_genome(genome_b, scene.n, what="target genome")
    k_a, k_b = scene.stiffness(a), scene.stiffness(b)
    if path is None:
        check_in_place(genome_to_str(a), genome_to_str(b), steps, schedule)
        if schedule != "linear":
            raise ValueError(f"the {schedule} schedule's stiffness path is the caller's (in_place_path.thermal_path)")
        path = linear_path(k_a, k_b, steps)
    else:
        check_in_place(genome_to_str(a), genome_to_str(b), path.steps, None)
        if not (np.array_equal(path.k[0], k_a) and np.array_equal(path.k[-1], k_b)):
            raise ValueError("the stiffness path must start on A's k and end on B's")
    options = dict(solve_options or {})
    # one unit for the whole path: F_i under a load; in a box the law's units, as simulate reports
    unit = force_unit(scene)
    state = _solve_start(scene, k_a, genome_to_str(a), options) if start is None else start
    steps_done = follow_path(scene, path, first_step(scene, path, state, unit), unit, solve_options=options)
    fresh = static_state(scene, k_b, **options) if fresh is None else fresh
    return InPlaceSwitch(genome_to_str(a), genome_to_str(b), path.schedule, steps_done, fresh,
                         bottom_forces(scene, fresh, unit), np.asarray(scene.bottom).copy(), unit,
                         contact_difference(steps_done[-1].state, fresh) / unit, path)


def cycle_in_place(scene: ComposedScene, genome_a, genome_b, cycles: int, steps: int = STEPS,
                   solve_options: dict | None = None, *, paths: tuple | None = None) -> InPlaceCycles:
    """Switch A to B to A in place, ``cycles`` times, each switch from the end of the one before:
    every arrival at B set beside B fresh, every return to A beside A's own state (its drift).
    ``paths``: the (A to B, B to A) stiffness paths (default: the linear schedule's ``steps``)."""
    check_cycles(cycles)
    a = genome_to_str(parse_genome(genome_a, scene.n, what="start genome"))
    b = genome_to_str(parse_genome(genome_b, scene.n, what="target genome"))
    check_in_place(a, b, steps if paths is None else paths[0].steps, None)
    options = dict(solve_options or {})
    if paths is None:
        k_a, k_b = scene.stiffness(parse_genome(a)), scene.stiffness(parse_genome(b))
        paths = linear_path(k_a, k_b, steps), linear_path(k_b, k_a, steps)
    forward, back = paths
    legs = [switch_in_place(scene, a, b, solve_options=options, path=forward)]
    own_a, fresh_b = legs[0].path[0].state, legs[0].fresh
    for leg in range(1, 2 * cycles):
        there = leg % 2 == 0
        legs.append(switch_in_place(scene, *((a, b) if there else (b, a)), solve_options=options,
                                    path=forward if there else back, start=legs[-1].path[-1].state,
                                    fresh=fresh_b if there else own_a))
    return InPlaceCycles(tuple(legs))
