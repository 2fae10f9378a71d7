"""dO/dk_p of a frictional ramp's last state, through its sticking tangent.

A frictional state is a state of its path (granforce.dem.friction.ramp): its springs hold the
history of every load step before. Its response to a small change of the moduli is still
defined where every contact sticks: the springs' anchors stay where the path left them, and
the state is the equilibrium of its last load step taken as one static increment
(granforce.dem.friction.qs_kernel) from the state before, springs carried,

    r(z, k) = 0,    dz/dk = -J^-1 dr/dk,    J = dr/dz (the sticking contacts' consistent tangent),

so a quantity O(z, k) of the state has

    dO/dk_p = dO/dk_p (at fixed z) - lambda . dr/dk_p,    J^T lambda = dO/dz:

one more linear solve, as the frictionless adjoint (granforce.dem.static.adjoint). z holds each
disk's x, y and phi = R theta (its turn over the increment), then the top wall's height; J is
not symmetric (a torque's lever arm is R - d/2, its slip's R). The partial derivatives are
central differences of the increment's own residual and of the floor forces at fixed z.

Where a contact slides (at the Coulomb limit) the state's response is one-sided: a stiffer
modulus can load it past the cap (it slips further) or unload it (it sticks), and the two
sides differ. There the derivative is not defined, and :func:`frictional_sensitivity` says how
many contacts slide instead.

The ramp does not hand back its springs (granforce.dem.friction.ramp.Ramp holds positions), so
:func:`ramp_states` replays it with the same public steps (md.start_state, md.advance,
qs_ramp.qs_step, qs_ramp.store), following the ramp's record where the ramp decided something
a replay cannot see (a step nudged off a saddle), and checks that every step's state is the
ramp's to the bit. The last step is then re-solved as one increment from the state before, to a
tighter tolerance (a step that md took, or that took load substeps, moves by the few 1e-6 D
that separate md's path from one increment's: ``shift``). With one load there is no step
before: the increment is the switch-on's last relaxation (quasistatic) or the state itself
(md), at the same load.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from granforce.dem.friction.md import (FrictionalState, advance, inertia, sliding_contacts, start_state)
from granforce.dem.friction.qs_kernel import assemble
from granforce.dem.friction.qs_ramp import QS_SOFT, SPARSE_FROM, qs_step, store
from granforce.dem.friction.ramp import (QS_PREDICT, QS_SWITCH_ON_TOL, RAMP_MAX_STEPS, RAMP_STEPS, RAMP_TOL, Ramp,
                                         bottom_forces, frictional_ramp, frictional_ramp_state, md_then_increment,
                                         qs_tries)
from granforce.dem.laws.friction import Friction
from granforce.dem.relax.md import md_timestep
from granforce.dem.relax.protocol import roundoff_floor
from granforce.dem.scene import Scene
from granforce.dem.status import CONVERGED, REASONS

# the last increment is re-solved to this fraction of F_i (or the round-off floor's TIGHT_FLOOR
# multiple): the adjoint's state, and the finite differences' re-solves, need more than the
# ramp's 1e-8
TIGHT = 1e-12
TIGHT_FLOOR = 4.0
DK_STEP = 1e-5      # the central differences of r in k_p: k_p (1 +- DK_STEP)
DY_STEP = 1e-4      # of a floor force in y_p: its overlap (1 +- DY_STEP)
SINGULAR = 1e-13    # a pivot below this fraction of the largest: J is singular
OPENING = 1e-9      # a contact whose overlap is below this fraction of its disk's radius is about to open


class ReplayError(RuntimeError):
    """The replay left the ramp's path: this module no longer follows granforce.dem.friction.ramp."""


def copy_state(state: FrictionalState) -> FrictionalState:
    return FrictionalState(*(getattr(state, f.name).copy() for f in fields(state)))


