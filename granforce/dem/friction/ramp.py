"""The experiment's protocol with friction: the load switched on, then raised in steps.

``frictional_ramp`` runs the Instron protocol of the friction issue: the first load switched
on at t = 0 on the touching lattice at rest (the paper's protocol), then each later load
reached from the state before by raising the top-wall load linearly over ``ramp_steps`` md
steps and relaxing until every force and torque / R is below ``tol`` F_i. The springs of the
contacts are carried from step to step: a frictional state depends on its path, so each step
is a state of the whole history, not a solve of its own.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from granforce.dem.laws.friction import Friction
from granforce.dem.compile_note import note_kernels
from granforce.dem.core import require
from granforce.dem.friction.md import advance, advance_kernel, inertia, sliding_contacts, start_state
from granforce.dem.relax.md import md_timestep
from granforce.dem.relax.protocol import roundoff_floor
from granforce.dem.geometry.rearranged import rearranged
from granforce.dem.scene import Scene
from granforce.dem.status import CONVERGED, REASONS

RAMP_STEPS = 1000
RAMP_TOL = 1e-8
RAMP_MAX_STEPS = 2_000_000
RAMP_SOLVERS = ("md", "quasistatic")
# the quasi-static step's tries before md takes the step: (load substeps, the sliding contacts'
# tangent in Newton's matrix in k_t; granforce.dem.friction.qs_kernel). The first is the fastest where it
# converges; a stiffer tangent converges more slowly but does not cycle where a disk's every
# contact slides
QS_TRIES = ((1, 1e-3), (1, 1e-2), (4, 1e-2), (16, 1e-2))
QS_SWITCH_ON_TOL = 1e-2
QS_PREDICT = True
# The saddle probe asks whether a nudged copy comes back, not how, so it is relaxed first at 4
# md steps (md's step is a tenth of a stiff contact's period; the paper's scene at 0.2 F_i has
# omega dt = 1.4 there, Verlet's limit is 2). An explicit step never damps a growing mode, so a
# copy that comes back at 4 dt is not on a saddle; one that does not (a saddle, or a step past
# the integrator's limit, which can settle far off: 6 dt does on a stable state) is decided at
# md's step. PROBE_FAST_STEPS bounds the first try (it comes back in 60-400 steps).
PROBE_DT_FACTOR = 4.0
PROBE_FAST_STEPS = 20_000


@dataclass(frozen=True, eq=False)
class Ramp:
    """One row per load step. A step whose ``converged`` is False has no value (NaN forces),
    nor has any step after it: the path is broken there."""

    genome: str
    friction: Friction
    loads: np.ndarray        # (s,) top-wall load, units of k_soft D^2
    forces: np.ndarray       # (s, n_bottom) each bottom disk's normal force on the floor / F_i
    converged: np.ndarray    # (s,) bool
    status: np.ndarray       # (s,) granforce.dem.status code
    residual: np.ndarray     # (s,) largest force or torque / R, / F_i
    steps: np.ndarray        # (s,) md steps of the stage (ramp and relaxation)
    rearranged: np.ndarray   # (s,) the state has left the lattice's contact network
    top: np.ndarray          # (s,) the top wall's height, units of D
    sliding: np.ndarray      # (s,) contacts at the Coulomb limit (|F_t| >= (1 - 1e-9) mu F_n)
    q: np.ndarray            # (s, 2n+1) each step's state
    buckled: np.ndarray      # (s,) the relaxed state was a saddle and was nudged off it
    # ramp_solver quasistatic: (s,) the step's state is the static increment's (False: md's, the
    # first load's switch-on and every step the increment did not converge on); None under md
    quasistatic: np.ndarray | None = None
    iterations: np.ndarray | None = None   # (s,) Newton iterations of the increment (quasistatic)

    def reason(self, step: int) -> str:
        return REASONS.get(int(self.status[step]), f"status {int(self.status[step])}")

    @property
    def first_rearranged(self) -> float | None:
        """The first load whose state has rearranged, or None."""
        hit = np.flatnonzero(self.rearranged & self.converged)
        return float(self.loads[hit[0]]) if hit.size else None

    def slope(self, particle: int, lo: float, hi: float) -> float:
        """d F_o,p / d F_i by least squares over the converged steps with lo <= F_i <= hi
        (``particle`` 0-based along the bottom row); NaN with fewer than two."""
        keep = self.converged & (self.loads >= lo - 1e-12) & (self.loads <= hi + 1e-12)
        if keep.sum() < 2:
            return float("nan")
        x = self.loads[keep]
        y = self.forces[keep, particle] * x
        return float(np.polyfit(x, y, 1)[0])


def bottom_forces(scene: Scene, k: np.ndarray, q: np.ndarray, f_in: float | None = None) -> np.ndarray:
    """Each bottom-row disk's normal force on the floor, over F_i (``scene.f_in`` where not
    given; the solvers' own kernel)."""
    from granforce.dem.forces import bottom_forces as floor_forces

    out = np.zeros(scene.n_bottom)
    floor_forces(np.ascontiguousarray(q, dtype=float), np.asarray(k, dtype=float), scene.radius, scene.active,
                 scene.bottom.astype(np.int64), out)
    return out / (scene.f_in if f_in is None else f_in)


