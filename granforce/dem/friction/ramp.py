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
from dataclasses import dataclass, replace

import numpy as np

from granforce.dem.laws.friction import Friction
from granforce.dem.compile_note import note_kernels
from granforce.dem.core import require
from granforce.dem.friction.md import FrictionalState, advance, advance_kernel, inertia, sliding_contacts, start_state
from granforce.dem.jit import kernel
from granforce.dem.relax.md import DRAG, md_timestep
from granforce.dem.relax.protocol import roundoff_floor
from granforce.dem.geometry.rearranged import rearranged
from granforce.dem.scene import Scene
from granforce.dem.friction.qs_ramp import SPARSE_FROM
from granforce.dem.status import CONVERGED, MAX_STEPS, REASONS

RAMP_STEPS = 1000
RAMP_TOL = 1e-8
RAMP_MAX_STEPS = 2_000_000
RAMP_SOLVERS = ("md", "quasistatic")
# the quasi-static step's tries before md takes the step: (load substeps, the sliding contacts'
# tangent in Newton's matrix in k_t; granforce.dem.friction.qs_kernel). The first is the fastest where it
# converges; a stiffer tangent converges more slowly but does not cycle where a disk's every
# contact slides
QS_TRIES = ((1, 1e-3), (1, 1e-2), (4, 1e-2), (16, 1e-2))
# from SPARSE_FROM disks (qs_ramp), where md's step is md's only to QS_FINISH_TOL
# (md_then_increment): on the 1,000-disk file's 40-step ramp the 16-substep try converged on no
# step and cost about 110 Newton iterations on each of the 12 it was tried on
QS_TRIES_LARGE = QS_TRIES[:3]
QS_SWITCH_ON_TOL = 1e-2
# a large scene's md step (md_then_increment) is md's only until its residual is this many F_i
QS_FINISH_TOL = 1e-3
QS_FINISH_FACTOR = 0.1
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
    # a load case's ramp (``points`` given): (s, n, 2) each step's point loads and (s,) its F_i
    # (the top load plus the presses' downward parts); None where the point loads are the scene's
    points: np.ndarray | None = None
    f_in: np.ndarray | None = None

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


