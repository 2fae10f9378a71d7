"""Damped dynamics with friction and disk rotation: the reference for every frictional state.

The same integrator as granforce.dem.relax.md (velocity Verlet with the drag corrected implicitly
at each half step, drag B = DRAG), applied to the spins too: I = m R^2 / 2 and the same B on
omega as on v. The springs grow with the slip of the contact points over each step, taken
at the half-step velocities, which are exactly (q(t+dt) - q(t)) / dt (LAMMPS's velocity
Verlet does the same). A contact that opens forgets its spring.

Lever arms follow LAMMPS's ``pair_style granular`` (granular_model.cpp): a disk-disk contact's
torque acts at R - d/2 from each centre and its slip is taken at the full radii; a disk-wall
contact uses R for both. The pair's two lever arms differ by d/2, so a stuck contact that turns
can trade a little energy with its spring (a few 1e-3 of the spring's own energy at the overlaps
of the paper's loads); matching the field's reference was worth more than the
energy-consistent choice, which moved the states by up to 0.01 F_i against LAMMPS.

One call, :func:`advance`, runs a stage of a protocol: the top-wall load raised linearly over
``ramp_steps`` steps from the state's present load to the stage's, then relaxation until every
force and torque/R is below the tolerance (or ``max_steps``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.dem.geometry.boundary import TOP, disk_wall_overlap, pair_separation
from granforce.dem.geometry.contacts import SKIN, build_pairs, list_still_valid
from granforce.dem.laws.friction import Friction
from granforce.dem.jit import kernel
from granforce.dem.laws.normal import hertz_force, hertz_wall_constant, reduced_radius, series
from granforce.dem.laws.tangential import coulomb_spring, tangential_stiffness
from granforce.dem.relax.md import DRAG
from granforce.dem.status import CAPACITY, CONVERGED, MAX_STEPS, NON_FINITE


@kernel
def contact_forces(q, vh, wh, k, radius, active, pairs, npairs, width, fext, mu, mu_wall, kt_ratio, mindlin, xi,
                   xiw, dt, f, tau):
    """Net force on every dof (f) and torque on every disk (tau); each spring first stretched
    by its contact's slip over ``dt`` at velocities vh, spins wh (dt = 0: the forces of the
    present springs). Returns nothing; xi (per listed pair) and xiw (n, 4) are updated."""
    n = radius.size
    for a in range(q.size):
        f[a] = fext[a]
    for i in range(n):
        tau[i] = 0.0
    for c in range(npairs):
        i = pairs[c, 0]
        j = pairs[c, 1]
        dx, dy, r2, s = pair_separation(q, radius, i, j)
        if r2 >= s * s:
            xi[c] = 0.0
            continue
        r = np.sqrt(r2)
        d = s - r
        k_eff = series(k[i], k[j])
        r_eff = reduced_radius(radius[i], radius[j])
        fn = hertz_force(k_eff * np.sqrt(r_eff), d)
        nx = dx / r
        ny = dy / r
        ft = 0.0
        if mu > 0.0:
            li = radius[i] - 0.5 * d
            lj = radius[j] - 0.5 * d
            slip = ((vh[2 * i] - vh[2 * j]) * -ny + (vh[2 * i + 1] - vh[2 * j + 1]) * nx
                    + radius[i] * wh[i] + radius[j] * wh[j]) * dt
            kt = tangential_stiffness(kt_ratio, k_eff, r_eff, d, mindlin)
            x_new, ft = coulomb_spring(xi[c], slip, kt, mu * fn)
            xi[c] = x_new
            tau[i] += li * ft
            tau[j] += lj * ft
        # on i: -fn n + ft t, t = (-ny, nx); on j the opposite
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
        for w in range(4):
            # t = z x n, n from the disk to the wall
            d, nx, ny = disk_wall_overlap(q, radius, i, w, width)
            if d <= 0.0:
                xiw[i, w] = 0.0
                continue
            fn = hertz_force(hertz_wall_constant(k[i], ri), d)
            ft = 0.0
            if mu_wall > 0.0:
                # the walls do not move along their own tangent (the top wall moves only in y)
                slip = (vh[2 * i] * -ny + vh[2 * i + 1] * nx + ri * wh[i]) * dt
                kt = tangential_stiffness(kt_ratio, k[i], ri, d, mindlin)
                x_new, ft = coulomb_spring(xiw[i, w], slip, kt, mu_wall * fn)
                xiw[i, w] = x_new
                tau[i] += ri * ft
            f[2 * i] += -fn * nx - ft * ny
            f[2 * i + 1] += -fn * ny + ft * nx
            if w == TOP:
                f[2 * n] += fn


@kernel
def contact_list(q, k, radius, active, pairs, npairs, width, xi, xiw, mu, mu_wall, kt_ratio, mindlin, i_out, j_out,
                 fn_out, ft_out):
    """Every closed contact's disks (a wall w of disk i as j = n + w), normal force and tangential
    spring force (0 without friction there), into the ``*_out`` arrays (npairs + 4 n long);
    returns how many."""
    n = radius.size
    count = 0
    for c in range(npairs):
        i = pairs[c, 0]
        j = pairs[c, 1]
        dx, dy, r2, s = pair_separation(q, radius, i, j)
        if r2 >= s * s:
            continue
        d = s - np.sqrt(r2)
        k_eff = series(k[i], k[j])
        r_eff = reduced_radius(radius[i], radius[j])
        fn = hertz_force(k_eff * np.sqrt(r_eff), d)
        ft = 0.0
        if mu > 0.0:
            kt = tangential_stiffness(kt_ratio, k_eff, r_eff, d, mindlin)
            ft = coulomb_spring(xi[c], 0.0, kt, mu * fn)[1]
        i_out[count], j_out[count], fn_out[count], ft_out[count] = min(i, j), max(i, j), fn, ft
        count += 1
    for i in range(n):
        if not active[i]:
            continue
        for w in range(4):
            d, nx, ny = disk_wall_overlap(q, radius, i, w, width)
            if d <= 0.0:
                continue
            fn = hertz_force(hertz_wall_constant(k[i], radius[i]), d)
            ft = 0.0
            if mu_wall > 0.0:
                kt = tangential_stiffness(kt_ratio, k[i], radius[i], d, mindlin)
                ft = coulomb_spring(xiw[i, w], 0.0, kt, mu_wall * fn)[1]
            i_out[count], j_out[count], fn_out[count], ft_out[count] = i, n + w, fn, ft
            count += 1
    return count


@kernel
def sliding_contacts(q, k, radius, active, pairs, npairs, width, xi, xiw, mu, mu_wall, kt_ratio, mindlin):
    """The contacts at the Coulomb limit, |F_t| >= (1 - 1e-9) mu F_n: the slack takes the
    round-off of a spring that sliding cut back to exactly the cap."""
    n = radius.size
    size = npairs + 4 * n
    i_out, j_out = np.empty(size, np.int64), np.empty(size, np.int64)
    fn, ft = np.empty(size), np.empty(size)
    closed = contact_list(q, k, radius, active, pairs, npairs, width, xi, xiw, mu, mu_wall, kt_ratio, mindlin, i_out,
                          j_out, fn, ft)
    count = 0
    for c in range(closed):
        cap = (mu if j_out[c] < n else mu_wall) * fn[c]
        # ft is the spring's force capped at mu F_n: at the cap exactly where |k_t xi| reaches it
        if cap > 0.0 and abs(ft[c]) >= (1.0 - 1e-9) * cap:
            count += 1
    return count


@kernel
def residual(f, tau, radius, active):
    """The largest force component, the top wall's included, or torque / R."""
    res = 0.0
    for a in range(f.size):
        if abs(f[a]) > res:
            res = abs(f[a])
    for i in range(radius.size):
        if active[i] and abs(tau[i]) / radius[i] > res:
            res = abs(tau[i]) / radius[i]
    return res