def _sliding(scene: Scene, k: np.ndarray, friction: Friction, state) -> int:
    return int(sliding_contacts(state.q, k, scene.radius, scene.active, state.pairs, int(state.counts[0]), scene.width,
                                state.xi, state.xiw, friction.mu, friction.mu_wall, friction.kt_ratio,
                                friction.mindlin))


@functools.lru_cache(maxsize=64)
def _mirror_permutation(rows: tuple) -> np.ndarray:
    from granforce.genome import mirror_permutation

    return mirror_permutation(rows)


def _mirror_of(scene: Scene) -> np.ndarray | None:
    """The mirror's permutation of the disks where the scene itself is mirror-symmetric (no
    point loads, one radius, vacancies mirrored), else None."""
    if scene.has_points or not np.all(scene.radius == scene.radius[0]):
        return None
    p = _mirror_permutation(tuple(scene.rows))
    return p if np.all(scene.active == scene.active[p]) else None


def _mirror_symmetric(scene: Scene, q: np.ndarray, mirror: np.ndarray | None) -> bool:
    if mirror is None:
        return False
    n = scene.n
    x, y = q[0:2 * n:2], q[1:2 * n:2]
    return bool(np.abs(x - (scene.width - x[mirror]))[scene.active].max() < 1e-9
                and np.abs(y - y[mirror])[scene.active].max() < 1e-9)


def _on_a_saddle(scene, genome, friction, k, state, dt, tol_abs, max_steps, mirror, inertia_) -> bool:
    """Frictionless: the Hessian test of every solver. With friction there is no such test
    of a state with springs; a saddle of md's comes from a mirror symmetry that md keeps to
    the bit, so a symmetric state is probed: nudged on a copy and relaxed, it is a saddle
    if it does not come back. The copy is relaxed at PROBE_DT_FACTOR md steps first; where it
    does not come back there, md's own step decides."""
    if friction.mu == 0.0 and friction.mu_wall == 0.0:
        from granforce.dem.static.stability import is_stable

        return not is_stable(scene, genome, state.q)[0]
    if not _mirror_symmetric(scene, state.q, mirror):
        return False
    if _probe(scene, k, friction, state, PROBE_DT_FACTOR * dt, tol_abs, PROBE_FAST_STEPS, inertia_) is False:
        return False
    return bool(_probe(scene, k, friction, state, dt, tol_abs, max_steps, inertia_))


