"""dO/dk_p of a force objective at the final state of a composed scene with friction
(granforce.dem.composed.friction), through its sticking tangent: ``granforce sensitivity`` of a
composed frictional scene (docs/scenes.md, "Friction on composed scenes").

A frictional state holds its path in its springs. Where every contact sticks, a small change of
the moduli moves the state while the springs' anchors stay where the path left them: a change
dz of the state stretches each spring by its contact's slip, (u_i - u_j) . t + phi_i + phi_j for
a pair (u a disk's displacement, phi = R theta its turn, t = z x n), u_i . t + phi_i at a wall,
as md's step stretches it, and no spring reaches its Coulomb cap. The state is then the root of

    r(z, k) = (every disk's force, its torque / R, a free top's net force) = 0,

z each disk's x, y and phi and a free top's height; so an objective O(z, k) has

    dO/dk_p = dO/dk_p (at fixed z) - lambda . dr/dk_p,    J^T lambda = dO/dz,    J = dr/dz,

J the sticking tangent stiffness (not symmetric: a pair's torque acts at R - d/2, its slip is
taken at R). r is md's own force kernel (contact_forces) with the springs carried from the
state and stretched by z's slip at an uncapped Coulomb limit; J and dr/dk are its central
differences, the floor forces' too. A disk that touches nothing (a rattler), and a turn no
contact resists (a disk whose contacts are all frictionless), drop out; under a periodic x
with frictionless walls a uniform shift is a zero mode, and the first disk's x is held.

A contact at the Coulomb limit makes the response one-sided (a change that loads it slips it
further, one that unloads it leaves it stuck): a state with sliding contacts has no derivative,
and the reason counts them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.dem.composed import friction as cf
from granforce.dem.composed.friction import ComposedFrictionalRun, ComposedFrictionalState
from granforce.dem.geometry.boundary import BOTTOM
from granforce.dem.status import REASONS

DZ_STEP = 1e-6      # the central differences in z: D (a turn's phi in D too)
DK_STEP = 1e-6      # in k: k_p (1 +- DK_STEP)
SINGULAR = 1e-13    # a pivot below this fraction of the largest: J is singular
OPENING = 1e-9      # a contact whose overlap is below this fraction of its disk's radius is about to open
UNCAPPED = 1e300    # the Coulomb limit of a sticking contact's linearisation: never reached


@dataclass(frozen=True, eq=False)
class ComposedFrictionalSensitivity:
    """As granforce.dem.static.adjoint.Sensitivity (value, dk, reasons, reason, near_opening),
    with the final state's sliding contacts, its load (None in a box) and its units."""

    value: float
    dk: np.ndarray              # (n,) dO/dk_p; NaN where ``reasons`` says why, or all where ``reason``
    reasons: dict               # 0-based particle -> why its derivative is not a number
    reason: str                 # why there is none, or ""
    near_opening: list          # (i, j) contacts about to open (j < 0: a wall, -1 - code)
    sliding: int                # contacts at the Coulomb limit at the final state
    load: float | None
    units: str
    run: ComposedFrictionalRun


def _none(run, reason, sliding=0, value=np.nan, load=None):
    return ComposedFrictionalSensitivity(value, np.full(run.scene.n, np.nan), {}, reason, [], sliding, load,
                                         run.units, run)


def sliding_reason(count: int, load: float | None) -> str:
    at = "the final state" + ("" if load is None else f" (F_i = {load:g})")
    return (f"{count} contact{'s' if count != 1 else ''} slide{'s' if count == 1 else ''} at {at}: at the Coulomb "
            "limit a change of modulus moves the state one way if it loads the contact (it slips) and another if it "
            "unloads it (it sticks), so the derivative is not defined there (one-sided); a larger mu or softer "
            "tangential springs (kt_ratio) can leave every contact sticking")