@kernel
def _rebuild(q, radius, active, skin, pairs, ref, npairs, xi):
    """A new candidate list with every listed spring carried to its pair; returns its count,
    or -1 when the capacity is too small. Both lists are in (i, j) order, so one merge pass."""
    n = radius.size
    old_pairs = pairs[:npairs].copy()
    old_xi = xi[:npairs].copy()
    m = build_pairs(q, radius, active, skin, pairs, ref)
    if m < 0:
        return -1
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
def advance_kernel(q, v, a_old, w, alpha_old, mass, inertia, k, radius, active, pairs, counts, ref, xi, xiw, width, fext,
             mu, mu_wall, kt_ratio, mindlin, load_to, ramp_steps, dt, drag, tol_abs, max_steps, f, tau):
    m = q.size
    n = radius.size
    half = 0.5 * dt
    sq_half = 0.5 * dt * dt
    rsc = 1.0 + drag * half
    vh = np.empty(m)
    wh = np.empty(n)
    load_from = -fext[m - 1]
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
        if ramping:
            fext[m - 1] = -(load_from + (load_to - load_from) * steps / ramp_steps)
        else:
            fext[m - 1] = -load_to
        contact_forces(q, vh, wh, k, radius, active, pairs, counts[0], width, fext, mu, mu_wall, kt_ratio, mindlin,
                       xi, xiw, dt, f, tau)
        res = residual(f, tau, radius, active)
        if not np.isfinite(res):
            return NON_FINITE, steps, res
        if not ramping and res < tol_abs:
            return CONVERGED, steps, res
        for a in range(m):
            acc = (f[a] / mass[a] - drag * (v[a] + a_old[a] * half)) / rsc
            v[a] += (a_old[a] + acc) * half
            a_old[a] = acc
        for i in range(n):
            acc = (tau[i] / inertia[i] - drag * (w[i] + alpha_old[i] * half)) / rsc
            w[i] += (alpha_old[i] + acc) * half
            alpha_old[i] = acc
        if not list_still_valid(q, ref, radius, SKIN):
            counts[0] = _rebuild(q, radius, active, SKIN, pairs, ref, counts[0], xi)
            if counts[0] < 0:
                return CAPACITY, steps, res
    return MAX_STEPS, steps, res