def _nudge(scene: Scene, state: FrictionalState, normal: np.ndarray) -> None:
    # the ramp's nudge off a saddle (granforce.dem.friction.ramp), replayed where its record says
    noise = 1e-6 * normal
    noise[-1] = 0.0
    noise[:-1].reshape(-1, 2)[~scene.active] = 0.0
    state.q[:] += noise
    for a in (state.v, state.w, state.a_old, state.alpha_old):
        a[:] = 0.0


def start_unknowns(scene: Scene, state: FrictionalState) -> np.ndarray:
    """The increment's unknowns at ``state`` (x, y, phi = 0 per disk, then the top wall)."""
    n = scene.n
    z = np.zeros(3 * n + 1)
    z[0:3 * n:3] = state.q[0:2 * n:2]
    z[1:3 * n:3] = state.q[1:2 * n:2]
    z[3 * n] = state.q[2 * n]
    return z


def state_of(z: np.ndarray) -> np.ndarray:
    """q (interleaved x, y, then the top wall) of the increment's unknowns."""
    n = (z.size - 1) // 3
    q = np.empty(2 * n + 1)
    q[0:2 * n:2] = z[0:3 * n:3]
    q[1:2 * n:2] = z[1:3 * n:3]
    q[2 * n] = z[3 * n]
    return q


@dataclass(frozen=True, eq=False)
class RampEnd:
    """The last step of a replayed ramp: the state before it (``start``; None with one load under
    md), the state after, and the last increment's unknowns where the ramp's step was one
    increment (None where md took it, or load substeps)."""

    start: FrictionalState | None
    last: FrictionalState
    z: np.ndarray | None


def _qs_tries(scene, k, friction, state, load, tol_abs, rot, memo):
    # the ramp's tries of the static increment (qs_tries), its predictor kept in ``memo``
    for attempt, (substeps, soft) in enumerate(qs_tries(scene.n)):
        guess = None
        pred, prev_load = memo
        if QS_PREDICT and attempt == 0 and pred is not None and prev_load is not None and state.load != prev_load:
            guess = pred * ((load - state.load) / (state.load - prev_load))
        status, _, _, _, z, xi, xiw = qs_step(scene, k, friction, state, load, tol_abs, substeps, soft=soft,
                                              guess=guess)
        if status == CONVERGED:
            memo[:] = [z - start_unknowns(scene, state), state.load]
            state.fext[-1] = -float(load)
            store(scene, k, friction, state, z, xi, xiw, rot)
            return z if substeps == 1 else None
    raise ReplayError("the ramp's quasi-static step converged, its replay's did not")


def ramp_states(scene: Scene, k: np.ndarray, friction: Friction, ramp: Ramp, ramp_steps: int = RAMP_STEPS,
                tol: float = RAMP_TOL, max_steps: int = RAMP_MAX_STEPS, solver: str = "md") -> RampEnd:
    """Replay ``ramp`` (frictional_ramp's, with these arguments; every step converged) and return
    its last step's states. Raises ReplayError where a step's state is not the ramp's."""
    quasi = solver == "quasistatic"
    loads = ramp.loads
    dt = md_timestep(max(scene.k_ratio, float(k.max())))
    down = float(scene.points[:, 1].sum())
    rot = inertia(scene)
    rng = np.random.default_rng(0)
    state = start_state(scene, k, friction, loads[0])
    memo = [None, None]
    start, z = None, None
    for step, load in enumerate(loads):
        start = copy_state(state) if step > 0 else None
        z = None
        f_in = float(load) - down
        tol_abs = max(tol * f_in, roundoff_floor(f_in, k, scene.radius, scene.n_bottom, scene.width, scene.q0[-1]))
        done = False
        if quasi and step > 0 and ramp.quasistatic[step]:
            z = _qs_tries(scene, k, friction, state, load, tol_abs, rot, memo)
            done = True
        if quasi and step == 0 and QS_SWITCH_ON_TOL * f_in > tol_abs:
            status, _, _ = advance(scene, k, friction, state, load, 0, dt, QS_SWITCH_ON_TOL * f_in, max_steps,
                                   inertia_=rot)
            if status == CONVERGED:
                before = copy_state(state)
                status, _, _, _, z0, xi, xiw = qs_step(scene, k, friction, state, load, tol_abs)
                if status == CONVERGED:
                    store(scene, k, friction, state, z0, xi, xiw, rot)
                    start, z, done = before, z0, True
            if not done:
                advance(scene, k, friction, state, load, 0, dt, tol_abs, max_steps, inertia_=rot)
                done = True
        if not done and quasi and step > 0 and scene.n >= SPARSE_FROM:
            md_then_increment(scene, k, friction, state, load, tol_abs, f_in, rot,
                              lambda first, to: advance(scene, k, friction, state, load, ramp_steps if first else 0,
                                                        dt, to, max_steps, inertia_=rot))
            memo[:] = [None, memo[1]]
        elif not done:
            advance(scene, k, friction, state, load, 0 if step == 0 else ramp_steps, dt, tol_abs, max_steps,
                    inertia_=rot)
            memo[:] = [None, memo[1]]
        if ramp.buckled[step]:
            _nudge(scene, state, rng.standard_normal(state.q.size))
            memo[:] = [None, memo[1]]
            advance(scene, k, friction, state, load, 0, dt, tol_abs, max_steps, inertia_=rot)
            start, z = None if step == 0 else start, None
        if not np.array_equal(state.q, ramp.q[step]):
            raise ReplayError(f"the replay of the ramp left its path at step {step + 1} (F_i = {load:g}): "
                              "granforce.dem.friction.sensitivity no longer follows granforce.dem.friction.ramp")
    return RampEnd(start, state, z)