class StickingSystem:
    """r(z, k) of a frictional state with its springs' anchors held (module docstring)."""

    def __init__(self, scene, k: np.ndarray, friction, state: ComposedFrictionalState):
        self.scene, self.friction, self.state = scene, friction, state
        self.k0 = np.ascontiguousarray(k, dtype=np.float64)
        self.m = state.q.size                      # 2n (+ 1 a free top)
        self.size = self.m + scene.n               # then every disk's phi

    def residual(self, z: np.ndarray, k: np.ndarray | None = None) -> np.ndarray:
        """(f, tau / R) at z: positions q* + z[:m], turns phi = z[m:], springs stretched from the
        state's by the slip; k the moduli (the state's where None), the pair rule's choice held."""
        scene, fr, s = self.scene, self.friction, self.state
        k = self.k0 if k is None else np.ascontiguousarray(k, dtype=np.float64)
        u = np.ascontiguousarray(z[:self.m], dtype=np.float64)
        q = s.q + u
        wh = np.ascontiguousarray(z[self.m:] / scene.radius, dtype=np.float64)
        f = np.empty(self.m)
        tau = np.empty(scene.n)
        cf.contact_forces(q, u, wh, k, self.k0, scene.radius, scene.active, s.pairs, int(s.counts[0]),
                          *cf.kernel_args(scene), s.fext.copy(), UNCAPPED if fr.mu > 0 else 0.0,
                          UNCAPPED if fr.mu_wall > 0 else 0.0, fr.kt_ratio, fr.mindlin, s.xi.copy(), s.xiw.copy(),
                          1.0, f, tau)
        return np.concatenate([f, tau / scene.radius])

    def jacobian(self) -> np.ndarray:
        jac = np.empty((self.size, self.size))
        z = np.zeros(self.size)
        for a in range(self.size):
            z[a] = DZ_STEP
            up = self.residual(z)
            z[a] = -DZ_STEP
            down = self.residual(z)
            z[a] = 0.0
            jac[:, a] = (up - down) / (2.0 * DZ_STEP)
        return jac

    def k_derivatives(self) -> np.ndarray:
        """dr/dk_p at fixed z, (size, n)."""
        z = np.zeros(self.size)
        out = np.zeros((self.size, self.scene.n))
        for p in np.flatnonzero(self.scene.active):
            h = DK_STEP * self.k0[p]
            k = self.k0.copy()
            k[p] += h
            up = self.residual(z, k)
            k[p] = self.k0[p] - h
            out[:, p] = (up - self.residual(z, k)) / (2.0 * h)
        return out


def _floor(scene, k, friction, state, q, unit) -> np.ndarray:
    probe = cf.ComposedFrictionalState(q, state.v, state.a_old, state.w, state.alpha_old, state.pairs, state.counts,
                                       state.ref, state.xi, state.xiw, state.fext)
    return cf.floor_forces(scene, np.ascontiguousarray(k, dtype=np.float64), friction, probe, unit)


def _geometric(forces, where) -> float:
    f = np.clip(forces[list(where)], 0.0, None)
    return float(np.prod(f) ** (1.0 / f.size))


