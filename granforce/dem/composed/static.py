"""The static state of a composed scene, held to the paper scene's bar: FIRE from the start
(the static-gate authors' FIRE and parameters) to a hand-over residual, Newton on the energy
to a tight one, and a stability test on the Hessian (docs/solver.md, "Composed scenes").

Two kinds of zero mode are not saddles and are told apart from them:

* a rattler, a disk with no contact, has zero rows in the Hessian; it is left out of Newton
  and of the test, and reported (``rattlers``);
* a periodic x makes a uniform x translation a zero mode; it is pinned (the x of the first
  free disk held) and Newton's steps are re-centred so that the mean x stays where FIRE, whose
  net x force is zero, keeps it.

Where the Hessian is not positive definite, its eigenvalues tell a saddle (one below -ZERO_EIGEN
of the largest diagonal term) from zero modes (within it; a disk free to slide along a wall,
say), which ``zero_modes`` counts: the state is an equilibrium, neutrally stable there.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.dem import status as st
from granforce.dem.composed import kernels as kn
from granforce.dem.composed.scene import ComposedScene

TOL = 1e-12          # converged: max |F| below TOL x the force scale
HANDOVER = 1e-6      # FIRE hands over to Newton below this x the force scale
MAX_FIRE = 1_000_000  # the authors' cap
MAX_NEWTON = 60
ZERO_EIGEN = 1e-10   # an eigenvalue within this x the largest diagonal term is a zero mode
_FIRE_OUTCOME = {0: st.CONVERGED, 1: st.MAX_STEPS, 2: st.NON_FINITE, 3: st.CAPACITY, 5: st.STALLED}
_NEWTON_OUTCOME = {0: st.CONVERGED, 1: st.MAX_STEPS, 4: st.SADDLE, 5: st.STALLED}


@dataclass(frozen=True, eq=False)
class ComposedState(st.HasStatus):
    q: np.ndarray            # (n_dof,) the final state
    status: int              # granforce.dem.status code
    residual: float          # max |F| at q over the free dofs, in the scene's force units
    force_scale: float       # what TOL and HANDOVER are relative to (F_i, or max k D in a box)
    rattlers: np.ndarray     # (n,) bool: a disk without contacts
    zero_modes: int          # Hessian eigenvalues at round-off, rattlers and a periodic shift excluded
    fire_steps: int
    newton_steps: int
    energy: float
    contact_i: np.ndarray    # (c,) the contacts: bodies (a wall as -1 - w) and normal force
    contact_j: np.ndarray
    contact_force: np.ndarray
    overlap_max: float       # the largest disk-disk or disk-wall overlap, units of D


    def wall_forces(self, wall: int) -> np.ndarray:
        """(n,) each disk's force on wall ``wall`` (granforce.dem.geometry.boundary's code)."""
        out = np.zeros(self.rattlers.size)
        on = self.contact_j == -1 - wall
        np.add.at(out, self.contact_i[on], self.contact_force[on])
        return out


def force_scale(scene: ComposedScene, k: np.ndarray) -> float:
    """F_i where the scene has an input force; in a fixed box without one, max k times the mean
    diameter (a contact's force at a full diameter's overlap under the linear law)."""
    f_in = scene.f_in
    return f_in if f_in is not None else float(np.max(k) * 2.0 * np.mean(scene.radius[scene.active]))


def _args(scene: ComposedScene, k, key, pairs, n_pairs):
    return (k, key, scene.radius, scene.active, pairs, n_pairs, scene.law_code, scene.rule_code, scene.periodic,
            scene.width, scene.free_top, scene.height if scene.height is not None else 0.0)


def free_dofs(scene: ComposedScene) -> np.ndarray:
    dofs = np.zeros(scene.n_dof, dtype=np.bool_)
    dofs[0:2 * scene.n:2] = scene.active
    dofs[1:2 * scene.n:2] = scene.active
    if scene.free_top:
        dofs[2 * scene.n] = True
    return dofs


def pair_list(scene, q, pairs):
    ref = np.empty(q.size)
    while True:
        count = kn.build_pairs(q, scene.radius, scene.active, scene.periodic, scene.width, pairs, ref)
        if count <= pairs.shape[0]:
            return pairs, count, ref
        pairs = np.empty((2 * count, 2), dtype=np.int64)


def system(scene, q, k, key, pairs, n_pairs, dofs):
    """The Newton system's dofs (free, no rattler, a periodic shift pinned), the forces and H."""
    m = q.size
    f = np.empty(m)
    kn.forces(q, f, *_args(scene, k, key, pairs, n_pairs), scene.fext)
    H = np.empty((m, m))
    kn.hessian(q, H, *_args(scene, k, key, pairs, n_pairs))
    use = np.empty(m, dtype=np.bool_)
    solve = np.empty(m, dtype=np.bool_)
    kn.newton_dofs(H, dofs, scene.n, scene.periodic, use, solve)
    rattler = scene.active & ~use[0:2 * scene.n:2]
    return f, H, use, solve, rattler