def _probe(scene, k, friction, state, dt, tol_abs, max_steps, inertia_) -> bool | None:
    """Relax a nudged copy of ``state`` at step ``dt``: True if it settles more than 1e-4 D
    away (a saddle), False if it comes back, None if it does not settle in ``max_steps``."""
    probe = type(state)(*(getattr(state, f).copy() for f in state.__dataclass_fields__))
    _nudge(scene, probe, _probe_noise(scene.n_dof))
    status, _, _ = advance(scene, k, friction, probe, state.load, 0, dt, tol_abs, max_steps, inertia_=inertia_)
    if status != CONVERGED:
        return None
    return float(np.abs(probe.q - state.q).max()) > 1e-4


@functools.lru_cache(maxsize=16)
def _probe_noise(size: int) -> np.ndarray:
    # every probe gets the same seeded nudge, so that a state's verdict is a function of the state
    noise = np.random.default_rng(1).standard_normal(size)
    noise.flags.writeable = False
    return noise


def _nudge(scene: Scene, state, normal: np.ndarray) -> None:
    """Move ``state`` by 1e-6 ``normal`` (standard normal draws, one per degree of freedom;
    the top wall and vacancies stay) and put it at rest."""
    noise = 1e-6 * normal
    noise[-1] = 0.0
    noise[:-1].reshape(-1, 2)[~scene.active] = 0.0
    state.q[:] += noise
    state.v[:] = 0.0
    state.w[:] = 0.0
    state.a_old[:] = 0.0
    state.alpha_old[:] = 0.0