@dataclass(frozen=True, eq=False)
class FrictionalState:
    """Everything a frictional relaxation carries from one stage to the next: positions and
    velocities (interleaved like Scene.q0), spins, the last accelerations, the candidate list
    and the springs of its pairs (``xi``) and of every disk-wall contact (``xiw``, (n, 4):
    left, right, bottom, top), and the present top-wall load (``fext``'s last entry)."""

    q: np.ndarray
    v: np.ndarray
    a_old: np.ndarray
    w: np.ndarray
    alpha_old: np.ndarray
    pairs: np.ndarray
    counts: np.ndarray    # (1,) the candidate list's length
    ref: np.ndarray
    xi: np.ndarray
    xiw: np.ndarray
    fext: np.ndarray

    @property
    def load(self) -> float:
        return float(-self.fext[-1])


def inertia(scene) -> np.ndarray:
    """I = m R^2 / 2 of every disk."""
    return scene.mass[0:2 * scene.n:2] * scene.radius ** 2 / 2.0


def start_state(scene, k: np.ndarray, friction: Friction, load: float) -> FrictionalState:
    """At rest in the touching lattice, every spring unstretched, ``load`` on the top wall."""
    n = scene.n
    q = scene.q0.copy()
    fext = scene.fext.copy()
    fext[-1] = -float(load)
    pairs = np.zeros((n * (n - 1) // 2 if n < 64 else 16 * n, 2), np.int64)
    ref = np.empty_like(q)
    count = build_pairs(q, scene.radius, scene.active, SKIN, pairs, ref)
    state = FrictionalState(q, np.zeros_like(q), np.zeros_like(q), np.zeros(n), np.zeros(n), pairs,
                            np.array([count], np.int64), ref, np.zeros(pairs.shape[0]), np.zeros((n, 4)), fext)
    f = np.empty_like(q)
    tau = np.empty(n)
    contact_forces(q, state.v, state.w, k, scene.radius, scene.active, pairs, count, scene.width, fext, friction.mu,
                   friction.mu_wall, friction.kt_ratio, friction.mindlin, state.xi, state.xiw, 0.0, f, tau)
    state.a_old[:] = f / scene.mass
    state.alpha_old[:] = tau / inertia(scene)
    return state


def advance(scene, k: np.ndarray, friction: Friction, state: FrictionalState, load: float, ramp_steps: int,
            dt: float, tol_abs: float, max_steps: int, drag: float = DRAG,
            inertia_: np.ndarray | None = None) -> tuple[int, int, float]:
    """One stage in place: the load raised linearly to ``load`` over ``ramp_steps`` md steps,
    then relaxed to ``tol_abs``. Returns (status, steps, residual). ``inertia_``: the disks'
    moments of inertia (``inertia(scene)``), where the caller has them."""
    f = np.empty_like(state.q)
    tau = np.empty(scene.n)
    if inertia_ is None:
        inertia_ = inertia(scene)
    status, steps, res = advance_kernel(state.q, state.v, state.a_old, state.w, state.alpha_old, scene.mass, inertia_,
                                  k, scene.radius, scene.active, state.pairs, state.counts, state.ref, state.xi,
                                  state.xiw, scene.width, state.fext, friction.mu, friction.mu_wall, friction.kt_ratio,
                                  friction.mindlin, float(load), int(ramp_steps), float(dt), float(drag),
                                  float(tol_abs), int(max_steps), f, tau)
    return int(status), int(steps), float(res)


def state_forces(scene, k: np.ndarray, friction: Friction, state: FrictionalState) -> tuple[np.ndarray, np.ndarray]:
    """(f, tau) of the state as it is (no spring stretched)."""
    f = np.empty_like(state.q)
    tau = np.empty(scene.n)
    xi = state.xi.copy()
    xiw = state.xiw.copy()
    contact_forces(state.q, state.v, state.w, k, scene.radius, scene.active, state.pairs, state.counts[0], scene.width,
                   state.fext, friction.mu, friction.mu_wall, friction.kt_ratio, friction.mindlin, xi, xiw, 0.0, f, tau)
    return f, tau
