"""Switching in place (docs/switching.md, "Switching in place"): a packing changes its pattern
under its load, from its own state, as the hardware switches it, not assembled afresh.

From pattern A's static state (solved from the scene's start, the paper's protocol) every
changing particle's stiffness moves from its old modulus to its new one in ``steps`` equal steps
(the ``linear`` schedule), and the packing follows quasi-statically: each step is one static
solve of the composed solver (granforce.dem.composed.static) from the step before. A step must
end on a minimum (converged, not a saddle); where it does not, its increment is halved, up to
``MAX_SPLIT`` times, and the result says which steps needed it and which still failed.

The end state is set beside B solved freshly from the scene's start by the same solver: where B
has one stable state and nothing rearranges irreversibly (no friction), the two are the same.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.dem import status as st
from granforce.dem.composed.scene import ComposedScene
from granforce.dem.composed.static import ComposedState, force_scale, static_state
from granforce.dem.geometry.boundary import BOTTOM
from granforce.errors import UserError
from granforce.genome import genome_to_str, parse_genome

SCHEDULES = ("linear",)
STEPS = 50             # the default number of stiffness steps
MAX_SPLIT = 4          # halvings of a failing step: down to 1/16 of its stiffness increment
SAME_STATE_TOL = 1e-6  # every contact force within this x F_i: the same state


@dataclass(frozen=True, eq=False)
class InPlaceStep:
    step: int                # 0 is A's own state; 1..steps the switch
    fraction: float          # of the way from A's stiffnesses to B's
    forces: np.ndarray       # F_o,p / F_i on the bottom wall
    status: int              # granforce.dem.status code: CONVERGED where every solve of the step ended
                             # on a minimum, else the first failure's
    reason: str              # the status in words
    residual: float          # max |F| / F_i at the step's state
    changed: bool            # the contact network is not the one of the step before
    split: int               # halvings the step needed (0: it went in one solve)
    state: ComposedState

    @property
    def converged(self) -> bool:
        return self.status == st.CONVERGED


@dataclass(frozen=True, eq=False)
class InPlaceSwitch:
    start: str
    target: str
    schedule: str
    path: tuple              # InPlaceStep, step 0 (A) to step ``steps``
    fresh: ComposedState     # B solved from the scene's start
    forces_fresh: np.ndarray  # its F_o,p / F_i on the bottom wall
    bottom: np.ndarray       # the particles (0-based) whose floor forces ``forces`` gives, in order
    force_unit: float        # what the forces are divided by (F_i where the scene has a load)
    max_difference: float    # largest |contact force| difference, end against fresh, / force_unit

    @property
    def steps(self) -> int:
        return len(self.path) - 1

    @property
    def forces_end(self) -> np.ndarray:
        return self.path[-1].forces

    @property
    def same_state(self) -> bool:
        return self.path[-1].converged and self.fresh.converged and self.max_difference <= SAME_STATE_TOL

    @property
    def rearranged(self) -> tuple:
        return tuple(p.step for p in self.path if p.changed)

    @property
    def split(self) -> tuple:
        return tuple(p.step for p in self.path if p.split)

    @property
    def failed(self) -> tuple:
        """Steps that ended on no minimum even at the finest split: the path past them is suspect."""
        return tuple(p.step for p in self.path if not p.converged)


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


def _stiffness(k_a, k_b, fraction):
    # B's own k at the end, not k_a + (k_b - k_a) rounded, so that the end compares with B fresh
    return k_b.copy() if fraction == 1.0 else k_a + (k_b - k_a) * fraction


def _increment(scene, k_a, k_b, q, lo, hi, depth, options):
    """The state at fraction ``hi`` from the state ``q`` at ``lo``: one solve, or, where it ends
    on no minimum, two halves, each split again as it needs, ``MAX_SPLIT`` halvings at most.
    Returns (state, halvings used, the first solve that still ended on no minimum, else the
    state); a half that fails still hands its state on, so the state is at ``hi``."""
    state = static_state(scene, _stiffness(k_a, k_b, hi), start=q, **options)
    if state.converged or depth == MAX_SPLIT:
        return state, depth, state
    mid = 0.5 * (lo + hi)
    first, d1, worst1 = _increment(scene, k_a, k_b, q, lo, mid, depth + 1, options)
    second, d2, worst2 = _increment(scene, k_a, k_b, first.q, mid, hi, depth + 1, options)
    return second, max(d1, d2), worst1 if not worst1.converged else worst2


def check_in_place(start: str, target: str | None, steps, schedule: str,
                   what=("the start", "the target", "steps", "schedule")) -> None:
    """Refuse, in one line, a switch in place that cannot be made (``what``: how the caller names
    the start, the target, the steps and the schedule); a target of None is not yet known."""
    if schedule not in SCHEDULES:
        later = "; the thermal schedule is not yet served" if schedule == "thermal" else ""
        raise UserError(f"{what[3]} {schedule}: switching in place serves the linear schedule only{later}")
    if not (isinstance(steps, (int, np.integer)) and not isinstance(steps, bool) and steps >= 1):
        raise UserError(f"{what[2]} {steps}: switching in place takes at least one step")
    if target is not None and start == target:
        raise UserError(f"{what[1]} {target}: it is {what[0]}; switching in place needs a target that differs")


def switch_in_place(scene: ComposedScene, genome_a, genome_b, steps: int = STEPS, schedule: str = "linear",
                    solve_options: dict | None = None) -> InPlaceSwitch:
    """Switch ``scene`` (a frictionless composed scene) from pattern A to pattern B in place:
    A's state, then ``steps`` stiffness steps, each solved from the one before (module doc).
    ``solve_options``: keywords of granforce.dem.composed.static.static_state (tol, max_fire,
    max_newton), for every solve alike."""
    a = parse_genome(genome_a, scene.n, what="start genome")
    b = parse_genome(genome_b, scene.n, what="target genome")
    check_in_place(genome_to_str(a), genome_to_str(b), steps, schedule)
    options = dict(solve_options or {})
    k_a, k_b = scene.stiffness(a), scene.stiffness(b)
    # one unit for the whole path: F_i under a load; in a box, the stiffer end's force scale
    unit = force_scale(scene, np.maximum(k_a, k_b))
    state = static_state(scene, k_a, **options)
    if not state.converged:
        raise UserError(f"start genome {genome_to_str(a)}: the composed solver reaches no stable state from the "
                        f"scene's start ({state.reason}), so there is nothing to switch from")
    path = [InPlaceStep(0, 0.0, bottom_forces(scene, state, unit), state.status, state.reason, state.residual / unit,
                        False, 0, state)]
    for s in range(1, steps + 1):
        before = path[-1].state
        # a failed step still hands on its state: the flag says the path past it is suspect
        state, halvings, worst = _increment(scene, k_a, k_b, before.q, (s - 1) / steps, s / steps, 0, options)
        changed = _contacts(state).keys() != _contacts(before).keys()
        path.append(InPlaceStep(s, s / steps, bottom_forces(scene, state, unit), worst.status, worst.reason,
                                state.residual / unit, changed, halvings, state))
    fresh = static_state(scene, k_b, **options)
    return InPlaceSwitch(genome_to_str(a), genome_to_str(b), schedule, tuple(path), fresh,
                         bottom_forces(scene, fresh, unit), np.asarray(scene.bottom).copy(), unit,
                         contact_difference(path[-1].state, fresh) / unit)
