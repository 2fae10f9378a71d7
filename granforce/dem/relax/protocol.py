"""How the default solver reaches the paper's equilibrium, fast, and says when it cannot be sure.

The paper's value is the equilibrium its damped dynamics reaches from the exactly touching
lattice with the load switched on at t = 0; with several equilibria, which one depends on that
path. So the default ``newton`` method:

1. runs FIRE from the touching lattice until the residual is ``SWITCH_TOL * F_i`` (by then
   the path has chosen its basin: an earlier hand-over at 3e-3 puts 3 mirror pairs of the
   2^23 patterns in a basin the second opinion cannot see, one at 1e-2 puts 12 there);
2. polishes with Newton to the requested tolerance; a polish that fails, moves further than
   ``MOVE_LIMIT``, or lands on a state whose Hessian is not positive definite is thrown away,
   and FIRE instead runs on to the full tolerance;
3. asks for a second opinion: a static Newton from the uniformly pre-compressed lattice and
   the gradient flow from the touching lattice, and, where the equilibrium has a soft mode
   (lowest Hessian eigenvalue under ``PROBE_BELOW`` times the mean diagonal; about 1 pattern
   in 10), a strongly and a weakly pre-compressed start too. If any of them finds another
   stationary state, the paper's damped dynamics decides which state is reported: ``md``
   from the touching lattice, its last slow creep followed by implicit steps
   (``md_decides``), never a Newton jump part way; ``multistable`` is set when two distinct
   stable states were found, and the other one is reported beside it. Why both, for every
   state: over all 2^23 patterns FIRE's inertia carried it into another basin than md's in
   18 mirror-distinct patterns, half of them without a soft mode; the static start sees
   md's state in 12 of them, the flow in 17, together in all 18 (benchmarks/basin_audit.py,
   docs/solver.md).

Every value is a deterministic function of the genome and the scene: no warm start from
another pattern is ever used, so results do not depend on evaluation order.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.geometry.contacts import SKIN, band_width, build_pairs
from granforce.dem.forces import bottom_forces, forces_energy, pair_constants
from granforce.dem.relax.md import DRAG, md_relax
from granforce.dem.relax.fire import fire_relax, fire_state
from granforce.dem.relax.flow import FIRST_STEP, GROWTH, gradient_flow
from granforce.dem.jit import inlined_kernel, kernel, nogil_kernel
from granforce.dem.relax.lane_fire import LANE_FALLBACK
from granforce.dem.relax.newton import SOFT_MODE, newton_relax, stiffness_check
from granforce.dem.status import CAPACITY, CONVERGED, MAX_STEPS, NEED_REBUILD, NEED_WIDER, SADDLE

# solve_one's methods: numba reads module-level ints as compile-time constants, so a test on one
# costs what a test on a literal does
METHOD_NEWTON, METHOD_FIRE, METHOD_MD, METHOD_STATIC, METHOD_FLOW = range(5)
METHODS = {"newton": METHOD_NEWTON, "fire": METHOD_FIRE, "md": METHOD_MD, "static": METHOD_STATIC,
           "flow": METHOD_FLOW}
SWITCH_TOL = 1e-3
MOVE_LIMIT = 0.05
PROBE_BELOW = SOFT_MODE  # softest-mode eigenvalue / mean diagonal under which the probe runs
DIFF_TOL = 1e-6   # bottom-force difference (relative to F_i) that makes two states distinct

# info slots
I_STATUS, I_RESID, I_ITERS, I_STABLE, I_MULTI, I_DOUBT, I_BYMD, I_PIVOT, I_NPAIRS = range(9)
N_INFO = 9


@kernel
def _polish(q, k, radius, active, pairs, cpair, npairs_in, ref, width, fext, tol_abs, max_iter, q_near=None,
            near=0.0):
    """Newton with list rebuilds; returns (status, iterations, residual, npairs). ``q_near``
    and ``near``: stop with AT_REFERENCE once within ``near`` of that state (newton_relax)."""
    if q_near is None:
        q_near = q
    m = q.size
    npairs = npairs_in
    if npairs < 0:
        npairs = build_pairs(q, radius, active, SKIN, pairs, ref)
        if npairs < 0:
            return CAPACITY, 0, np.inf, 0
        pair_constants(k, radius, pairs, npairs, cpair)
    total = 0
    nb = band_width(pairs, npairs, q, radius, active)
    for rebuild in range(50):
        band = np.zeros((m, nb))
        work = np.zeros((m, nb))
        pinned = np.zeros(m, dtype=np.bool_)
        f = np.zeros(m)
        ft = np.zeros(m)
        qt = np.zeros(m)
        dq = np.zeros(m)
        status, it, res = newton_relax(q, k, radius, active, pairs, cpair, npairs, ref, SKIN, width, fext, tol_abs,
                                       max_iter - total, 0.05, band, work, pinned, f, ft, qt, dq, q_near, near)
        total += it
        if status == NEED_WIDER:
            nb = int(res)
            continue
        if status != NEED_REBUILD:
            return status, total, res, npairs
        npairs = build_pairs(q, radius, active, SKIN, pairs, ref)
        if npairs < 0:
            return CAPACITY, total, np.inf, 0
        pair_constants(k, radius, pairs, npairs, cpair)
        nb = band_width(pairs, npairs, q, radius, active)
    return status, total, res, npairs


@kernel
def check_minimum(q, k, radius, active, pairs, cpair, npairs, width):
    m = q.size
    nb = band_width(pairs, npairs, q, radius, active)
    for attempt in range(2):
        band = np.zeros((m, nb))
        work = np.zeros((m, nb))
        pinned = np.zeros(m, dtype=np.bool_)
        ok, piv = stiffness_check(q, k, radius, active, pairs, cpair, npairs, width, band, work, pinned)
        if piv >= 0.0:
            return ok, piv
        nb = int(-piv)
    return False, 0.0


@kernel
def _fresh_pairs(q, radius, active, pairs, ref, k, cpair):
    npairs = build_pairs(q, radius, active, SKIN, pairs, ref)
    if npairs > 0:
        pair_constants(k, radius, pairs, npairs, cpair)
    return npairs


@kernel
def precompressed(q0, radius, k, f_in, width, n_bottom, factor=1.0):
    """A uniformly compressed lattice whose bottom contacts carry about the load F_i: the
    usual static-solver start, used here only as a probe for other equilibria."""
    n = radius.size
    kw = 0.0
    for i in range(n):
        kw += k[i] * np.sqrt(radius[i])
    kw /= n
    d0 = (f_in / n_bottom / kw) ** (2.0 / 3.0)
    strain = factor * d0 / radius[0]
    q = q0.copy()
    for i in range(n):
        q[2 * i + 1] = q0[2 * i + 1] * (1.0 - strain)
    q[2 * n] = q0[2 * n] * (1.0 - strain)
    return q


@kernel
def roundoff_floor(f_in, k, radius, n_bottom, width, height):
    """The smallest force residual double precision can resolve: one ulp of a coordinate
    times the stiffness of a disk's contacts at this load (Hertz stiffness grows as load^(1/3),
    so at very small loads the floor, relative to F_i, rises above any tight tolerance)."""
    n = radius.size
    kw = 0.0
    kmax = 0.0
    rmax = 0.0
    for i in range(n):
        kw += k[i] * np.sqrt(radius[i])
        kmax = max(kmax, k[i])
        rmax = max(rmax, radius[i])
    kw /= n
    d = (f_in / (n_bottom * kw)) ** (2.0 / 3.0)
    kn = 1.5 * kmax * np.sqrt(rmax) * np.sqrt(d)
    return 2.220446049250313e-16 * max(width, height) * 6.0 * kn


@kernel
def _max_diff(a, b):
    m = 0.0
    for i in range(a.size):
        m = max(m, abs(a[i] - b[i]))
    return m

# A probe's Newton this close (units of D, every coordinate) to the state it checks, a stable
# minimum, can only end there: it stops, saving its last iteration or two.
SAME_STATE = 1e-8

# Starts of the second opinion, in multiples of the nominal pre-compression: every state gets
# the first (a static Newton) and the gradient flow, soft states the other two as well.
PROBE_STRAINS = (1.0, 4.0, 0.3)


@kernel
def _flow(q, k, radius, active, width, fext, tol, drag, first_step, growth, pairs, cpair, ref):
    """The gradient flow in place on q to ``tol``, on a fresh candidate list; (status, steps)."""
    m = q.size
    npairs = _fresh_pairs(q, radius, active, pairs, ref, k, cpair)
    nb = band_width(pairs, npairs, q, radius, active)
    f = np.zeros(m)
    dq = np.zeros(m)
    total = 0
    for attempt in range(50):
        band = np.zeros((m, nb))
        work = np.zeros((m, nb))
        status, steps = gradient_flow(q, k, radius, active, pairs, cpair, npairs, ref, SKIN, width, fext, tol, drag,
                                      first_step, growth, band, work, f, dq)
        total += steps
        if status == NEED_WIDER:
            nb = m
        elif status == NEED_REBUILD:
            npairs = _fresh_pairs(q, radius, active, pairs, ref, k, cpair)
            nb = band_width(pairs, npairs, q, radius, active)
        else:
            return status, total
    return MAX_STEPS, total


@kernel
def _flow_start(q0, k, radius, active, width, fext, hand_tol, pairs, cpair, ref):
    """The unit-drag gradient flow from the touching lattice to ``hand_tol``; (status, steps, state)."""
    q = q0.copy()
    status, steps = _flow(q, k, radius, active, width, fext, hand_tol, np.ones(q.size), FIRST_STEP, GROWTH, pairs,
                          cpair, ref)
    return status, steps, q


# md deciding: md's explicit steps until its residual is CREEP_FROM * F_i, then its creep
# limit by implicit steps (first CREEP_FIRST_STEP, growing by CREEP_GROWTH) to md's own
# tolerance. Checked against md run to the end on every pattern where md decides over all
# 2^23 (benchmarks/md_decides.py): the same state everywhere; a hand-over at 3e-4 or a growth
# of 1.5 already puts one mirror pair in another basin (docs/solver.md).
CREEP_FROM = 3e-5
CREEP_FIRST_STEP = 0.2
CREEP_GROWTH = 1.1


@nogil_kernel   # the large path runs it from Python threads, one genome each (granforce.dem.solve)
def md_decides(q, mass, k, radius, active, width, fext, f_in, dt, md_tol, max_steps, pairs, cpair, ref, f):
    """md's state from the touching lattice, in place on q: (status, steps, residual, npairs).
    Where the creep limit does not converge, md runs to the end instead."""
    m = q.size
    q_start = q.copy()
    status, steps, res, npairs = md_relax(q, mass, k, radius, active, pairs, cpair, ref, SKIN, width, fext, dt, DRAG,
                                          max(md_tol, CREEP_FROM * f_in), max_steps, f)
    if status != CONVERGED or res <= md_tol:
        return status, steps, res, npairs
    drag = np.empty(m)
    for a in range(m):
        drag[a] = DRAG * mass[a]
    st_c, creep_steps = _flow(q, k, radius, active, width, fext, md_tol, drag, CREEP_FIRST_STEP, CREEP_GROWTH,
                              pairs, cpair, ref)
    steps += creep_steps
    if st_c == CONVERGED:
        npairs = _fresh_pairs(q, radius, active, pairs, ref, k, cpair)
        forces_energy(q, k, radius, active, pairs, cpair, npairs, width, fext, f)
        res = 0.0
        for a in range(m):
            res = max(res, abs(f[a]))
        return CONVERGED, steps, res, npairs
    for a in range(m):
        q[a] = q_start[a]
    status, more, res, npairs = md_relax(q, mass, k, radius, active, pairs, cpair, ref, SKIN, width, fext, dt, DRAG,
                                         md_tol, max_steps, f)
    return status, steps + more, res, npairs


# solve_one's steps, inlined into it: a kernel of its own compiles, and optimises again,
# everything it calls, and as kernels they made a cold start a fifth longer (benchmarks/compile_time.py).
@inlined_kernel
def _empty_candidate_list(n, m):
    """An empty candidate list for n disks (m coordinates): (pairs, their constants, where it was
    built), the three arrays every relaxation here rebuilds in place."""
    cap = 12 * n + 16
    return np.zeros((cap, 2), dtype=np.int64), np.zeros(cap), np.zeros(m)


@inlined_kernel
def _bottom_forces_over_load(q, k, radius, active, bottom, f_in, out):
    bottom_forces(q, k, radius, active, bottom, out)
    for b in range(out.size):
        out[b] /= f_in


@inlined_kernel
def _residual_tolerances(tol, scene):
    """(the force tolerance, md's): ``tol`` F_i, raised to what double precision resolves."""
    q0, mass, k, radius, active, width, fext, f_in, bottom = scene
    floor = roundoff_floor(f_in, k, radius, bottom.size, width, q0[q0.size - 1])
    tol_abs = max(tol * f_in, floor)
    # velocity Verlet accumulates round-off in every position update: its floor is higher
    return tol_abs, max(tol_abs, 4.0 * floor)


@inlined_kernel
def _md_from_touching(scene, dt0, md_tol, max_steps, candidates, f):
    """The paper's damped dynamics from the touching lattice: (q, status, iterations, residual, npairs)."""
    q0, mass, k, radius, active, width, fext, f_in, bottom = scene
    pairs, cpair, ref = candidates
    q = q0.copy()
    status, steps, res, npairs = md_relax(q, mass, k, radius, active, pairs, cpair, ref, SKIN, width, fext, dt0, DRAG,
                                          md_tol, max_steps, f)
    return q, status, steps, res, npairs


@inlined_kernel
def _newton_from_precompressed(scene, tol_abs, max_newton, candidates):
    """The plain static solve: (q, status, iterations, residual, npairs)."""
    q0, mass, k, radius, active, width, fext, f_in, bottom = scene
    pairs, cpair, ref = candidates
    q = precompressed(q0, radius, k, f_in, width, bottom.size)
    # np.int64: a constant argument compiles a version of its own (Numba types it as a literal)
    status, iters, res, npairs = _polish(q, k, radius, active, pairs, cpair, np.int64(-1), ref, width, fext, tol_abs,
                                         max_newton)
    return q, status, iters, res, npairs


@inlined_kernel
def _flow_then_newton(scene, hand_tol, tol_abs, max_newton, candidates):
    """The overdamped gradient flow from the touching lattice to ``hand_tol``, polished by
    Newton: (q, status, iterations, residual, npairs)."""
    q0, mass, k, radius, active, width, fext, f_in, bottom = scene
    pairs, cpair, ref = candidates
    status, iters, q = _flow_start(q0, k, radius, active, width, fext, hand_tol, pairs, cpair, ref)
    if status != CONVERGED:
        return q, status, iters, np.inf, 0
    npairs = _fresh_pairs(q, radius, active, pairs, ref, k, cpair)
    status, it_n, res, npairs = _polish(q, k, radius, active, pairs, cpair, npairs, ref, width, fext, tol_abs,
                                        max_newton)
    return q, status, iters + it_n, res, npairs


@inlined_kernel
def _fire_from_touching(scene, fire_lane, dt0, first_tol, max_steps, candidates, f):
    """FIRE from the touching lattice to ``first_tol``, or the lane's run of it where the lane
    finished it: (q, v, FIRE's state, status, steps, residual, npairs), ready to run on."""
    q0, mass, k, radius, active, width, fext, f_in, bottom = scene
    pairs, cpair, ref = candidates
    lane_q, lane_v, lane_ref, lane_st, lane_status, lane_steps, lane_res = fire_lane
    if lane_status == LANE_FALLBACK:
        q = q0.copy()
        v = np.zeros(q.size)
        st = fire_state(dt0, f_in)
        # np.int64: a constant argument compiles a version of its own (Numba types it as a literal)
        status, steps, res, npairs = fire_relax(q, v, st, mass, k, radius, active, pairs, cpair, np.int64(-1), ref,
                                                SKIN, width, fext, first_tol, max_steps, f)
        return q, v, st, status, steps, res, npairs
    # the lane ran fire_relax bit for bit; its list is the one built at the touching lattice,
    # last built at lane_ref
    npairs = _fresh_pairs(q0, radius, active, pairs, ref, k, cpair)
    ref[:] = lane_ref
    return lane_q.copy(), lane_v.copy(), lane_st.copy(), lane_status, lane_steps, lane_res, npairs


@inlined_kernel
def _newton_or_fire_on(q, v, st, npairs, fire_steps, scene, tol_abs, max_steps, max_newton, move_limit, candidates,
                       f):
    """Step 2: Newton from FIRE's hand-over state q to ``tol_abs``, kept where it converges within
    ``move_limit`` of q on a minimum; else FIRE runs on from q. (polished, status, iterations,
    residual, npairs, pivot); the pivot is the polish's stability test, 0 where FIRE ran on."""
    q0, mass, k, radius, active, width, fext, f_in, bottom = scene
    pairs, cpair, ref = candidates
    q_fire = q.copy()
    st_n, it_n, res_n, npairs = _polish(q, k, radius, active, pairs, cpair, npairs, ref, width, fext, tol_abs,
                                        max_newton)
    iters = fire_steps + it_n
    good = st_n == CONVERGED and _max_diff(q, q_fire) <= move_limit
    if good:
        good, piv = check_minimum(q, k, radius, active, pairs, cpair, npairs, width)
        if good:
            return True, CONVERGED, iters, res_n, npairs, piv
    q[:] = q_fire
    npairs = _fresh_pairs(q, radius, active, pairs, ref, k, cpair)
    status, steps, res, npairs = fire_relax(q, v, st, mass, k, radius, active, pairs, cpair, npairs, ref, SKIN, width,
                                            fext, tol_abs, max_steps - iters, f)
    return False, status, iters + steps, res, npairs, 0.0


@inlined_kernel
def _stability_test(q, status, npairs, scene, candidates):
    """The Hessian test of a converged state on a fresh list: (status, SADDLE where it fails;
    stable; pivot; npairs)."""
    q0, mass, k, radius, active, width, fext, f_in, bottom = scene
    pairs, cpair, ref = candidates
    if status != CONVERGED or npairs < 0:
        return status, False, 0.0, npairs
    npairs = _fresh_pairs(q, radius, active, pairs, ref, k, cpair)
    stable, piv = check_minimum(q, k, radius, active, pairs, cpair, npairs, width)
    return (status if stable else SADDLE), stable, piv, npairs


@kernel
def _probe(scene, q_state, forces, soft, flow_lane, tol_abs, hand_tol, max_newton, candidates):
    """Newton from a pre-compressed lattice and from the gradient flow's path, and for a soft
    state from two more pre-compressions; returns the first stationary state whose bottom
    forces differ from ``forces``: (found, stable, its forces, iterations)."""
    q0, mass, k, radius, active, width, fext, f_in, bottom = scene
    pairs, cpair, ref = candidates
    flow_q, flow_status, flow_steps = flow_lane
    iters = 0
    fp = np.zeros(bottom.size)
    # start 0: the first strain; 1: the gradient flow; 2, 3: the other strains
    n_starts = len(PROBE_STRAINS) + 1 if soft else 2
    for start in range(n_starts):
        if start == 1:
            if flow_status == LANE_FALLBACK:
                st_f, it_f, qp = _flow_start(q0, k, radius, active, width, fext, hand_tol, pairs, cpair, ref)
            else:
                st_f, it_f, qp = flow_status, flow_steps, flow_q.copy()  # the lane's, bit for bit
            iters += it_f
            if st_f != CONVERGED:
                continue
            npairs_p = _fresh_pairs(qp, radius, active, pairs, ref, k, cpair)
        else:
            strain = PROBE_STRAINS[0] if start == 0 else PROBE_STRAINS[start - 1]
            qp = precompressed(q0, radius, k, f_in, width, bottom.size, strain)
            npairs_p = -1
        st_p, it_p, res_p, np_p = _polish(qp, k, radius, active, pairs, cpair, npairs_p, ref, width, fext, tol_abs,
                                          max_newton, q_state, SAME_STATE)
        iters += it_p
        if st_p != CONVERGED:
            continue  # AT_REFERENCE: the state already reported
        _bottom_forces_over_load(qp, k, radius, active, bottom, f_in, fp)
        if _max_diff(fp, forces) > DIFF_TOL:
            np_p = _fresh_pairs(qp, radius, active, pairs, ref, k, cpair)
            stable_p, piv_p = check_minimum(qp, k, radius, active, pairs, cpair, np_p, width)
            return True, stable_p, fp, iters
    return False, False, fp, iters


@inlined_kernel
def _md_decides_between(q, forces, alt, other, other_stable, scene, dt0, md_tol, tol_abs, max_steps, max_newton,
                        candidates, f):
    """The paper's dynamics decides between the state q (its bottom forces ``forces``) and the
    probe's ``other``, to its end: near a soft mode md creeps, and a Newton hand-over part way
    can still land in another basin. Where md reaches a stable state of its own, q and forces
    become md's and alt the old forces; else alt is ``other`` if that is stable. (multistable,
    decided by md, iterations, md's residual, md's pivot)."""
    q0, mass, k, radius, active, width, fext, f_in, bottom = scene
    pairs, cpair, ref = candidates
    qm = q0.copy()
    st_m, iters, res_m, np_m = md_decides(qm, mass, k, radius, active, width, fext, f_in, dt0, md_tol, max_steps,
                                          pairs, cpair, ref, f)
    # md creeping at its step cap has still chosen its basin: Newton finishes from there
    if st_m == CONVERGED or st_m == MAX_STEPS:
        st_n, it_n, res_n, np_m = _polish(qm, k, radius, active, pairs, cpair, np_m, ref, width, fext, tol_abs,
                                          max_newton)
        iters += it_n
        stable_m, piv_m = check_minimum(qm, k, radius, active, pairs, cpair, np_m, width)
        fm = np.zeros(bottom.size)
        _bottom_forces_over_load(qm, k, radius, active, bottom, f_in, fm)
        if st_n == CONVERGED and stable_m and _max_diff(fm, forces) > DIFF_TOL:
            alt[:] = forces
            forces[:] = fm
            q[:] = qm
            return True, True, iters, res_n, piv_m
    if other_stable:
        alt[:] = other
    return other_stable, False, iters, 0.0, 0.0


@inlined_kernel
def _write_info(info, status, residual, iterations, stable, multistable, doubt, decided_by_md, pivot, npairs):
    info[I_STATUS] = status
    info[I_RESID] = residual
    info[I_ITERS] = iterations
    info[I_STABLE] = 1.0 if stable else 0.0
    info[I_MULTI] = 1.0 if multistable else 0.0
    info[I_DOUBT] = 1.0 if doubt else 0.0
    info[I_BYMD] = 1.0 if decided_by_md else 0.0
    info[I_PIVOT] = pivot
    info[I_NPAIRS] = npairs


@kernel
def solve_one(method, scene, settings, fire_lane, flow_lane, out):
    """One genome by ``method`` (a METHOD_*), into ``out``: (q, forces, alt_forces, info).

    ``scene``: (q0, mass, k, radius, active, width, fext, f_in, bottom), k this genome's moduli;
    ``settings``: (tol, max_steps, max_newton, probe, dt0, switch_tol, move_limit).
    ``fire_lane``: (q, v, ref, FIRE's state, status, steps, residual) of the first FIRE run from
    the touching lattice, and ``flow_lane``: (q, status, steps) of the second opinion's gradient
    flow, each already done in a lane (granforce.dem.relax.lane_fire, granforce.dem.relax.lane_flow)
    unless its status is LANE_FALLBACK."""
    q0, mass, k, radius, active, width, fext, f_in, bottom = scene
    tol, max_steps, max_newton, probe, dt0, switch_tol, move_limit = settings
    q_out, forces_out, alt_out, info = out
    tol_abs, md_tol = _residual_tolerances(tol, scene)
    hand_tol = max(tol_abs, switch_tol * f_in)
    candidates = _empty_candidate_list(radius.size, q0.size)
    f = np.zeros(q0.size)
    polished = False
    doubt = False
    piv = 0.0
    if method == METHOD_MD:
        q, status, iters, res, npairs = _md_from_touching(scene, dt0, md_tol, max_steps, candidates, f)
    elif method == METHOD_STATIC:
        q, status, iters, res, npairs = _newton_from_precompressed(scene, tol_abs, max_newton, candidates)
    elif method == METHOD_FLOW:
        q, status, iters, res, npairs = _flow_then_newton(scene, hand_tol, tol_abs, max_newton, candidates)
    else:
        first_tol = tol_abs if method == METHOD_FIRE else hand_tol
        q, v, st, status, iters, res, npairs = _fire_from_touching(scene, fire_lane, dt0, first_tol, max_steps,
                                                                   candidates, f)
        if method == METHOD_NEWTON and status == CONVERGED and res > tol_abs:
            polished, status, iters, res, npairs, piv = _newton_or_fire_on(
                q, v, st, npairs, iters, scene, tol_abs, max_steps, max_newton, move_limit, candidates, f)
            doubt = not polished
    if polished:
        stable = True  # the polish's stability test is the final one
    else:
        status, stable, piv, npairs = _stability_test(q, status, npairs, scene, candidates)
    _bottom_forces_over_load(q, k, radius, active, bottom, f_in, forces_out)
    alt_out[:] = np.nan
    multistable = False
    decided_by_md = False
    if method == METHOD_NEWTON and probe and status == CONVERGED:
        probe_candidates = _empty_candidate_list(radius.size, q0.size)
        found, stable_p, fp, it_p = _probe(scene, q, forces_out, piv < PROBE_BELOW, flow_lane, tol_abs, hand_tol,
                                           max_newton, probe_candidates)
        iters += it_p
        if found:
            doubt = True
            multistable, decided_by_md, it_m, res_m, piv_m = _md_decides_between(
                q, forces_out, alt_out, fp, stable_p, scene, dt0, md_tol, tol_abs, max_steps, max_newton,
                probe_candidates, f)
            iters += it_m
            if decided_by_md:
                res, piv = res_m, piv_m
    q_out[:] = q
    _write_info(info, status, res / f_in, iters, stable, multistable, doubt, decided_by_md, piv, npairs)