@dataclass(frozen=True, eq=False)
class Increment:
    """The last load step as one static increment (granforce.dem.friction.qs_kernel): from
    ``start`` (its unknowns z0, springs xi0 per pair (n, n), xiw0 (n, 4)) to ``load`` (fext, in
    the increment's layout), solved at ``z`` with springs ``xi``, ``xiw``."""

    scene: Scene
    friction: Friction
    start: FrictionalState
    load: float
    f_in: float
    z0: np.ndarray
    xi0: np.ndarray
    xiw0: np.ndarray
    fext: np.ndarray
    z: np.ndarray
    xi: np.ndarray
    xiw: np.ndarray
    residual: float     # max |r| at z, units of F_i

    def residual_at(self, k: np.ndarray, z: np.ndarray | None = None) -> np.ndarray:
        """r(z, k), (3n + 1,): the increment's net forces, torques / R and the top wall's force."""
        return self._assemble(k, self.z if z is None else z, False)[0]

    def jacobian(self, k: np.ndarray, soft: float = QS_SOFT) -> np.ndarray:
        """dr/dz at the solution (``soft``: the sliding contacts' share of k_t; a sticking state's
        does not depend on it)."""
        return self._assemble(k, self.z, True, soft)[1]

    def _assemble(self, k, z, want_jac, soft=QS_SOFT):
        s, fr = self.scene, self.friction
        m = z.size
        r = np.empty(m)
        jac = np.empty((m, m)) if want_jac else np.empty((1, 1))
        assemble(np.ascontiguousarray(z, dtype=float), self.z0, np.ascontiguousarray(k, dtype=float), s.radius,
                 s.active, s.width, self.fext, fr.mu, fr.mu_wall, fr.kt_ratio, fr.mindlin, self.xi0, self.xiw0,
                 np.zeros_like(self.xi0), np.zeros_like(self.xiw0), r, jac, want_jac, soft)
        return r, jac