def frictional_ramp(scene: Scene, genome: str, friction: Friction, loads, ramp_steps: int = RAMP_STEPS,
                    tol: float = RAMP_TOL, max_steps: int = RAMP_MAX_STEPS, progress=None,
                    solver: str = "md") -> Ramp:
    """The protocol above at ``loads`` (increasing or not: an unloading is a ramp down).

    ``solver`` "md" runs every step with md; "quasistatic" runs every step after the first as
    one static increment from the state before (granforce.dem.friction.qs_ramp), history carried, and
    falls back to md's ramp for a step where the increment does not converge (QS_TRIES: 1, 4
    or 16 load substeps): the step's ``quasistatic`` is then False and its state is md's."""
    from granforce.genome import parse_genome

    if solver not in RAMP_SOLVERS:
        raise ValueError(f"ramp solver {solver!r}: choose one of {', '.join(RAMP_SOLVERS)}")
    quasi = solver == "quasistatic"
    if quasi:
        from granforce.dem.friction.qs_newton import solve_increment
        from granforce.dem.friction.qs_ramp import qs_step, store

        # its Newton, compiled on first use, as a cold cache's other kernels are said
        note_kernels("the quasi-static ramp's kernels", "about 10 s", (solve_increment,))

    note_kernels("the frictional md kernels", "about 10 s", (advance_kernel,))
    require(scene, "granforce.dem.friction.md", friction)
    loads = np.asarray(loads, dtype=float).reshape(-1)
    g = parse_genome(genome, scene.n)
    k = scene.stiffness(g).astype(float)
    dt = md_timestep(max(scene.k_ratio, float(k.max())))
    s = len(loads)
    nb = scene.n_bottom
    out = dict(forces=np.full((s, nb), np.nan), converged=np.zeros(s, bool), status=np.full(s, -1, np.int64),
               residual=np.full(s, np.nan), steps=np.zeros(s, np.int64), rearranged=np.zeros(s, bool),
               top=np.full(s, np.nan), sliding=np.zeros(s, np.int64), q=np.full((s, scene.n_dof), np.nan),
               buckled=np.zeros(s, bool))
    if quasi:
        out["quasistatic"] = np.zeros(s, bool)
        out["iterations"] = np.zeros(s, np.int64)
    rng = np.random.default_rng(0)   # the nudges off a saddle, seeded: the same ramp every run
    down = float(scene.points[:, 1].sum())
    rot = inertia(scene)
    mirror = _mirror_of(scene)
    state = start_state(scene, k, friction, loads[0])
    predictor, prev_load = None, None   # the last increment and the load it started from
    for step, load in enumerate(loads):
        f_in = float(float(load) - down)   # scene.with_load(load).f_in, without a new scene a step
        # as the frictionless relaxers: no tolerance below what double precision resolves
        tol_abs = max(tol * f_in, roundoff_floor(f_in, k, scene.radius, scene.n_bottom, scene.width, scene.q0[-1]))
        done = False
        if quasi and step > 0:
            iters = 0
            for attempt, (substeps, soft) in enumerate(QS_TRIES):
                guess = None
                if (QS_PREDICT and attempt == 0 and predictor is not None and prev_load is not None
                        and state.load != prev_load):
                    # the last increment scaled to this one (the loads are evenly spaced, so the
                    # increments are nearly alike): Newton starts close; retries start from zero
                    guess = predictor * ((load - state.load) / (state.load - prev_load))
                status, it, res, _, z, xi, xiw = qs_step(scene, k, friction, state, load, tol_abs, substeps,
                                                         soft=soft, guess=guess)
                iters += it
                if status == CONVERGED:
                    z_start = np.empty_like(z)
                    n = scene.n
                    z_start[0:3 * n:3] = state.q[0:2 * n:2]
                    z_start[1:3 * n:3] = state.q[1:2 * n:2]
                    z_start[2:3 * n:3] = 0.0
                    z_start[3 * n] = state.q[2 * n]
                    predictor = z - z_start
                    prev_load = state.load
                    state.fext[-1] = -float(load)
                    store(scene, k, friction, state, z, xi, xiw, rot)
                    used, done = 0, True
                    out["quasistatic"][step] = True
                    break
            out["iterations"][step] = iters
        if quasi and step == 0 and QS_SWITCH_ON_TOL * f_in > tol_abs:
            # the switch-on is md's (a dynamic start from the touching lattice, whose slips an
            # increment does not see): md until its residual is QS_SWITCH_ON_TOL F_i, then the
            # increment from there at the same load finishes the relaxation
            status, used, res = advance(scene, k, friction, state, load, 0, dt, QS_SWITCH_ON_TOL * f_in, max_steps,
                                        inertia_=rot)
            if status == CONVERGED:
                status, it, res, _, z, xi, xiw = qs_step(scene, k, friction, state, load, tol_abs)
                out["iterations"][step] = it
                if status == CONVERGED:
                    store(scene, k, friction, state, z, xi, xiw, rot)
                    done = True
            if not done:
                status, more, res = advance(scene, k, friction, state, load, 0, dt, tol_abs, max_steps, inertia_=rot)
                used, done = used + more, True
        if not done:
            status, used, res = advance(scene, k, friction, state, load, 0 if step == 0 else ramp_steps, dt,
                                        tol_abs, max_steps, inertia_=rot)
            predictor = None
        out["status"][step] = status
        out["steps"][step] = used
        out["residual"][step] = res / f_in
        if status == CONVERGED and _on_a_saddle(scene, g, friction, k, state, dt, tol_abs, max_steps, mirror,
                                                  rot):
            # md keeps an exact mirror symmetry and can sit on a saddle; a real packing falls
            # to one side: nudge it (seeded) and relax, as the frictionless sweep does
            _nudge(scene, state, rng.standard_normal(state.q.size))
            predictor = None
            status, more, res = advance(scene, k, friction, state, load, 0, dt, tol_abs, max_steps, inertia_=rot)
            used += more
            out["buckled"][step] = True
            out["status"][step] = status
            out["steps"][step] = used
            out["residual"][step] = res / f_in
        if status != CONVERGED:
            break
        out["converged"][step] = True
        out["q"][step] = state.q
        out["forces"][step] = bottom_forces(scene, k, state.q, f_in)
        out["top"][step] = state.q[-1]
        out["sliding"][step] = _sliding(scene, k, friction, state)
        if progress is not None:
            progress(step + 1, s)
    ok = out["converged"]
    out["rearranged"][ok] = rearranged(scene, out["q"][ok])
    return Ramp(genome, friction, loads, **out)