def composed_frictional_sensitivity(run: ComposedFrictionalRun, spec) -> ComposedFrictionalSensitivity:
    """dO/dk_p of force objective ``spec`` (granforce.design.objectives.ObjectiveSpec, on the bottom
    wall) at the final state of ``run`` (granforce.dem.composed.friction.relax); ``reason`` says
    why there is none: the objective, a relaxation that did not converge, sliding contacts, a
    particle off the floor, a singular tangent."""
    import scipy.linalg

    scene, friction, k = run.scene, run.friction, np.asarray(run.k, dtype=float)
    n = scene.n
    last = run.stages[-1]
    load = last.load if scene.free_top else None
    if spec.kind != "force" or spec.wall != "bottom":
        return _none(run, f"{spec.name} is a {spec.kind}" + (f" on the {spec.wall} wall" if spec.kind == "force"
                     else "") + ": a friction scene's derivative is of floor forces", load=load)
    if not run.converged:
        s = len(run.stages)
        return _none(run, f"the relaxation did not converge at stage {s}" + (f" (F_i = {last.load:g})" if load is not
                     None else "") + f": {REASONS.get(last.status, last.status)}; a derivative needs its final state",
                     load=load)
    bottom = [int(b) for b in scene.bottom]
    off = [p + 1 for p in spec.particles if p >= len(bottom)]
    if off:
        return _none(run, f"particle {', '.join(map(str, off))} is not on the floor", load=load)
    if last.sliding:
        return _none(run, sliding_reason(int(last.sliding), load), int(last.sliding), load=load)
    state = last.state
    unit = run.force_unit
    where = list(spec.particles)
    floor = _floor(scene, k, friction, state, state.q, unit)
    value = _geometric(floor, where)
    if not value > 0.0:
        return _none(run, "a particle of the objective has lost its floor contact, so the geometric mean is 0 and "
                     "kinked there", value=value, load=load)
    system = StickingSystem(scene, k, friction, state)
    jac = system.jacobian()
    keep = np.any(jac != 0.0, axis=1) | np.any(jac != 0.0, axis=0)
    touched = keep.copy()
    if scene.periodic and friction.mu_wall == 0.0:
        # a uniform shift along the period moves nothing: hold the first disk that carries force
        held = [2 * i for i in range(n) if keep[2 * i]]
        if held:
            keep[held[0]] = False
    idx = np.flatnonzero(keep)
    lu, piv = scipy.linalg.lu_factor(jac[np.ix_(idx, idx)])
    pivots = np.abs(np.diag(lu))
    if pivots.min() <= SINGULAR * pivots.max():
        return _none(run, "the sticking tangent is singular at this state (a disk free to roll, for example one held "
                     "by a single contact): no first-order derivative", value=value, load=load)
    # dO/dz: a floor force moves with its disk's y alone; dO/dk at fixed z with its own modulus
    dodz = np.zeros(system.size)
    dodk = np.zeros(n)
    for p in {bottom[c] for c in where}:
        q = state.q.copy()
        q[2 * p + 1] += DZ_STEP
        up = _geometric(_floor(scene, k, friction, state, q, unit), where)
        q[2 * p + 1] -= 2 * DZ_STEP
        dodz[2 * p + 1] = (up - _geometric(_floor(scene, k, friction, state, q, unit), where)) / (2 * DZ_STEP)
        kk = k.copy()
        h = DK_STEP * k[p]
        kk[p] += h
        up = _geometric(_floor(scene, kk, friction, state, state.q, unit), where)
        kk[p] = k[p] - h
        dodk[p] = (up - _geometric(_floor(scene, kk, friction, state, state.q, unit), where)) / (2 * h)
    lam = np.zeros(system.size)
    lam[idx] = scipy.linalg.lu_solve((lu, piv), dodz[idx], trans=1)
    dk = dodk - lam[idx] @ system.k_derivatives()[idx]
    reasons = {}
    for p in range(n):
        if not scene.active[p]:
            reasons[p] = "a vacancy"
        elif not touched[[2 * p, 2 * p + 1, system.m + p]].any():
            reasons[p] = "a rattler: it carries no force, so its modulus enters nothing"
        else:
            continue
        dk[p] = np.nan
    return ComposedFrictionalSensitivity(value, dk, reasons, "", _near_opening(scene, k, friction, state), 0, load,
                                         run.units, run)


def _near_opening(scene, k, friction, state) -> list:
    i, j, _, _ = cf.frictional_contacts(scene, k, friction, state)
    out = []
    n = scene.n
    for a, b in zip(i, j):
        a, b = int(a), int(b)
        if b >= n:
            w = b - n
            from granforce.dem.composed import kernels as kn

            top = state.q[2 * n] if scene.free_top else scene.height
            d = kn.wall_overlap(w, scene.radius[a], state.q[2 * a], state.q[2 * a + 1], scene.width, top)
            if d < OPENING * scene.radius[a]:
                out.append((a, -1 - w))
            continue
        from granforce.dem.composed import kernels as kn

        dx, dy = kn.separation(state.q, a, b, scene.periodic, scene.width)
        d = scene.radius[a] + scene.radius[b] - np.hypot(dx, dy)
        if d < OPENING * scene.radius[a]:
            out.append((a, b))
    return out