def increment_of(scene: Scene, k: np.ndarray, friction: Friction, start: FrictionalState, load: float,
                 z: np.ndarray, tol_abs: float) -> Increment | None:
    """The increment from ``start`` to ``load``, re-solved by Newton from ``z`` to ``tol_abs``;
    None where it does not converge."""
    n = scene.n
    z0 = start_unknowns(scene, start)
    status, _, res, _, z, xi, xiw = qs_step(scene, k, friction, start, load, tol_abs, 1, guess=z - z0)
    if status != CONVERGED:
        return None
    xi0 = np.zeros((n, n))
    count = int(start.counts[0])
    xi0[start.pairs[:count, 0], start.pairs[:count, 1]] = start.xi[:count]
    fext = np.zeros(3 * n + 1)
    fext[0:3 * n:3] = scene.fext[0:2 * n:2]
    fext[1:3 * n:3] = scene.fext[1:2 * n:2]
    fext[3 * n] = -float(load)
    f_in = float(load) - float(scene.points[:, 1].sum())
    return Increment(scene, friction, start, float(load), f_in, z0, xi0, start.xiw.copy(), fext, z, xi, xiw,
                     res / f_in)


def last_increment(scene: Scene, k: np.ndarray, friction: Friction, end: RampEnd, load: float,
                   tol: float = TIGHT) -> Increment | None:
    """The replayed ramp's last step as one increment, solved to ``tol`` F_i (or the round-off
    floor), else to the ramp's own state's residual; None where neither converges."""
    start = end.start if end.start is not None else end.last
    z = end.z if end.z is not None else start_unknowns(scene, end.last)
    f_in = float(load) - float(scene.points[:, 1].sum())
    floor = roundoff_floor(f_in, k, scene.radius, scene.n_bottom, scene.width, scene.q0[-1])
    for tol_abs in (max(tol * f_in, TIGHT_FLOOR * floor), max(RAMP_TOL * f_in, 100.0 * floor)):
        inc = increment_of(scene, k, friction, start, load, z, tol_abs)
        if inc is not None:
            return inc
    return None


def count_sliding(scene: Scene, k: np.ndarray, friction: Friction, inc: Increment) -> int:
    """The contacts at the Coulomb limit at the increment's solution (md.sliding_contacts: the
    ramp's own count, |F_t| >= (1 - 1e-9) mu F_n)."""
    state = copy_state(inc.start)
    state.fext[-1] = -inc.load
    store(scene, k, friction, state, inc.z, inc.xi, inc.xiw)
    return int(sliding_contacts(state.q, k, scene.radius, scene.active, state.pairs, int(state.counts[0]),
                                scene.width, state.xi, state.xiw, friction.mu, friction.mu_wall, friction.kt_ratio,
                                friction.mindlin))


def floor_value(scene: Scene, k: np.ndarray, z: np.ndarray, spec, f_in: float) -> tuple[float, np.ndarray]:
    """(the objective's geometric mean of floor forces / F_i, each particle's force) at z."""
    forces = bottom_forces(scene, k, state_of(z), f_in)
    where = {int(p): b for b, p in enumerate(scene.bottom)}
    f = forces[[where[p] for p in spec.particles]]
    return float(np.prod(np.clip(f, 0.0, None)) ** (1.0 / f.size)), f


def objective_gradients(scene: Scene, k: np.ndarray, z: np.ndarray, spec, f_in: float):
    """(value, dO/dz, dO/dk at fixed z) of a floor-force objective, by central differences (a floor
    force depends on its disk's y and modulus only)."""
    value, f = floor_value(scene, k, z, spec, f_in)
    dz, dk = np.zeros(z.size), np.zeros(scene.n)
    for p, fp in zip(spec.particles, f):
        h = DY_STEP * (scene.radius[p] - z[3 * p + 1])
        for sign in (1.0, -1.0):
            zz = z.copy()
            zz[3 * p + 1] += sign * h
            dz[3 * p + 1] += sign * value / f.size / fp * _force(scene, k, zz, p, f_in) / (2 * h)
            kk = k.copy()
            kk[p] *= 1.0 + sign * DK_STEP
            dk[p] += sign * value / f.size / fp * _force(scene, kk, z, p, f_in) / (2 * DK_STEP * k[p])
    return value, dz, dk


def _force(scene, k, z, p, f_in):
    b = int(np.flatnonzero(scene.bottom == p)[0])
    return float(bottom_forces(scene, k, state_of(z), f_in)[b])