def case_path(start: float, top: float, count: int, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A load case's path: (loads (count,), point loads (count, n, 2)). The top-wall load goes
    from the ramp's ``start`` to the case's ``top`` in ``count`` even steps (``np.linspace``,
    as the scene's sweep: a case at the sweep's stop has its loads to the bit), and the presses
    (``points``, (n, 2), the case's at its top) rise in proportion to the load's rise: none at
    the start, which every case shares, all of them at the top."""
    loads = np.linspace(float(start), float(top), int(count))
    frac = (loads - loads[0]) / (loads[-1] - loads[0])
    return loads, frac[:, None, None] * np.asarray(points, dtype=float)[None, :, :]


def _symmetric_points(points: np.ndarray, mirror: np.ndarray | None) -> bool:
    """The point loads map onto themselves in the mirror (fx changes sign)."""
    return mirror is not None and bool(np.array_equal(points[mirror, 0], -points[:, 0])
                                       and np.array_equal(points[mirror, 1], points[:, 1]))


@kernel
def _pressed_ramp(q, v, a_old, w, alpha_old, mass, inertia_, k, radius, active, pairs, counts, ref, xi, xiw, width,
                  fext, mu, mu_wall, kt_ratio, mindlin, load_to, press, ramp_steps, dt, drag, tol_abs, f, tau):
    """advance_kernel's ramp with the point loads raised too: one md step at a time, fext's point
    loads and top load each step on the line from the stage's start to (``press``, ``load_to``).
    Returns (status, steps, residual): MAX_STEPS where the ramp ran through."""
    m = q.size
    p0 = fext[:m - 1].copy()
    load0 = -fext[m - 1]
    res = np.inf
    for j in range(1, ramp_steps + 1):
        for a in range(m - 1):
            fext[a] = p0[a] + (press[a] - p0[a]) * (j / ramp_steps)
        status, _, res = advance_kernel(q, v, a_old, w, alpha_old, mass, inertia_, k, radius, active, pairs, counts,
                                        ref, xi, xiw, width, fext, mu, mu_wall, kt_ratio, mindlin,
                                        load0 + (load_to - load0) * j / ramp_steps, np.int64(1), dt, drag, tol_abs,
                                        np.int64(0), f, tau)   # np.int64: one compiled version, not one a constant
        if status != MAX_STEPS:   # a non-finite state or a full candidate list
            return status, j, res
    for a in range(m - 1):
        fext[a] = press[a]
    return MAX_STEPS, ramp_steps, res


def _advance_pressed(scene, k, friction, state, load, press, ramp_steps, dt, tol_abs, max_steps, rot):
    """advance's stage with the point loads too raised linearly, from state.fext's to ``press``
    (2n,) over the same ``ramp_steps`` md steps as the top wall's load, then the relaxation at
    the stage's loads."""
    f = np.empty_like(state.q)
    tau = np.empty(scene.n)
    status, used, res = _pressed_ramp(state.q, state.v, state.a_old, state.w, state.alpha_old, scene.mass, rot, k,
                                      scene.radius, scene.active, state.pairs, state.counts, state.ref, state.xi,
                                      state.xiw, scene.width, state.fext, friction.mu, friction.mu_wall,
                                      friction.kt_ratio, friction.mindlin, float(load),
                                      np.ascontiguousarray(press, dtype=float), int(ramp_steps), float(dt),
                                      float(DRAG), float(tol_abs), f, tau)
    if status != MAX_STEPS:
        return int(status), int(used), float(res)
    status, more, res = advance(scene, k, friction, state, load, 0, dt, tol_abs, max_steps, inertia_=rot)
    return status, int(used) + more, res


def qs_tries(n: int) -> tuple:
    """The increment's tries before md takes a step: QS_TRIES, or QS_TRIES_LARGE from
    SPARSE_FROM disks."""
    return QS_TRIES if n < SPARSE_FROM else QS_TRIES_LARGE


def md_then_increment(scene: Scene, k, friction: Friction, state, load: float, tol_abs: float, f_in: float, rot,
                      md) -> tuple[int, int, float, int]:
    """A large scene's step that the increment could not take (a yield: the packing flows at
    this load and rearranges): md's stage only until its residual is QS_FINISH_TOL F_i, then
    the static increment at the same load from that state (springs carried, at rest) finishes
    the relaxation, as the switch-on's does. md's slow tail is most of such a stage (147,872 md
    steps to 1e-8 F_i, 24,003 to 1e-3, at the first rearrangement of the 1,000-disk file); about
    15 Newton iterations replace it there and end 5e-7 F_i from md's own end. Where the
    increment does not converge md goes on, to QS_FINISH_FACTOR times the residual, and the
    increment is tried again, down to ``tol_abs``.

    ``md(first, tol)`` runs md on ``state`` in place to the residual ``tol`` (``first``: the
    stage itself, its ramp or jump; after it, relaxation only) and returns (status, md steps,
    residual). Returns (status, md steps, residual, Newton iterations)."""
    # looked up at the call, as frictional_ramp's: benchmarks/friction_tangent.py wraps qs_step
    from granforce.dem.friction.qs_ramp import qs_step, store

    used, iterations, first = 0, 0, True
    finish = QS_FINISH_TOL * f_in
    while finish > tol_abs:
        status, more, res = md(first, finish)
        used, first = used + more, False
        if status != CONVERGED:
            return status, used, res, iterations
        status, it, res, _, z, xi, xiw = qs_step(scene, k, friction, state, load, tol_abs, 1, soft=QS_TRIES[1][1])
        iterations += it
        if status == CONVERGED:
            store(scene, k, friction, state, z, xi, xiw, rot)
            return status, used, res, iterations
        finish *= QS_FINISH_FACTOR
    status, more, res = md(first, tol_abs)
    return status, used + more, res, iterations


def frictional_ramp(scene: Scene, genome: str, friction: Friction, loads, ramp_steps: int = RAMP_STEPS,
                    tol: float = RAMP_TOL, max_steps: int = RAMP_MAX_STEPS, progress=None,
                    solver: str = "md", points=None) -> Ramp:
    """The protocol above at ``loads`` (frictional_ramp_state's Ramp)."""
    return frictional_ramp_state(scene, genome, friction, loads, ramp_steps, tol, max_steps, progress, solver,
                                 points)[0]


def frictional_ramp_state(scene: Scene, genome: str, friction: Friction, loads, ramp_steps: int = RAMP_STEPS,
                          tol: float = RAMP_TOL, max_steps: int = RAMP_MAX_STEPS, progress=None,
                          solver: str = "md", points=None) -> tuple[Ramp, FrictionalState]:
    """(the Ramp, the state it ended in, springs and all) of the protocol above at ``loads``
    (increasing or not: an unloading is a ramp down). The state is the last converged step's
    where every step converged, else the one the failing step stopped in.

    ``solver`` "md" runs every step with md; "quasistatic" runs every step after the first as
    one static increment from the state before (granforce.dem.friction.qs_ramp), history carried, and
    falls back to md's ramp for a step where the increment does not converge (QS_TRIES: 1, 4
    or 16 load substeps): the step's ``quasistatic`` is then False and its state is md's.

    ``points``: (s, n, 2) each step's point loads (a load case's, ``case_path``), each stage
    raising them linearly with the top wall's load, and each step's F_i its own (``f_in``);
    None: the scene's point loads at every step, on from the switch-on."""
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
    if points is not None:
        note_kernels("the load cases' md ramp", "about 10 s", (_pressed_ramp,))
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
    pressed = points is not None
    if pressed:
        points = np.array(points, dtype=float).reshape(s, scene.n, 2)
        out["points"] = points
        out["f_in"] = np.full(s, np.nan)
        mirror_at = _mirror_of(replace(scene, points=None))   # the geometry's; a step's presses decide
    rng = np.random.default_rng(0)   # the nudges off a saddle, seeded: the same ramp every run
    down = float(scene.points[:, 1].sum())
    rot = inertia(scene)
    mirror = _mirror_of(scene)
    state = start_state(replace(scene, points=points[0]) if pressed else scene, k, friction, loads[0])
    predictor, prev_load = None, None   # the last increment and the load it started from
    for step, load in enumerate(loads):
        f_in = float(float(load) - down)   # scene.with_load(load).f_in, without a new scene a step
        if pressed:
            press = points[step].reshape(-1)
            f_in = float(load) - float(points[step][:, 1].sum())
            moving = not np.array_equal(state.fext[:-1], press)
            mirror = mirror_at if _symmetric_points(points[step], mirror_at) else None
        # as the frictionless relaxers: no tolerance below what double precision resolves
        tol_abs = max(tol * f_in, roundoff_floor(f_in, k, scene.radius, scene.n_bottom, scene.width, scene.q0[-1]))
        done = False
        if quasi and step > 0:
            iters = 0
            for attempt, (substeps, soft) in enumerate(qs_tries(scene.n)):
                guess = None
                if (QS_PREDICT and attempt == 0 and predictor is not None and prev_load is not None
                        and state.load != prev_load):
                    # the last increment scaled to this one (the loads are evenly spaced, so the
                    # increments are nearly alike): Newton starts close; retries start from zero
                    guess = predictor * ((load - state.load) / (state.load - prev_load))
                status, it, res, _, z, xi, xiw = qs_step(scene, k, friction, state, load, tol_abs, substeps,
                                                         soft=soft, guess=guess, points=press if pressed else None)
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
                    if pressed:
                        state.fext[:-1] = press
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
                status, it, res, _, z, xi, xiw = qs_step(scene, k, friction, state, load, tol_abs,
                                                         points=press if pressed else None)
                out["iterations"][step] = it
                if status == CONVERGED:
                    store(scene, k, friction, state, z, xi, xiw, rot)
                    done = True
            if not done:
                status, more, res = advance(scene, k, friction, state, load, 0, dt, tol_abs, max_steps, inertia_=rot)
                used, done = used + more, True
        if not done and pressed and moving:
            status, used, res = _advance_pressed(scene, k, friction, state, load, press, ramp_steps, dt, tol_abs,
                                                 max_steps, rot)
            predictor = None
        elif not done and quasi and step > 0 and scene.n >= SPARSE_FROM:
            status, used, res, finished = md_then_increment(
                scene, k, friction, state, load, tol_abs, f_in, rot,
                lambda first, to: advance(scene, k, friction, state, load, ramp_steps if first else 0, dt, to,
                                          max_steps, inertia_=rot))
            out["iterations"][step] += finished
            predictor = None
        elif not done:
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
        if pressed:
            out["f_in"][step] = f_in
        out["sliding"][step] = _sliding(scene, k, friction, state)
        if progress is not None:
            progress(step + 1, s)
    ok = out["converged"]
    out["rearranged"][ok] = rearranged(scene, out["q"][ok])
    return Ramp(genome, friction, loads, **out), state