def _fire(scene, q, k, key, pairs, dofs, stop, max_steps):
    """FIRE on q in place, its list grown where it overflows. Returns (steps, pairs, n_pairs,
    ref, status)."""
    ref = np.empty(q.size)
    dt_md = 0.01 / np.sqrt(np.max(k))   # the authors' step: a tenth of a percent of the stiffest period
    steps = 0
    while True:
        done, n_pairs, outcome = kn.fire(q, k, key, scene.radius, scene.active, pairs, ref, scene.law_code,
                                         scene.rule_code, scene.periodic, scene.width, scene.free_top,
                                         scene.height if scene.height is not None else 0.0, scene.fext, dofs,
                                         stop, max_steps - steps, dt_md)
        steps += done
        if outcome != 3:
            return steps, pairs, n_pairs, ref, _FIRE_OUTCOME[outcome]
        pairs = np.empty((2 * n_pairs, 2), dtype=np.int64)


def _newton(scene, q, k, key, pairs, n_pairs, ref, dofs, tol_abs, max_newton):
    """Newton (compiled) on q in place, its list grown where it overflows. Returns (q, pairs,
    n_pairs, status, iterations); an indefinite Hessian is SADDLE (the caller goes on by FIRE)."""
    while True:
        it, n_pairs, outcome, _ = kn.newton(q, k, key, scene.radius, scene.active, pairs, ref, n_pairs,
                                            scene.law_code, scene.rule_code, scene.periodic, scene.width,
                                            scene.free_top, scene.height if scene.height is not None else 0.0,
                                            scene.fext, dofs, tol_abs, max_newton)
        if outcome != 3:
            return q, pairs, n_pairs, _NEWTON_OUTCOME[outcome], it
        pairs, n_pairs, ref = pair_list(scene, q, np.empty((2 * n_pairs, 2), dtype=np.int64))


def stability(scene, q, k, key, pairs, n_pairs, dofs):
    """(saddle, zero modes, rattlers) of a converged state: a Cholesky first, and only where it
    fails the eigenvalues, to tell a saddle from a zero mode."""
    _, H, _, solve, rattler = system(scene, q, k, key, pairs, n_pairs, dofs)
    idx = np.flatnonzero(solve)
    if idx.size == 0:
        return False, 0, rattler
    m = idx.size
    if kn.cholesky_solve(H, idx, m, np.zeros(q.size), np.empty((m, m)), np.empty(m)):
        return False, 0, rattler
    sub = H[np.ix_(idx, idx)]
    eig = np.linalg.eigvalsh(sub)
    floor = ZERO_EIGEN * float(np.max(np.abs(np.diag(sub))))
    return bool(eig[0] < -floor), int(np.sum(np.abs(eig) <= floor)), rattler


