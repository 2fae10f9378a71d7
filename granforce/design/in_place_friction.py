"""Switching in place with friction (issue 34, item 5): a frictional packing changes its pattern
under its load, from its own state, its contacts' springs carried, as the hardware switches it.

A's state is A's frictional ramp to the load (the Instron protocol of
granforce.dem.friction.ramp: switched on at the first load on the touching lattice, each later
load reached from the state before). Then every changing particle's stiffness moves linearly
from A's modulus to B's in ``steps`` steps (exactly B's at the last), each one increment from the
state before with every spring carried: the quasi-static return map first (qs_ramp.qs_step, its
tries as the ramp's (qs_tries), a try's substeps splitting the stiffness increment, and a step
that changes the contact network split until its end no longer moves with the split: _refined);
where no try
converges, or the increment ends on a saddle, md takes the step (the new stiffnesses at once,
then ``ramp_steps`` md steps at the load and relaxed, as an Instron stage is) and the step is
listed in ``md_steps``. ``stiffness_ramp_every`` = n > 0 gives md's step the Instron stage's
ramp instead of the jump: the stiffnesses raised linearly from the step before's to the step's
over the ``ramp_steps`` md steps, in sub-increments of n md steps (each at the stiffness of its
last md step: at n = 1, md step s of the ramp at k_from + (k_to - k_from) s / ramp_steps, as the
load is ramped), then relaxed; tests/lammps_in_place.py's default protocol.

B fresh is B's own ramp to the same load from the touching lattice (the paper's protocol). With
friction the two need not meet: the springs remember the path.

The ramp is run here, not by frictional_ramp, because that returns each step's positions and
not its springs, and the switch starts from the springs. It is frictional_ramp's protocol step
for step (tests/test_in_place_friction.py holds the two to the same forces).
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from granforce.dem.core import require
from granforce.dem.forces import pair_constants
from granforce.dem.friction.md import (FrictionalState, advance, contact_list, inertia, residual, sliding_contacts,
                                      start_state, state_forces)
from granforce.dem.friction.qs_ramp import qs_step, store
from granforce.dem.friction.qs_ramp import SPARSE_FROM
from granforce.dem.friction.ramp import (PROBE_DT_FACTOR, PROBE_FAST_STEPS, QS_PREDICT, QS_SWITCH_ON_TOL, QS_TRIES,
                                         RAMP_MAX_STEPS, RAMP_SOLVERS, RAMP_STEPS, RAMP_TOL, bottom_forces,
                                         md_then_increment, qs_tries)
from granforce.dem.geometry.contacts import SKIN, build_pairs
from granforce.dem.laws.friction import Friction
from granforce.dem.relax.md import md_timestep
from granforce.dem.relax.protocol import check_minimum, roundoff_floor
from granforce.dem.scene import Scene
from granforce.dem.status import CONVERGED, MAX_STEPS, REASONS, HasStatus
from granforce.design.in_place import PathReport, check_in_place
from granforce.design.in_place_path import END_TOL, StiffnessPath, linear_path
from granforce.errors import UserError
from granforce.genome import genome_to_str, mirror_permutation, parse_genome

STEPS = 10
# a stiffness step that changes the contact network: its parts doubled until two ends agree to
# this, x F_i (_refined), up to MAX_PARTS parts
REFINE_TOL = 1e-4
MAX_PARTS = 16
NETWORK_TOL = 1e-3    # x F_i: a contact carrying more than this that opens or closes changes the network
NOT_SOLVED = -1     # fresh_status where B's own ramp was skipped (``fresh=False``)
LOAD_STEP = 0.005   # configs/friction_ramp.yaml's Instron ramp: 0.005 a step from 0.005


def default_loads(load: float) -> np.ndarray:
    """The Instron ramp to ``load``: equal steps of about LOAD_STEP, the last exactly ``load``."""
    m = max(1, int(round(float(load) / LOAD_STEP)))
    out = np.round(np.arange(1, m + 1) * (float(load) / m), 12)
    out[-1] = float(load)
    return out


@dataclass(frozen=True, eq=False)
class FrictionalStep(HasStatus):
    step: int                 # 0 is A's ramped state; 1..steps the switch
    fraction: float           # of the way from A's stiffnesses to B's
    forces: np.ndarray        # F_o,p / F_i of the bottom disks on the floor
    status: int               # granforce.dem.status code of the step's last relaxation
    residual: float           # largest force or torque / R, / F_i
    changed: bool             # the contact network is not the step before's
    sliding: int              # contacts at the Coulomb limit
    md: bool                  # md took the step (the increment did not converge, or ended on a saddle)
    md_steps: int             # md steps the step used (0 where the increment took it)
    iterations: int           # Newton iterations of the increment's tries
    buckled: bool             # md's state was a saddle and was nudged off it
    state: FrictionalState
    time_s: float | None = None       # the linear schedule has steps, not times
    molten: np.ndarray | None = None  # nor molten fractions


@dataclass(frozen=True, eq=False)
class FrictionalInPlaceSwitch(PathReport):
    start: str
    target: str
    schedule: str
    friction: Friction
    loads: np.ndarray          # the ramp that made A's state and B's fresh one
    path: tuple                # FrictionalStep, step 0 (A) to ``steps``
    fresh: FrictionalState     # B ramped from the touching lattice
    fresh_status: int
    forces_fresh: np.ndarray   # its F_o,p / F_i
    bottom: np.ndarray         # the particles (0-based) whose floor forces ``forces`` gives
    force_unit: float          # F_i
    max_difference: float      # largest contact force difference (normal or tangential), end vs fresh, / F_i
    stiffness_path: StiffnessPath | None = None   # what the switch followed

    @property
    def fresh_converged(self) -> bool:
        return self.fresh_status == CONVERGED

    @property
    def md_steps(self) -> tuple:
        return tuple(p.step for p in self.path[1:] if p.md)

    @property
    def slid(self) -> tuple:
        """(step, contacts at the Coulomb limit) of each step where any sits there."""
        return tuple((p.step, p.sliding) for p in self.path[1:] if p.sliding)


def contact_forces(scene: Scene, k, friction: Friction, state: FrictionalState) -> dict:
    """{(i, j): (F_n, F_t)} of every closed contact, a wall w of disk i keyed (i, n + w)."""
    n, m = scene.n, int(state.counts[0])
    size = m + 4 * n
    i, j, fn, ft = np.zeros(size, np.int64), np.zeros(size, np.int64), np.zeros(size), np.zeros(size)
    count = contact_list(state.q, np.asarray(k, dtype=float), scene.radius, scene.active, state.pairs, m, scene.width,
                         state.xi, state.xiw, friction.mu, friction.mu_wall, friction.kt_ratio, friction.mindlin,
                         i, j, fn, ft)
    return {(a, b): (f, t) for a, b, f, t in zip(i[:count].tolist(), j[:count].tolist(), fn[:count].tolist(),
                                                  ft[:count].tolist())}


def contact_difference(a: dict, b: dict) -> float:
    """The largest difference of any contact's normal or tangential force, a contact one side
    lacks counted at zero."""
    zero = (0.0, 0.0)
    return max((max(abs(a.get(c, zero)[0] - b.get(c, zero)[0]), abs(a.get(c, zero)[1] - b.get(c, zero)[1]))
                for c in a.keys() | b.keys()), default=0.0)


def _copy(state: FrictionalState) -> FrictionalState:
    return FrictionalState(*(getattr(state, f.name).copy() for f in fields(state)))


def _z_of(q: np.ndarray, n: int) -> np.ndarray:
    """The increment's unknowns at md's q: x, y, phi = 0 per disk, then the top wall."""
    z = np.zeros(3 * n + 1)
    z[0:3 * n:3], z[1:3 * n:3], z[3 * n] = q[0:2 * n:2], q[1:2 * n:2], q[2 * n]
    return z


class _Protocol:
    """The stages the ramp and the switch are made of, on one scene and friction law."""

    def __init__(self, scene, friction, ramp_steps, tol, max_steps):
        self.scene, self.friction = scene, friction
        self.ramp_steps, self.tol, self.max_steps = ramp_steps, tol, max_steps
        self.dt = md_timestep(float(scene.k_ratio))   # both patterns' k are 1 and k_ratio
        self.rot = inertia(scene)
        self.down = float(scene.points[:, 1].sum())
        mirror = None
        if not scene.has_points and np.all(scene.radius == scene.radius[0]):
            p = mirror_permutation(tuple(scene.rows))
            mirror = p if np.all(scene.active == scene.active[p]) else None
        self.mirror = mirror

    def f_in(self, load):
        return float(load) - self.down

    def tol_abs(self, k, load):
        s = self.scene
        f_in = self.f_in(load)
        return max(self.tol * f_in, roundoff_floor(f_in, k, s.radius, s.n_bottom, s.width, s.q0[-1]))

    def md(self, k, state, load, ramp_steps, tol_abs):
        return advance(self.scene, k, self.friction, state, load, ramp_steps, self.dt, tol_abs, self.max_steps,
                       inertia_=self.rot)

    def md_step(self, k_from, k_to, state, load, tol_abs, every):
        """md's stiffness step from ``k_from`` to ``k_to`` at ``load`` (``state`` moved in place).
        ``every`` 0: ``md`` at k_to (the new stiffnesses at once, ramp_steps md steps, relaxed);
        ``every`` = n > 0: the stiffnesses ramped linearly over the ramp_steps md steps in
        sub-increments of n md steps (the last one shorter where n does not divide ramp_steps),
        each at the stiffness of its last md step, then relaxed at k_to. Returns (status, md steps,
        residual)."""
        if every <= 0:
            return self.md(k_to, state, load, self.ramp_steps, tol_abs)
        total, done = self.ramp_steps, 0
        while done < total:
            end = min(done + every, total)
            k = k_to if end == total else k_from + (k_to - k_from) * (end / total)
            # a stage of (end - done) "ramp" steps at the load it is at, no relaxation after
            status, used, res = advance(self.scene, k, self.friction, state, load, end - done, self.dt, tol_abs, 0,
                                        inertia_=self.rot)
            done += used
            if status not in (CONVERGED, MAX_STEPS):
                return status, done, res
        status, used, res = self.md(k_to, state, load, 0, tol_abs)
        return status, done + used, res

    def qs(self, k_from, k_to, state, load, tol_abs, substeps, soft, guess):
        """One try of the increment to (k_to, load) from ``state`` (left as it is): the stiffness
        increment in ``substeps`` equal parts, each a return-map solve from the part before.
        Returns (the state reached or None, Newton iterations, the increment's z - z_start)."""
        scene, friction, n = self.scene, self.friction, self.scene.n
        if k_from is k_to:
            # a load step: qs_step splits the load itself, as the ramp's tries do
            status, it, _, _, z, xi, xiw = qs_step(scene, k_to, friction, state, load, tol_abs, substeps, soft=soft,
                                                   guess=guess)
            if status != CONVERGED:
                return None, it, None
            out = _copy(state)
            out.fext[-1] = -float(load)
            store(scene, k_to, friction, out, z, xi, xiw, self.rot)
            return out, it, z - _z_of(state.q, n)
        out, iters = _copy(state), 0
        for part in range(1, substeps + 1):
            k = k_to if part == substeps else k_from + (k_to - k_from) * (part / substeps)
            status, it, _, _, z, xi, xiw = qs_step(scene, k, friction, out, load, tol_abs, 1, soft=soft,
                                                   guess=guess if substeps == 1 else None)
            iters += it
            if status != CONVERGED:
                return None, iters, None
            store(scene, k, friction, out, z, xi, xiw, self.rot)
        return out, iters, _z_of(out.q, n) - _z_of(state.q, n)

    def saddle(self, k, state, tol_abs) -> bool:
        """frictional_ramp's test: without friction the Hessian's; with it, a mirror-symmetric
        state (md keeps a symmetry to the bit) nudged on a copy and relaxed, first at
        PROBE_DT_FACTOR md steps: a saddle if it settles away."""
        scene = self.scene
        if self.friction.mu == 0.0 and self.friction.mu_wall == 0.0:
            pairs = np.zeros((12 * scene.n + 16, 2), np.int64)
            cpair, ref = np.zeros(pairs.shape[0]), np.zeros(scene.n_dof)
            npairs = build_pairs(state.q, scene.radius, scene.active, SKIN, pairs, ref)
            pair_constants(k, scene.radius, pairs, npairs, cpair)
            return not check_minimum(np.ascontiguousarray(state.q), k, scene.radius, scene.active, pairs, cpair,
                                     npairs, scene.width)[0]
        if self.mirror is None:
            return False
        n, q, p = scene.n, state.q, self.mirror
        x, y = q[0:2 * n:2], q[1:2 * n:2]
        if not (np.abs(x - (scene.width - x[p]))[scene.active].max() < 1e-9
                and np.abs(y - y[p])[scene.active].max() < 1e-9):
            return False
        if self._probe(k, state, PROBE_DT_FACTOR * self.dt, tol_abs, PROBE_FAST_STEPS) is False:
            return False
        return bool(self._probe(k, state, self.dt, tol_abs, self.max_steps))

    def _probe(self, k, state, dt, tol_abs, max_steps):
        probe = _copy(state)
        # the ramp's probe nudge: seed 1, the same for every state
        self.nudge(probe, np.random.default_rng(1).standard_normal(self.scene.n_dof))
        status, _, _ = advance(self.scene, k, self.friction, probe, state.load, 0, dt, tol_abs, max_steps,
                               inertia_=self.rot)
        if status != CONVERGED:
            return None
        return float(np.abs(probe.q - state.q).max()) > 1e-4

    def nudge(self, state, normal):
        noise = 1e-6 * normal
        noise[-1] = 0.0
        noise[:-1].reshape(-1, 2)[~self.scene.active] = 0.0
        state.q[:] += noise
        for a in (state.v, state.w, state.a_old, state.alpha_old):
            a[:] = 0.0

    def settle(self, k, state, load, status, used, res, tol_abs, rng):
        """md's state off a saddle, as the ramp takes it: nudged (seeded ``rng``) and relaxed.
        Returns (status, md steps, residual, buckled)."""
        if status == CONVERGED and self.saddle(k, state, tol_abs):
            self.nudge(state, rng.standard_normal(state.q.size))
            status, more, res = self.md(k, state, load, 0, tol_abs)
            return status, used + more, res, True
        return status, used, res, False


def _ramp(proto: _Protocol, k, loads, solver, rng):
    """frictional_ramp's protocol at ``loads``, keeping the state. Returns (state, status)."""
    state = start_state(proto.scene, k, proto.friction, loads[0])
    predictor, prev_load = None, None
    for step, load in enumerate(loads):
        tol_abs = proto.tol_abs(k, load)
        f_in = proto.f_in(load)
        done, used, status, res = False, 0, CONVERGED, 0.0
        if solver == "quasistatic" and step > 0:
            for attempt, (substeps, soft) in enumerate(qs_tries(proto.scene.n)):
                guess = None
                if QS_PREDICT and attempt == 0 and predictor is not None and state.load != prev_load:
                    guess = predictor * ((load - state.load) / (state.load - prev_load))
                new, _, move = proto.qs(k, k, state, load, tol_abs, substeps, soft, guess)
                if new is not None:
                    predictor, prev_load, state, done = move, state.load, new, True
                    break
        if solver == "quasistatic" and step == 0 and QS_SWITCH_ON_TOL * f_in > tol_abs:
            # the ramp's switch-on: md to QS_SWITCH_ON_TOL F_i, the increment finishes it
            status, used, res = proto.md(k, state, load, 0, QS_SWITCH_ON_TOL * f_in)
            if status == CONVERGED:
                new, _, _ = proto.qs(k, k, state, load, tol_abs, 1, QS_TRIES[0][1], None)
                if new is not None:
                    state, done = new, True
            if not done:
                status, more, res = proto.md(k, state, load, 0, tol_abs)
                used, done = used + more, True
        if not done and solver == "quasistatic" and step > 0 and proto.scene.n >= SPARSE_FROM:
            status, used, res, _ = md_then_increment(
                proto.scene, k, proto.friction, state, load, tol_abs, f_in, proto.rot,
                lambda first, to: proto.md(k, state, load, proto.ramp_steps if first else 0, to))
            predictor = None
        elif not done:
            status, used, res = proto.md(k, state, load, 0 if step == 0 else proto.ramp_steps, tol_abs)
            predictor = None
        status, used, res, buckled = proto.settle(k, state, load, status, used, res, tol_abs, rng)
        if buckled:
            predictor = None
        if status != CONVERGED:
            return state, status
    return state, CONVERGED


def _switch_step(proto: _Protocol, k_from, k_to, state, load, predictor, rng, ramp_every: int, contacts: dict):
    """One stiffness step at ``load`` (md's, where it takes it, ``proto.md_step``'s with
    ``ramp_every``); ``contacts``: contact_forces of ``state``. Returns
    (state, status, md steps, residual, took md, iterations, buckled, the increment's move or
    None, the state's contact_forces or None)."""
    tol_abs = proto.tol_abs(k_to, load)
    iters = 0
    for attempt, (substeps, soft) in enumerate(qs_tries(proto.scene.n)):
        guess = predictor if (QS_PREDICT and attempt == 0) else None
        new, it, move = proto.qs(k_from, k_to, state, load, tol_abs, substeps, soft, guess)
        iters += it
        if new is not None:
            new, more, move, here = _refined(proto, k_from, k_to, state, load, tol_abs, substeps, soft, new,
                                             move, contacts)
            iters += more
            if not proto.saddle(k_to, new, tol_abs):
                return new, CONVERGED, 0, 0.0, False, iters, False, move, here
            break   # a saddle is not where the packing goes, and every try would find it again: md's step
    state = _copy(state)
    if proto.scene.n >= SPARSE_FROM:
        # a large packing: md only until the rearrangement is over, the increment finishes it
        status, used, res, more = md_then_increment(
            proto.scene, k_to, proto.friction, state, load, tol_abs, proto.f_in(load), proto.rot,
            lambda first, to: (proto.md_step(k_from, k_to, state, load, to, ramp_every) if first
                               else proto.md(k_to, state, load, 0, to)))
        iters += more
    else:
        status, used, res = proto.md_step(k_from, k_to, state, load, tol_abs, ramp_every)
    status, used, res, buckled = proto.settle(k_to, state, load, status, used, res, tol_abs, rng)
    return state, status, used, res, True, iters, buckled, None, None


def _refined(proto: _Protocol, k_from, k_to, state, load, tol_abs, parts, soft, new, move, before: dict):
    """The increment's end where its path matters. Where a step keeps the contact network (no
    contact carrying more than NETWORK_TOL F_i opens or closes: granforce.dem.static.
    continuation's test, and the issue's), one part is its path: measured on the 1,000-disk file,
    more parts moved the ends by at most 2.6e-5 F_i. Where the network changes, the return map's
    end moves with the parts the stiffness change is taken in (one part a step of ten put Random
    2 to C* 3.4e-3 F_i off LAMMPS's ramp, and 1.4e-3 off 160 one-part steps), so the parts are
    doubled until two ends agree to REFINE_TOL F_i in every contact force (or MAX_PARTS, or a
    finer try that fails: the last converged one stands). ``before``: contact_forces of
    ``state``. Returns (state, Newton iterations, move, its contact_forces)."""
    scene, friction = proto.scene, proto.friction
    here = contact_forces(scene, k_to, friction, new)
    f_in, iters = proto.f_in(load), 0
    if not _network_changed(before, here, NETWORK_TOL * f_in):
        return new, 0, move, here
    while parts < MAX_PARTS:
        parts *= 2
        finer, it, finer_move = proto.qs(k_from, k_to, state, load, tol_abs, parts, soft, None)
        iters += it
        if finer is None:
            break
        there = contact_forces(scene, k_to, friction, finer)
        agree = contact_difference(here, there) / f_in <= REFINE_TOL
        new, move, here = finer, finer_move, there
        if agree:
            break
    return new, iters, move, here


def _network_changed(before: dict, after: dict, carried: float) -> bool:
    """A contact closed at one end and open at the other that carries more than ``carried`` at
    the end where it is closed (granforce.dem.static.continuation's test of a step)."""
    return (any(fn > carried for key, (fn, _) in before.items() if key not in after)
            or any(fn > carried for key, (fn, _) in after.items() if key not in before))


def _residual(proto, k, state):
    f, tau = state_forces(proto.scene, k, proto.friction, state)
    return float(residual(f, tau, proto.scene.radius, proto.scene.active))


def _checked_loads(loads, load: float) -> np.ndarray:
    loads = default_loads(load) if loads is None else np.asarray(loads, dtype=float).reshape(-1)
    if loads.size == 0 or abs(loads[-1] - float(load)) > 1e-12:
        raise UserError(f"loads end at {loads[-1] if loads.size else 'nothing'}: the ramp to A's state must end "
                        f"at the load {load}")
    return loads


def _checked_solvers(**solvers) -> None:
    for name, solver in solvers.items():
        if solver not in RAMP_SOLVERS:
            raise UserError(f"{name.replace('_', ' ')} {solver}: choose one of {', '.join(RAMP_SOLVERS)}")


def ramped_state(scene: Scene, friction: Friction, genome, load: float, loads=None, ramp_steps: int = RAMP_STEPS,
                 tol: float = RAMP_TOL, max_steps: int = RAMP_MAX_STEPS,
                 ramp_solver: str = "md") -> tuple[FrictionalState, int]:
    """(state, status) of a pattern's frictional ramp to ``load`` from the touching lattice: the
    state a switch in place starts from, and the fresh one it is set beside (module doc)."""
    g = parse_genome(genome, scene.n)
    loads = _checked_loads(loads, load)
    _checked_solvers(ramp_solver=ramp_solver)
    require(scene, "granforce.dem.friction.md", friction)
    proto = _Protocol(scene, friction, int(ramp_steps), float(tol), int(max_steps))
    return _ramp(proto, scene.stiffness(g).astype(float), loads, ramp_solver, np.random.default_rng(0))


def _checked_path(path: StiffnessPath, k_a: np.ndarray, k_b: np.ndarray) -> None:
    for row, want, what in ((0, k_a, "start"), (-1, k_b, "target")):
        if path.k.shape[1] != want.size or np.max(np.abs(path.k[row] - want) / want) > END_TOL:
            raise ValueError(f"the stiffness path does not {what} on the {what} pattern's stiffness")


def switch_in_place_frictional(scene: Scene, friction: Friction, genome_a, genome_b, load: float,
                               steps: int = STEPS, loads=None, ramp_steps: int = RAMP_STEPS, tol: float = RAMP_TOL,
                               max_steps: int = RAMP_MAX_STEPS, ramp_solver: str = "md",
                               step_solver: str = "quasistatic",
                               start: FrictionalState | None = None, fresh: bool | FrictionalState = True,
                               path: StiffnessPath | None = None,
                               stiffness_ramp_every: int = 0) -> FrictionalInPlaceSwitch:
    """Switch ``scene`` (a frictional lattice scene, free loaded top wall) from A to B in place
    at ``load`` (module doc). ``loads``: the ramp to ``load`` that makes A's state and B's fresh
    one (default ``default_loads(load)``, ending at ``load``); ``ramp_solver`` that ramp's solver
    (frictional_ramp's ``solver``); ``step_solver`` "quasistatic" (the return map, md where it
    fails) or "md" (md every step, as LAMMPS runs it). ``start``: A's state to switch from (the
    end of an earlier switch in place, its springs carried) instead of A's ramp. ``fresh``: False
    skips B's own ramp (a search that reads only the end: ``forces_fresh`` and ``max_difference``
    are NaN, and ``same_state`` false); a state is B's own ramp, already run (ramped_state).
    ``path``: the stiffnesses to follow (granforce.design.in_place_path: the thermal schedule's,
    say); default the linear schedule's ``steps`` equal steps. ``stiffness_ramp_every``: how md
    takes a stiffness step (every step with ``step_solver="md"``, a failed increment's otherwise):
    0 (default) the new stiffnesses at once, then ``ramp_steps`` md steps and relaxed; n > 0 the
    stiffnesses ramped linearly over the ``ramp_steps`` md steps in sub-increments of n md steps,
    then relaxed, as the Instron stage ramps its load (module doc)."""
    a = parse_genome(genome_a, scene.n, what="start genome")
    b = parse_genome(genome_b, scene.n, what="target genome")
    check_in_place(genome_to_str(a), genome_to_str(b), steps if path is None else path.steps,
                   "linear" if path is None else path.schedule)
    loads = _checked_loads(loads, load)
    _checked_solvers(ramp_solver=ramp_solver, step_solver=step_solver)
    if (isinstance(stiffness_ramp_every, bool) or not isinstance(stiffness_ramp_every, (int, np.integer))
            or stiffness_ramp_every < 0):
        raise UserError(f"stiffness_ramp_every {stiffness_ramp_every!r}: md steps per sub-increment of a stiffness "
                        f"step's ramp, an integer >= 0 (0: the new stiffnesses at once)")
    ramp_every = int(stiffness_ramp_every)
    require(scene, "granforce.dem.friction.md", friction)
    proto = _Protocol(scene, friction, int(ramp_steps), float(tol), int(max_steps))
    k_a, k_b = scene.stiffness(a).astype(float), scene.stiffness(b).astype(float)
    if path is None:
        path_ = linear_path(k_a, k_b, steps)
    else:
        _checked_path(path, k_a, k_b)
        path_ = path
    steps = path_.steps
    f_in = proto.f_in(load)
    rng = np.random.default_rng(0)   # nudges off a saddle, seeded as the ramp's
    state, status = (_ramp(proto, k_a, loads, ramp_solver, rng) if start is None
                     else (_copy(start), check_minimum_status(proto, k_a, start, load)))
    if status != CONVERGED:
        raise UserError(f"start genome {genome_to_str(a)}: its frictional ramp to {load} does not converge "
                        f"({REASONS.get(status, status)}), so there is nothing to switch from")

    def record(s, k, st, status, used, md, iters, buckled, before, known=None):
        # a Python loop over every contact (42 ms at 1,000 disks): the step's own where it has them
        contacts = contact_forces(scene, k, friction, st) if known is None else known
        changed = before is not None and contacts.keys() != before.keys()
        slide = int(sliding_contacts(st.q, k, scene.radius, scene.active, st.pairs, int(st.counts[0]), scene.width,
                                     st.xi, st.xiw, friction.mu, friction.mu_wall, friction.kt_ratio,
                                     friction.mindlin))
        step = FrictionalStep(s, float(path_.fraction[s]), bottom_forces(scene, k, st.q, f_in), int(status),
                              _residual(proto, k, st) / f_in, changed, slide, md, int(used), int(iters), buckled, st,
                              None if path_.times_s is None else float(path_.times_s[s]),
                              None if path_.molten is None else path_.molten[s].copy())
        return step, contacts

    first, contacts = record(0, k_a, _copy(state), CONVERGED, 0, False, 0, False, None)
    path = [first]
    k_prev, predictor = k_a, None
    for s in range(1, steps + 1):
        k = path_.k[s].copy()
        if step_solver == "md":
            state = _copy(state)
            tol_abs = proto.tol_abs(k, load)
            status, used, res = proto.md_step(k_prev, k, state, load, tol_abs, ramp_every)
            status, used, res, buckled = proto.settle(k, state, load, status, used, res, tol_abs, rng)
            md, iters, move, known = True, 0, None, None
        else:
            state, status, used, res, md, iters, buckled, move, known = _switch_step(
                proto, k_prev, k, state, load, predictor, rng, ramp_every, contacts)
        step, contacts = record(s, k, state, status, used, md, iters, buckled, contacts, known)
        path.append(step)
        k_prev, predictor = k, move   # equal steps: the last move predicts the next
    if fresh is False:
        return FrictionalInPlaceSwitch(genome_to_str(a), genome_to_str(b), path_.schedule, friction, loads,
                                       tuple(path), None, NOT_SOLVED, np.full(np.asarray(scene.bottom).size, np.nan),
                                       np.asarray(scene.bottom).copy(), f_in, np.nan, path_)
    if isinstance(fresh, FrictionalState):
        fresh_state, fresh_status = fresh, check_minimum_status(proto, k_b, fresh, load)
    else:
        fresh_state, fresh_status = _ramp(proto, k_b, loads, ramp_solver, np.random.default_rng(0))
    diff = contact_difference(contacts, contact_forces(scene, k_b, friction, fresh_state)) / f_in
    return FrictionalInPlaceSwitch(genome_to_str(a), genome_to_str(b), path_.schedule, friction, loads, tuple(path),
                                   fresh_state, int(fresh_status), bottom_forces(scene, k_b, fresh_state.q, f_in),
                                   np.asarray(scene.bottom).copy(), f_in, diff, path_)


def check_minimum_status(proto, k, state: FrictionalState, load: float) -> int:
    """CONVERGED where a given start is an equilibrium at ``load`` (its residual within the
    ramp's tolerance), else MAX_STEPS: a switch does not start from a state that is not one."""
    return CONVERGED if _residual(proto, k, state) <= proto.tol_abs(k, load) else MAX_STEPS


@dataclass(frozen=True, eq=False)
class FrictionalCycles:
    """A to B to A, ``cycles`` times, each leg from the one before's end, springs carried."""
    legs: tuple     # FrictionalInPlaceSwitch, A to B first
    drift: tuple    # each return to A: its largest contact force difference (normal or tangential)
                    # from A's own ramped state, / F_i; with friction it need not come back


def chained_legs(switch, genome_a, genome_b, cycles: int, paths: tuple | None = None, start=None) -> list:
    """The 2 ``cycles`` legs A to B to A ..., each ``switch(here, there, path, start)`` from the
    leg before's end state (``paths``: the (A to B, B to A) stiffness paths, None: the switch's
    default; ``start``: A's state where the caller has it)."""
    if not (isinstance(cycles, (int, np.integer)) and not isinstance(cycles, bool) and cycles >= 1):
        raise UserError(f"--cycles {cycles}: a cycle is at least one switch there and back")
    legs = []
    here, there = genome_a, genome_b
    for leg_number in range(2 * cycles):
        leg = switch(here, there, None if paths is None else paths[leg_number % 2], start)
        legs.append(leg)
        here, there, start = there, here, leg.path[-1].state
    return legs


def cycle_in_place_frictional(scene: Scene, friction: Friction, genome_a, genome_b, load: float, cycles: int,
                              steps: int = STEPS, paths: tuple | None = None, start: FrictionalState | None = None,
                              **options) -> FrictionalCycles:
    """``cycles`` switches A to B and back in place, each from the leg before's end state
    (switch_in_place_frictional's ``options``). ``paths``: the (A to B, B to A) stiffness paths
    (default the linear schedule's); ``start``: A's ramped state, where the caller has it."""
    legs = chained_legs(lambda here, there, path, begin: switch_in_place_frictional(
        scene, friction, here, there, load, steps, start=begin, path=path, **options), genome_a, genome_b, cycles,
        paths, start)
    k_a = scene.stiffness(parse_genome(genome_a, scene.n)).astype(float)
    own = contact_forces(scene, k_a, friction, legs[0].path[0].state)
    drift = tuple(contact_difference(contact_forces(scene, k_a, friction, leg.path[-1].state), own) / leg.force_unit
                  for leg in legs[1::2])
    return FrictionalCycles(tuple(legs), drift)
