"""Friction on the composed scene (docs/scenes.md, "One scene model"): damped dynamics with
disk rotation and a Coulomb history spring at every contact, for every normal law, pair rule,
boundary in x and top wall that the frictionless composed solver serves.

The springs, their lever arms and the drag constant are granforce.dem.friction.md's (the paper
scene's frictional md): velocity Verlet, I = m R^2 / 2, a spring stretched by the slip of the
contact points over each step at the half-step velocities, cut back to mu F_n where it slides,
forgotten where its contact opens, drag B = 0.5 on v and omega. The drag is LAMMPS's (``fix
viscous``): B m v at the half-step velocity, explicit, where the paper scene's md takes it
implicitly (divided by 1 + B dt / 2). Without friction the two reach the same state; with it
the path decides where the packing stops, and LAMMPS's form makes this module LAMMPS's
integrator step for step: on Welch et al.'s box with mu = 0.3 the same md step count and the
same positions to 1e-13 D (tests/test_composed_friction.py; the implicit form was 4e-5 D and
1e-2 relative in the floor forces off). What the composed scene adds is per contact: the normal
law (granforce.dem.laws.normal's pair_law and wall_law), the pair rule, the minimum image under a
periodic x, and a fixed top wall where the top is not free.

The tangential stiffness follows the normal law: ``mindlin`` is Hertz's (kt_ratio k_ij sqrt(R_eff
d), LAMMPS ``tangential mindlin``); ``linear_history`` is kt_ratio times the normal law's own
constant stiffness dF/dd (LAMMPS ``hooke`` with ``tangential linear_history``), under Hertz
kt_ratio k_ij as the paper scene's kernels have it. Mindlin under the harmonic or linear law has
no meaning (its contact radius is Hertz's) and is refused.

A relaxation starts at rest, every spring unstretched, at the scene's start (the lattice or the
file's positions; in a fixed box the box is closed on them at once, as Welch et al.'s FIRE
starts). Under a free top the load is then ramped as the Instron protocol does (each load
reached over ``ramp_steps`` md steps from the state before, then relaxed); in a fixed box there
is one stage. A state is converged when every force and torque / R is below ``tol`` of the
scene's force scale (granforce.dem.composed.static.force_scale: F_i, or max k D in a box) and
the packing is at rest: every drag force B m |v| and torque B I |omega| / R below it too. A
packing passes through force balance while it still moves, and with friction where it stops is
the state: measured on two disks in a box closed on them at once, stopping at the first force
balance left them 6e-3 D from where they come to rest (the paper scene's ramp, loaded gently from
touching disks, stops on force balance alone, as its LAMMPS check does).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import numpy as np

from granforce.dem.composed import kernels as kn
from granforce.dem.composed.scene import ComposedScene
from granforce.dem.composed.static import force_scale
from granforce.dem.geometry.boundary import BOTTOM, LEFT, RIGHT, TOP
from granforce.dem.jit import inlined_kernel, kernel
from granforce.dem.laws.friction import Friction
from granforce.dem.laws.normal import HERTZ, pair_law, pair_stiffness, reduced_radius, wall_law
from granforce.dem.laws.tangential import coulomb_spring
from granforce.dem.relax.md import DRAG, md_timestep
from granforce.dem.status import CAPACITY, CONVERGED, MAX_STEPS, NON_FINITE, SADDLE, HasStatus
from granforce.errors import UserError

RAMP_STEPS = 1000
TOL = 1e-8
MAX_MD_STEPS = 2_000_000   # md steps a stage may take past its ramp
# a nudged copy of a mirror-symmetric state that settles farther than this (D) was on a saddle
SADDLE_MOVE = 1e-4


@inlined_kernel
def _tangential_stiffness(law, mindlin, kt_ratio, kij, kn_, r_eff, d):
    if mindlin:
        return kt_ratio * kij * np.sqrt(r_eff * d)
    if law == HERTZ:
        return kt_ratio * kij
    return kt_ratio * kn_


@inlined_kernel
def _wall_normal(w):
    """The unit normal from a disk to wall ``w``."""
    if w == LEFT:
        return -1.0, 0.0
    if w == RIGHT:
        return 1.0, 0.0
    if w == BOTTOM:
        return 0.0, -1.0
    return 0.0, 1.0


@kernel
def contact_forces(q, vh, wh, k, key, radius, active, pairs, npairs, law, rule, periodic, width, free_top, height,
                   fext, mu, mu_wall, kt_ratio, mindlin, xi, xiw, dt, f, tau):
    """Net force on every dof (f) and torque on every disk (tau), each spring first stretched by
    its contact's slip over ``dt`` at velocities vh, spins wh (dt = 0: the present springs'
    forces). xi (per listed pair) and xiw ((n, 4): left, right, bottom, top) are updated."""
    n = radius.size
    for a in range(q.size):
        f[a] = fext[a]
    for i in range(n):
        tau[i] = 0.0
    top = q[2 * n] if free_top else height
    for c in range(npairs):
        i = pairs[c, 0]
        j = pairs[c, 1]
        dx, dy = kn.separation(q, i, j, periodic, width)
        s = radius[i] + radius[j]
        r2 = dx * dx + dy * dy
        if r2 >= s * s:
            xi[c] = 0.0
            continue
        r = np.sqrt(r2)
        d = s - r
        kij = pair_stiffness(key[i], key[j], k[i], k[j], rule)
        fn, _, kn_ = pair_law(law, kij, radius[i], radius[j], d)
        nx = dx / r
        ny = dy / r
        ft = 0.0
        if mu > 0.0:
            li = radius[i] - 0.5 * d
            lj = radius[j] - 0.5 * d
            slip = ((vh[2 * i] - vh[2 * j]) * -ny + (vh[2 * i + 1] - vh[2 * j + 1]) * nx
                    + radius[i] * wh[i] + radius[j] * wh[j]) * dt
            kt = _tangential_stiffness(law, mindlin, kt_ratio, kij, kn_, reduced_radius(radius[i], radius[j]), d)
            x_new, ft = coulomb_spring(xi[c], slip, kt, mu * fn)
            xi[c] = x_new
            tau[i] += li * ft
            tau[j] += lj * ft
        fx = -fn * nx - ft * ny
        fy = -fn * ny + ft * nx
        f[2 * i] += fx
        f[2 * i + 1] += fy
        f[2 * j] -= fx
        f[2 * j + 1] -= fy
    for i in range(n):
        if not active[i]:
            continue
        ri = radius[i]
        for w in range(kn.walls_of(periodic), 4):
            d = kn.wall_overlap(w, ri, q[2 * i], q[2 * i + 1], width, top)
            if d <= 0.0:
                xiw[i, w] = 0.0
                continue
            nx, ny = _wall_normal(w)
            fn, _, kn_ = wall_law(law, k[i], ri, d)
            ft = 0.0
            if mu_wall > 0.0:
                # the walls do not move along their own tangent (a free top moves only in y)
                slip = (vh[2 * i] * -ny + vh[2 * i + 1] * nx + ri * wh[i]) * dt
                kt = _tangential_stiffness(law, mindlin, kt_ratio, k[i], kn_, ri, d)
                x_new, ft = coulomb_spring(xiw[i, w], slip, kt, mu_wall * fn)
                xiw[i, w] = x_new
                tau[i] += ri * ft
            f[2 * i] += -fn * nx - ft * ny
            f[2 * i + 1] += -fn * ny + ft * nx
            if w == TOP and free_top:
                f[2 * n] += fn


@kernel
def residual(f, tau, radius, active, n_free):
    """The largest force component of the first ``n_free`` dofs, or torque / R."""
    res = 0.0
    for a in range(n_free):
        if abs(f[a]) > res:
            res = abs(f[a])
    for i in range(radius.size):
        if active[i] and abs(tau[i]) / radius[i] > res:
            res = abs(tau[i]) / radius[i]
    return res


@kernel
def _rebuild(q, radius, active, periodic, width, pairs, ref, npairs, xi):
    """A new candidate list, every listed spring carried to its pair; returns its count (more
    than the rows: rebuild with more room, springs untouched). Both lists are in (i, j) order."""
    n = radius.size
    old_pairs = pairs[:npairs].copy()
    old_xi = xi[:npairs].copy()
    m = kn.build_pairs(q, radius, active, periodic, width, pairs, ref)
    if m > pairs.shape[0]:
        pairs[:npairs] = old_pairs
        return m
    a = 0
    for c in range(m):
        key = pairs[c, 0] * n + pairs[c, 1]
        while a < npairs and old_pairs[a, 0] * n + old_pairs[a, 1] < key:
            a += 1
        if a < npairs and old_pairs[a, 0] * n + old_pairs[a, 1] == key:
            xi[c] = old_xi[a]
        else:
            xi[c] = 0.0
    return m


@kernel
def advance_kernel(q, v, a_old, w, alpha_old, mass, inertia, k, key, radius, active, pairs, counts, ref, xi, xiw,
                   law, rule, periodic, width, free_top, height, fext, mu, mu_wall, kt_ratio, mindlin, load_to,
                   ramp_steps, dt, drag, tol_abs, max_steps, f, tau, press_to, pressing):
    m = q.size
    n = radius.size
    half = 0.5 * dt
    vh = np.empty(m)
    wh = np.empty(n)
    load_from = -fext[m - 1] if free_top else 0.0
    press_from = fext[:2 * n].copy()
    res = np.inf
    steps = 0
    limit = ramp_steps + max_steps
    while steps < limit:
        steps += 1
        for a in range(m):
            vh[a] = v[a] + a_old[a] * half
            q[a] += vh[a] * dt
        for i in range(n):
            wh[i] = w[i] + alpha_old[i] * half
        ramping = steps <= ramp_steps
        if free_top:
            if ramping:
                fext[m - 1] = -(load_from + (load_to - load_from) * steps / ramp_steps)
            else:
                fext[m - 1] = -load_to
        if pressing:
            # a load case's presses rise with the top wall's load, over the same md steps
            for a in range(2 * n):
                if ramping:
                    fext[a] = press_from[a] + (press_to[a] - press_from[a]) * steps / ramp_steps
                else:
                    fext[a] = press_to[a]
        contact_forces(q, vh, wh, k, key, radius, active, pairs, counts[0], law, rule, periodic, width, free_top,
                       height, fext, mu, mu_wall, kt_ratio, mindlin, xi, xiw, dt, f, tau)
        res = residual(f, tau, radius, active, m)
        if not np.isfinite(res):
            return NON_FINITE, steps, res
        for a in range(m):
            acc = f[a] / mass[a] - drag * (v[a] + a_old[a] * half)
            v[a] += (a_old[a] + acc) * half
            a_old[a] = acc
        for i in range(n):
            acc = tau[i] / inertia[i] - drag * (w[i] + alpha_old[i] * half)
            w[i] += (alpha_old[i] + acc) * half
            alpha_old[i] = acc
        if not ramping and res < tol_abs:
            # at rest too: a packing can pass through force balance while it still moves, and
            # with friction where it stops is the state
            moving = 0.0
            for a in range(m):
                moving = max(moving, drag * mass[a] * abs(v[a]))
            for i in range(n):
                if active[i]:
                    moving = max(moving, drag * inertia[i] * abs(w[i]) / radius[i])
            if moving < tol_abs:
                return CONVERGED, steps, max(res, moving)
        if kn.list_stale(q, ref, radius, active, periodic, width):
            counts[0] = _rebuild(q, radius, active, periodic, width, pairs, ref, counts[0], xi)
            if counts[0] > pairs.shape[0]:
                return CAPACITY, steps, res
    return MAX_STEPS, steps, res


@dataclass(frozen=True, eq=False)
class ComposedFrictionalState:
    """What a frictional relaxation carries from stage to stage: positions (a free top's y
    last), velocities, spins, the last accelerations, the candidate list with its pairs'
    springs (``xi``) and every disk-wall spring (``xiw``, (n, 4): left, right, bottom, top),
    and the external forces (a free top's load last, negated)."""

    q: np.ndarray
    v: np.ndarray
    a_old: np.ndarray
    w: np.ndarray
    alpha_old: np.ndarray
    pairs: np.ndarray
    counts: np.ndarray
    ref: np.ndarray
    xi: np.ndarray
    xiw: np.ndarray
    fext: np.ndarray

    def copy(self) -> "ComposedFrictionalState":
        return ComposedFrictionalState(*(getattr(self, f).copy() for f in self.__dataclass_fields__))


@dataclass(frozen=True, eq=False)
class FrictionalStage(HasStatus):
    """One stage of a composed frictional relaxation (a load of the ramp, or the box's one)."""

    load: float                # the free top's load (0 in a fixed box)
    status: int
    residual: float            # largest force or torque / R, over the force scale
    md_steps: int
    floor: np.ndarray          # (b,) the bottom particles' normal forces on the floor: / F_i under a load, else
                               # in the law's units (composed static's simulate reports them so)
    sliding: int               # contacts at the Coulomb limit
    buckled: bool              # the relaxed state was a saddle and was nudged off it
    state: ComposedFrictionalState


@dataclass(frozen=True, eq=False)
class ComposedFrictionalRun:
    scene: ComposedScene
    friction: Friction
    k: np.ndarray
    force_unit: float          # what the floor forces are over: F_i of the last stage, or 1 in a box
    units: str                 # what the floor forces are in
    stages: tuple              # FrictionalStage

    @property
    def converged(self) -> bool:
        return all(s.converged for s in self.stages)


def check_friction(scene: ComposedScene, friction: Friction) -> None:
    """Refuse, in one line, a tangential law the scene's normal law cannot carry."""
    if friction.mindlin and scene.laws.normal != "hertz":
        raise UserError(f"scene.friction.tangential mindlin is Hertz's tangential law (its contact radius is "
                        f"Hertz's); the {scene.laws.normal} law takes tangential: linear_history")


def _mass(scene: ComposedScene) -> np.ndarray:
    """The paper scene's masses: 1 a disk dof, a free top wall as heavy as the box is wide."""
    m = np.ones(scene.n_dof)
    if scene.free_top:
        m[2 * scene.n] = scene.width
    return m


def _inertia(scene: ComposedScene) -> np.ndarray:
    return scene.radius ** 2 / 2.0


def start_state(scene: ComposedScene, k: np.ndarray, friction: Friction,
                load: float | None = None) -> ComposedFrictionalState:
    """At rest at the scene's start, every spring unstretched; a free top under ``load``."""
    n = scene.n
    q = scene.q0.copy()
    fext = scene.fext.copy()
    if scene.free_top:
        fext[-1] = -float(scene.load if load is None else load)
    pairs, count, ref = _pair_list(scene, q)
    state = ComposedFrictionalState(q, np.zeros_like(q), np.zeros_like(q), np.zeros(n), np.zeros(n), pairs,
                                    np.array([count], np.int64), ref, np.zeros(pairs.shape[0]), np.zeros((n, 4)), fext)
    f, tau = state_forces(scene, k, friction, state)
    state.a_old[:] = f / _mass(scene)
    state.alpha_old[:] = tau / _inertia(scene)
    return state


def _pair_list(scene, q, rows: int | None = None):
    # room for every candidate a disk can have within (1 + SKIN) of its diameter, twice over
    rows = rows or max(16 * scene.n, 64)
    while True:
        pairs = np.zeros((rows, 2), np.int64)
        ref = np.empty(q.size)
        count = kn.build_pairs(q, scene.radius, scene.active, scene.periodic, scene.width, pairs, ref)
        if count <= rows:
            return pairs, count, ref
        rows = 2 * count


def kernel_args(scene: ComposedScene):
    return (scene.law_code, scene.rule_code, scene.periodic, scene.width, scene.free_top,
            scene.height if scene.height is not None else 0.0)


def state_forces(scene: ComposedScene, k: np.ndarray, friction: Friction,
                 state: ComposedFrictionalState) -> tuple[np.ndarray, np.ndarray]:
    """(f, tau) of the state as it is, no spring stretched."""
    f = np.empty(state.q.size)
    tau = np.empty(scene.n)
    contact_forces(state.q, state.v, state.w, k, k, scene.radius, scene.active, state.pairs, int(state.counts[0]),
                   *kernel_args(scene), state.fext, friction.mu, friction.mu_wall, friction.kt_ratio, friction.mindlin,
                   state.xi.copy(), state.xiw.copy(), 0.0, f, tau)
    return f, tau


def advance(scene: ComposedScene, k: np.ndarray, friction: Friction, state: ComposedFrictionalState, load: float,
            ramp_steps: int, dt: float, tol_abs: float, max_steps: int, press=None) -> tuple[int, int, float]:
    """One stage in place: a free top's load raised linearly to ``load`` over ``ramp_steps`` md
    steps, then relaxed to ``tol_abs``. ``press`` ((n, 2), a load case's point loads at this
    stage): raised with it, from the state's. Returns (status, md steps, residual); CAPACITY where
    the candidate list outgrew its rows (a packing far denser than its start)."""
    f = np.empty(state.q.size)
    tau = np.empty(scene.n)
    pressing = press is not None
    press_to = np.ascontiguousarray(press, dtype=np.float64).reshape(-1) if pressing else np.zeros(2 * scene.n)
    status, steps, res = advance_kernel(
        state.q, state.v, state.a_old, state.w, state.alpha_old, _mass(scene), _inertia(scene), k, k, scene.radius,
        scene.active, state.pairs, state.counts, state.ref, state.xi, state.xiw, *kernel_args(scene), state.fext,
        friction.mu, friction.mu_wall, friction.kt_ratio, friction.mindlin, float(load), int(ramp_steps), float(dt),
        DRAG, float(tol_abs), int(max_steps), f, tau, press_to, pressing)
    return int(status), int(steps), float(res)


@kernel
def contact_report(q, k, key, radius, active, pairs, npairs, law, rule, periodic, width, free_top, height, mu,
                   mu_wall, kt_ratio, mindlin, xi, xiw, bi, bj, bn, bt):
    """Every touching contact of a state into (bi, bj, bn, bt): its bodies (a wall w as j = n + w),
    normal force and tangential force, by contact_forces's own laws; returns their count."""
    n = radius.size
    c_out = 0
    top = q[2 * n] if free_top else height
    for c in range(npairs):
        i = pairs[c, 0]
        j = pairs[c, 1]
        dx, dy = kn.separation(q, i, j, periodic, width)
        s = radius[i] + radius[j]
        r2 = dx * dx + dy * dy
        if r2 >= s * s:
            continue
        d = s - np.sqrt(r2)
        kij = pair_stiffness(key[i], key[j], k[i], k[j], rule)
        fn, _, kn_ = pair_law(law, kij, radius[i], radius[j], d)
        ft = 0.0
        if mu > 0.0:
            ft = -_tangential_stiffness(law, mindlin, kt_ratio, kij, kn_, reduced_radius(radius[i], radius[j]),
                                        d) * xi[c]
        bi[c_out], bj[c_out], bn[c_out], bt[c_out] = i, j, fn, ft
        c_out += 1
    for i in range(n):
        if not active[i]:
            continue
        for w in range(kn.walls_of(periodic), 4):
            d = kn.wall_overlap(w, radius[i], q[2 * i], q[2 * i + 1], width, top)
            if d <= 0.0:
                continue
            fn, _, kn_ = wall_law(law, k[i], radius[i], d)
            ft = 0.0
            if mu_wall > 0.0:
                ft = -_tangential_stiffness(law, mindlin, kt_ratio, k[i], kn_, radius[i], d) * xiw[i, w]
            bi[c_out], bj[c_out], bn[c_out], bt[c_out] = i, n + w, fn, ft
            c_out += 1
    return c_out


def frictional_contacts(scene: ComposedScene, k, friction: Friction, state: ComposedFrictionalState):
    """(i, j, F_n, F_t) arrays of every touching contact (a wall w as j = n + w)."""
    k = np.ascontiguousarray(k, dtype=np.float64)
    cap = int(state.counts[0]) + 4 * scene.n
    bi, bj = np.empty(cap, np.int64), np.empty(cap, np.int64)
    bn, bt = np.empty(cap), np.empty(cap)
    m = contact_report(state.q, k, k, scene.radius, scene.active, state.pairs, int(state.counts[0]), *kernel_args(scene),
                       friction.mu, friction.mu_wall, friction.kt_ratio, friction.mindlin, state.xi, state.xiw,
                       bi, bj, bn, bt)
    return bi[:m], bj[:m], bn[:m], bt[:m]


def sliding_contacts(scene: ComposedScene, k: np.ndarray, friction: Friction, state: ComposedFrictionalState) -> int:
    """Contacts at the Coulomb limit, |F_t| >= (1 - 1e-9) mu F_n (the slack takes a spring cut
    back to the cap at round-off)."""
    _, j, fn, ft = frictional_contacts(scene, k, friction, state)
    mu = np.where(j < scene.n, friction.mu, friction.mu_wall)
    return int(np.sum((mu > 0.0) & (np.abs(ft) >= (1.0 - 1e-9) * mu * fn)))


def contact_forces_of(scene: ComposedScene, k: np.ndarray, friction: Friction,
                      state: ComposedFrictionalState) -> dict:
    """{(i, j): (F_n, F_t)} of every touching contact, a wall w as j = n + w."""
    i, j, fn, ft = frictional_contacts(scene, k, friction, state)
    return {(int(a), int(b)): (float(f), float(t)) for a, b, f, t in zip(i, j, fn, ft)}


def floor_forces(scene: ComposedScene, k: np.ndarray, friction: Friction, state: ComposedFrictionalState,
                 scale: float) -> np.ndarray:
    """The bottom particles' normal forces on the floor, over ``scale``."""
    i, j, fn, _ = frictional_contacts(scene, k, friction, state)
    out = np.zeros(scene.n)
    on = j == scene.n + BOTTOM
    np.add.at(out, i[on], fn[on])
    return out[scene.bottom] / scale


# ---- saddles -----------------------------------------------------------------------------------

def _mirror_of(scene: ComposedScene) -> np.ndarray | None:
    """Each disk's mirror image in x about the packing's middle, or None where the start has
    no such symmetry (its states then cannot keep one to the bit)."""
    x, y = scene.positions[0::2], scene.positions[1::2]
    axis = x[scene.active].min() + x[scene.active].max()
    out = np.empty(scene.n, dtype=np.int64)
    for i in range(scene.n):
        gap = np.abs(x - (axis - x[i])) + np.abs(y - y[i])
        j = int(np.argmin(gap))
        if gap[j] > 1e-12 or scene.radius[j] != scene.radius[i] or scene.active[j] != scene.active[i]:
            return None
        out[i] = j
    return out


def _mirror_symmetric(scene, k, state, mirror) -> bool:
    if mirror is None or scene.periodic or not np.array_equal(k, k[mirror]):
        return False
    x, y = state.q[0:2 * scene.n:2], state.q[1:2 * scene.n:2]
    axis = x[scene.active].min() + x[scene.active].max()
    a = scene.active
    return bool(np.all(np.abs(x[mirror][a] - (axis - x[a])) < 1e-12) and np.all(np.abs(y[mirror][a] - y[a]) < 1e-12))


@functools.lru_cache(maxsize=16)
def _noise(size: int) -> np.ndarray:
    # every probe gets the same seeded nudge, so that a state's verdict is a function of the state
    noise = np.random.default_rng(1).standard_normal(size)
    noise.flags.writeable = False
    return noise


def _nudge(scene, state: ComposedFrictionalState, normal: np.ndarray) -> None:
    """Move the disks by 1e-6 ``normal`` (vacancies and a free top stay) and put them at rest."""
    noise = 1e-6 * np.array(normal, dtype=float)
    noise[2 * scene.n:] = 0.0
    noise[:2 * scene.n].reshape(-1, 2)[~scene.active] = 0.0
    state.q[:] += noise
    for a in (state.v, state.w, state.a_old, state.alpha_old):
        a[:] = 0.0


def _on_a_saddle(scene, k, friction, state, load, dt, tol_abs, max_steps, mirror) -> bool:
    """Frictionless: the composed solver's Hessian test. With friction: md keeps a mirror
    symmetry to the bit and can sit on a saddle of it, so a symmetric state is nudged on a copy
    and relaxed; it was a saddle if the copy settles SADDLE_MOVE away (granforce.dem.friction.ramp
    probes the paper scene's states the same way)."""
    if friction.mu == 0.0 and friction.mu_wall == 0.0:
        from granforce.dem.composed.static import stability, free_dofs, pair_list

        pairs, n_pairs, _ = pair_list(scene, state.q, np.empty((max(8 * scene.n, 16), 2), dtype=np.int64))
        return bool(stability(scene, state.q, k, k, pairs, n_pairs, free_dofs(scene))[0])
    if not _mirror_symmetric(scene, k, state, mirror):
        return False
    probe = state.copy()
    _nudge(scene, probe, _noise(probe.q.size))
    status, _, _ = advance(scene, k, friction, probe, load, 0, dt, tol_abs, max_steps)
    return status == CONVERGED and float(np.abs(probe.q - state.q).max()) > SADDLE_MOVE


# ---- the protocol ------------------------------------------------------------------------------

def settle(scene: ComposedScene, k, friction: Friction, state: ComposedFrictionalState, load: float, ramp_steps: int,
           dt: float, tol_abs: float, max_steps: int, rng: np.random.Generator, mirror=None,
           press=None) -> tuple[int, int, float, bool]:
    """One stage in place (``advance``), then off a saddle: a converged state that is one is
    nudged (``rng``'s noise) and relaxed again, and SADDLE where it is one still. ``mirror``:
    the scene's mirror permutation (_mirror_of), where a symmetric state is tested by it.
    Returns (status, md steps, residual, nudged)."""
    status, used, res = advance(scene, k, friction, state, load, ramp_steps, dt, tol_abs, max_steps, press)
    buckled = False
    if status == CONVERGED and _on_a_saddle(scene, k, friction, state, load, dt, tol_abs, max_steps, mirror):
        buckled = True
        _nudge(scene, state, rng.standard_normal(state.q.size))
        status, more, res = advance(scene, k, friction, state, load, 0, dt, tol_abs, max_steps)
        used += more
        if status == CONVERGED and _on_a_saddle(scene, k, friction, state, load, dt, tol_abs, max_steps, mirror):
            status = SADDLE
    return status, used, res, buckled


def mirror_of(scene: ComposedScene) -> np.ndarray | None:
    """The scene's mirror permutation of its dofs (None where it has none): what settle tests a
    symmetric state by."""
    return _mirror_of(scene)


def relax(scene: ComposedScene, k, friction: Friction, loads=None, ramp_steps: int = RAMP_STEPS, tol: float = TOL,
          max_steps: int = MAX_MD_STEPS, progress=None, points=None) -> ComposedFrictionalRun:
    """The frictional state of per-particle stiffness ``k`` on ``scene`` (module doc): under a
    free top, the Instron ramp over ``loads`` (default the scene's load alone); in a fixed box,
    one relaxation. A stage that does not converge ends the run (the path is broken there).

    ``points``: (stages, n, 2) each stage's point loads (a load case's path,
    granforce.dem.friction.ramp.case_path), raised with the top wall's load over each stage's
    ramp, each stage's F_i its own; None: the scene's point loads at every stage."""
    from granforce.dem.compile_note import note_kernels

    check_friction(scene, friction)
    note_kernels("the composed frictional md kernels", "about 20 s", (advance_kernel,))
    k = np.ascontiguousarray(k, dtype=np.float64)
    if k.shape != (scene.n,):
        raise ValueError(f"{k.size} stiffnesses for {scene.n} particles")
    if scene.free_top:
        loads = np.array([scene.load] if loads is None else loads, dtype=float).reshape(-1)
    elif loads is not None:
        raise UserError("a fixed box has no load to ramp: its one stage relaxes the box as it is closed")
    else:
        loads = np.array([0.0])
    if points is not None:
        if not scene.free_top:
            raise UserError("a fixed box relaxes once, as it is closed: its load cases have no ramp to press along")
        points = np.asarray(points, dtype=float).reshape(loads.size, scene.n, 2)
    dt = md_step(scene, k)
    mirror = _mirror_of(scene)
    rng = np.random.default_rng(0)   # the nudges off a saddle, seeded: the same run every time
    state = start_state(scene if points is None else replace(scene, points=points[0]), k, friction, loads[0])
    stages = []
    for s, load in enumerate(loads):
        press = None if points is None else points[s]
        stage_scene = with_load(scene if press is None else replace(scene, points=press), load)
        scale = force_scale(stage_scene, k)
        tol_abs = tol * scale
        status, used, res, buckled = settle(scene, k, friction, state, load, 0 if s == 0 else ramp_steps, dt,
                                            tol_abs, max_steps, rng, mirror, press)
        unit = stage_scene.f_in or 1.0
        stages.append(FrictionalStage(float(load), int(status), res / scale, int(used),
                                      floor_forces(scene, k, friction, state, unit),
                                      sliding_contacts(scene, k, friction, state), buckled, state.copy()))
        if progress is not None:
            progress(s + 1, loads.size)
        if status != CONVERGED:
            break
    at = len(stages) - 1
    last = with_load(scene if points is None else replace(scene, points=points[at]), loads[at]).f_in or 1.0
    return ComposedFrictionalRun(scene, friction, k, last, units(scene), tuple(stages))


def with_load(scene: ComposedScene, load: float) -> ComposedScene:
    return replace(scene, load=float(load)) if scene.free_top else scene


def md_step(scene: ComposedScene, k) -> float:
    """md's step: the paper's (pi / sqrt(k_max) / 10, a tenth of a stiff contact's half period at
    unit mass), k_max the stiffest disk's; under the harmonic law a contact's stiffness is k / D^2,
    so the smallest diameter's."""
    k_max = float(np.max(np.asarray(k, dtype=float)[scene.active]))
    if scene.laws.normal == "harmonic":
        k_max /= float(np.min(2.0 * scene.radius[scene.active])) ** 2
    return md_timestep(k_max)


def units(scene: ComposedScene) -> str:
    """What the floor forces are in: F_i under a load, else the law's force unit."""
    from granforce.dem.composed.batch import force_unit_name

    return force_unit_name(scene)