def static_state(scene: ComposedScene, k: np.ndarray, *, key: np.ndarray | None = None, tol: float = TOL,
                 handover: float = HANDOVER, max_fire: int = MAX_FIRE, max_newton: int = MAX_NEWTON,
                 start: np.ndarray | None = None) -> ComposedState:
    """The static state of one design (per-particle stiffness ``k``, units of k_soft) from the
    scene's start (by FIRE, then Newton), or from ``start`` (by Newton first, FIRE where Newton
    does not reach a minimum). ``key`` is what the ``equal_same`` rule compares (the
    vibration scene's integer tenths); by default k itself."""
    from granforce.dem.compile_note import note_kernels

    note_kernels("the composed scene's kernels", "about 15 s", (kn.fire, kn.newton))
    k = np.ascontiguousarray(k, dtype=np.float64)
    if k.shape != (scene.n,):
        raise ValueError(f"{k.size} stiffnesses for {scene.n} particles")
    key = k if key is None else np.ascontiguousarray(key, dtype=np.float64)
    q = (scene.q0 if start is None else np.array(start, dtype=np.float64)).copy()
    dofs = free_dofs(scene)
    scale = force_scale(scene, k)
    pairs = np.empty((max(8 * scene.n, 16), 2), dtype=np.int64)
    if start is not None:
        # a start that is an equilibrium of nearby stiffnesses (a step of a switch in place): Newton
        # from it follows the state the step leads to, with none of FIRE's inertia; where it does
        # not reach a minimum, FIRE relaxes from the start as from any other
        state = _newton_only(scene, q.copy(), k, key, pairs, dofs, scale, tol, max_newton)
        if state is not None:
            return state
    fire_steps, pairs, n_pairs, ref, status = _fire(scene, q, k, key, pairs, dofs, handover * scale, max_fire)
    newton_steps = 0
    if status in (st.CONVERGED, st.STALLED):
        q, pairs, n_pairs, status, newton_steps = _newton(scene, q, k, key, pairs, n_pairs, ref, dofs, tol * scale,
                                                          max_newton)
        if status != st.CONVERGED:
            # Newton left the basin or met an indefinite Hessian: FIRE goes on to the tolerance
            more, pairs, n_pairs, ref, status = _fire(scene, q, k, key, pairs, dofs, tol * scale, max_fire)
            fire_steps += more
            if status in (st.CONVERGED, st.MAX_STEPS, st.STALLED):
                q, pairs, n_pairs, status, more_newton = _newton(scene, q, k, key, pairs, n_pairs, ref, dofs,
                                                                 tol * scale, max_newton)
                newton_steps += more_newton
    pairs, n_pairs, ref = pair_list(scene, q, pairs)
    zero_modes = 0
    rattler = np.zeros(scene.n, dtype=np.bool_)
    if status == st.CONVERGED:
        saddle, zero_modes, rattler = stability(scene, q, k, key, pairs, n_pairs, dofs)
        if saddle:
            status = st.SADDLE
    return _state(scene, q, k, key, pairs, n_pairs, dofs, status, scale, rattler, zero_modes, fire_steps,
                  newton_steps)


def _newton_only(scene, q, k, key, pairs, dofs, scale, tol, max_newton):
    """The state Newton reaches from q, where it is a converged minimum; else None."""
    pairs, n_pairs, ref = pair_list(scene, q, pairs)
    q, pairs, n_pairs, status, steps = _newton(scene, q, k, key, pairs, n_pairs, ref, dofs, tol * scale, max_newton)
    if status != st.CONVERGED:
        return None
    pairs, n_pairs, ref = pair_list(scene, q, pairs)
    saddle, zero_modes, rattler = stability(scene, q, k, key, pairs, n_pairs, dofs)
    if saddle:
        return None
    return _state(scene, q, k, key, pairs, n_pairs, dofs, status, scale, rattler, zero_modes, 0, steps)


def _state(scene, q, k, key, pairs, n_pairs, dofs, status, scale, rattler, zero_modes, fire_steps, newton_steps):
    f = np.empty(q.size)
    energy = kn.forces(q, f, *_args(scene, k, key, pairs, n_pairs), scene.fext)
    cap = n_pairs + 4 * scene.n
    bi = np.empty(cap, dtype=np.int64)
    bj = np.empty(cap, dtype=np.int64)
    bf = np.empty(cap)
    bd = np.empty(cap)
    c = kn.contact_list(q, *_args(scene, k, key, pairs, n_pairs), bi, bj, bf, bd)
    overlap = float(bd[:c].max(initial=0.0) / (2.0 * np.mean(scene.radius[scene.active])))
    return ComposedState(q, int(status), float(np.max(np.abs(f[dofs]), initial=0.0)), scale, rattler, zero_modes,
                         int(fire_steps), int(newton_steps), float(energy), bi[:c].copy(), bj[:c].copy(),
                         bf[:c].copy(), overlap)