def residual_derivatives(inc: Increment, k: np.ndarray) -> np.ndarray:
    """dr/dk at fixed z, (3n + 1, n), by central differences of the increment's residual."""
    out = np.zeros((inc.z.size, k.size))
    for p in np.flatnonzero(inc.scene.active):
        h = DK_STEP * k[p]
        up, down = k.copy(), k.copy()
        up[p] += h
        down[p] -= h
        out[:, p] = (inc.residual_at(up) - inc.residual_at(down)) / (2 * h)
    return out


@dataclass(frozen=True, eq=False)
class FrictionalSensitivity:
    """As granforce.dem.static.adjoint.Sensitivity (value, dk, reasons, reason, near_opening),
    with the last state's sliding contacts, the ramp and the state the derivative is of."""

    value: float
    dk: np.ndarray              # (n,) dO/dk_p; NaN where ``reasons`` says why, or all where ``reason``
    reasons: dict               # 0-based particle -> why its derivative is not a number
    reason: str                 # why there is none, or ""
    near_opening: list          # (i, j) contacts about to open (j < 0: a wall, as the adjoint's codes)
    sliding: int                # contacts at the Coulomb limit at the last state
    ramp: Ramp
    q: np.ndarray | None        # the last increment's state (2n + 1,), None where it was not re-solved
    shift: float                # max |q - the ramp's last state|, D


def _none(n, reason, ramp, sliding=0, value=np.nan, q=None, shift=np.nan):
    return FrictionalSensitivity(value, np.full(n, np.nan), {}, reason, [], sliding, ramp, q, shift)


def frictional_sensitivity(scene: Scene, genome: str, friction: Friction, loads, spec,
                           ramp_steps: int = RAMP_STEPS, tol: float = RAMP_TOL, max_steps: int = RAMP_MAX_STEPS,
                           solver: str = "quasistatic", points=None) -> FrictionalSensitivity:
    """dO/dk_p at the last state of ``genome``'s frictional ramp over ``loads`` (frictional_ramp's
    arguments, ``points`` a load case's presses at each step) for objective ``spec``
    (granforce.design.objectives.ObjectiveSpec: a force on the bottom wall). ``reason`` says why
    there is none: the objective, a ramp that did not converge, contacts sliding at the last
    state (``sliding`` > 0), a singular tangent."""
    from granforce.genome import parse_genome

    n = scene.n
    k = scene.stiffness(parse_genome(genome, n)).astype(float)
    if points is None:
        ramp = frictional_ramp(scene, genome, friction, loads, ramp_steps, tol, max_steps, solver=solver)
    else:
        ramp, last = frictional_ramp_state(scene, genome, friction, loads, ramp_steps, tol, max_steps, solver=solver,
                                           points=points)
    if spec.kind != "force" or spec.wall != "bottom":
        return _none(n, f"{spec.name} is a {spec.kind} {'on the ' + spec.wall + ' wall' if spec.kind == 'force' else ''}"
                     .rstrip() + ": a friction scene's derivative is of floor forces", ramp)
    if not ramp.converged.all():
        s = int(np.flatnonzero(~ramp.converged)[0])
        why = REASONS.get(int(ramp.status[s]), "not reached") if ramp.status[s] >= 0 else "not reached"
        return _none(n, f"the ramp did not converge at step {s + 1} of {ramp.loads.size} (F_i = {ramp.loads[s]:g}: "
                     f"{why}); a derivative needs its last state", ramp)
    off = [p + 1 for p in spec.particles if p not in set(int(b) for b in scene.bottom)]
    if off:
        return _none(n, f"particle {', '.join(map(str, off))} is not on the bottom row", ramp)
    if ramp.sliding[-1] > 0:
        f_in = float(ramp.loads[-1] if ramp.f_in is None else ramp.f_in[-1])
        return _none(n, sliding_reason(int(ramp.sliding[-1]), f_in), ramp, int(ramp.sliding[-1]))
    if points is None:
        end = ramp_states(scene, k, friction, ramp, ramp_steps, tol, max_steps, solver)
    else:
        # a load case's presses: the state before the last step is the same ramp one step
        # shorter (a step depends on those before it alone), the last step re-solved under the
        # case's end loads (the scene at its top and presses)
        before = frictional_ramp_state(scene, genome, friction, loads[:-1], ramp_steps, tol, max_steps,
                                       solver=solver, points=points[:-1])[1] if len(loads) > 1 else None
        end = RampEnd(before, last, None)
        scene = scene.with_loads(float(ramp.loads[-1]), np.asarray(points, dtype=float)[-1])
    inc = last_increment(scene, k, friction, end, float(ramp.loads[-1]))
    if inc is None:
        return _none(n, "the last load step does not re-solve as one quasi-static increment from the state before "
                     "(its Newton did not converge)", ramp)
    return increment_sensitivity(inc, k, spec, ramp)


def sliding_reason(count: int, load: float) -> str:
    return (f"{count} contact{'s' if count != 1 else ''} slide{'s' if count == 1 else ''} at the last state "
            f"(F_i = {load:g}): at the Coulomb limit a change of modulus moves the state one way if it loads the "
            "contact (it slips) and another if it unloads it (it sticks), so the derivative is not defined there "
            "(one-sided); a ramp that ends on a small step down, or softer tangential springs (kt_ratio), can leave "
            "every contact sticking")


def increment_sensitivity(inc: Increment, k: np.ndarray, spec, ramp: Ramp | None = None) -> FrictionalSensitivity:
    """The adjoint of the increment's equilibrium (module docstring) for a floor-force objective."""
    import scipy.linalg

    scene = inc.scene
    n = scene.n
    q = state_of(inc.z)
    shift = float(np.abs(q - ramp.q[-1]).max()) if ramp is not None else np.nan
    sliding = count_sliding(scene, k, inc.friction, inc)
    if sliding:
        return _none(n, sliding_reason(sliding, inc.f_in), ramp, sliding, q=q, shift=shift)
    value, dodz, dodk = objective_gradients(scene, k, inc.z, spec, inc.f_in)
    if not value > 0.0:
        return _none(n, "a particle of the objective has lost its floor contact, so the geometric mean is 0 and "
                     "kinked there", ramp, value=value, q=q, shift=shift)
    jac = inc.jacobian(k)
    if not np.array_equal(jac, inc.jacobian(k, soft=0.5)):
        return _none(n, "a contact sits within 1e-9 of its Coulomb limit: the derivative is one-sided there", ramp,
                     value=value, q=q, shift=shift)
    keep = np.any(jac != 0.0, axis=1) | np.any(jac != 0.0, axis=0)
    lu, piv = scipy.linalg.lu_factor(jac[np.ix_(keep, keep)])
    pivots = np.abs(np.diag(lu))
    if pivots.min() <= SINGULAR * pivots.max():
        return _none(n, "the sticking tangent is singular at this state (a disk free to roll, for example one held "
                     "by a single contact): no first-order derivative", ramp, value=value, q=q, shift=shift)
    lam = np.zeros(inc.z.size)
    lam[keep] = scipy.linalg.lu_solve((lu, piv), dodz[keep], trans=1)
    dk = dodk - lam @ residual_derivatives(inc, k)
    reasons = {}
    for p in range(n):
        if not scene.active[p]:
            reasons[p] = "a vacancy"
        elif not keep[3 * p:3 * p + 3].any():
            reasons[p] = "a rattler: it carries no force, so its modulus enters nothing"
        else:
            continue
        dk[p] = np.nan
    return FrictionalSensitivity(value, dk, reasons, "", _near_opening(scene, k, q), 0, ramp, q, shift)


def _near_opening(scene, k, q):
    from granforce.dem.static.adjoint import state_contacts

    sc = state_contacts(scene, k, q)
    opening = sc.overlap < OPENING * scene.radius[sc.i]
    return [(int(a), int(b)) for a, b in zip(sc.i[opening], sc.j[opening])]
