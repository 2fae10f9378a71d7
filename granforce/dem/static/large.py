"""The default solver for large packings: a sparse static Newton, checked by the flow.

At the paper's 23 disks the default follows FIRE from the touching lattice (granforce.dem.
protocol). That path costs FIRE's step count, which grows like N^1.15 with an O(N) step, and
at 4,001 disks it took 81 s. Here instead (``LARGE_FROM`` disks and more):

1. Newton from the uniformly pre-compressed lattice (protocol.precompressed), with the band
   Newton's safeguards (a shift where the Hessian is indefinite, a 0.05 D step cap, a line
   search on the energy), each iteration one sparse LDL^T (granforce.dem.linalg.sparse_ldl);
2. the state's stability by the same factorisation (a saddle is not an equilibrium);
3. md from the touching lattice (protocol.md_decides, polished by this Newton) where ``probe``
   and the state gives a reason to doubt it: a saddle, a failed Newton, or a contact network
   that is no longer the touching lattice's; on a disk file's scene (Newton from the file's
   state, md's start too) md decides every solve. Where md ends elsewhere, its state is reported,
   ``doubt`` and ``decided_by_md`` are set, and a stable static state becomes the other
   (``multistable``); where Newton failed, md's state is reported with ``decided_by_md`` alone.

At 23 disks a unit-drag gradient flow is the second opinion on every state; here it cost 3-6
times the solve (a 1,007-disk solve 35 ms, with the flow 180 ms) for an opinion that on every
lattice pattern md was run on (105 to 4,001 disks, benchmarks/scale.py) agreed with the static
Newton, as md did, and that on rearranged states agreed with the static Newton where md did
not. A doubt here is a found disagreement with md, not a size.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.geometry.contacts import SKIN, build_pairs, list_still_valid
from granforce.dem.forces import bottom_forces, forces_energy, pair_constants
from granforce.dem.relax.newton import RATTLER, SOFT_MODE
from granforce.dem.geometry.rearranged import rearranged
from granforce.dem.relax.protocol import (
    DIFF_TOL, I_BYMD, I_DOUBT, I_ITERS, I_MULTI, I_NPAIRS, I_PIVOT, I_RESID, I_STABLE, I_STATUS, N_INFO,
    md_decides, precompressed, roundoff_floor,
)
from granforce.dem.linalg.sparse_hessian import diagonal, forces_energy_hessian, hessian_pattern, pin
from granforce.dem.linalg.sparse_ldl import SparseLDL
from granforce.dem.status import (
    CAPACITY, CONVERGED, MAX_STEPS, NON_FINITE, SADDLE, STALLED,
)

# From this many disks on, the default is this module's: median CPU per solve, sparse against
# the FIRE path, 4.4 against 6.4 ms at 105 disks, 7.0 against 23 ms at 218, 12 against 67 ms
# at 410 (2026-12-23, shared machine, 6 random patterns, the same forces to 9e-10 F_i). Below it
# the FIRE path stays: it is the one certified over all 2^23 patterns of the paper's scene.
LARGE_FROM = 100
MAX_STEP = 0.05   # largest Newton move per iteration, units of D (protocol._polish's)...
PAPER_HEIGHT = 4.46  # ... for a packing as tall as the paper's five rows (its top wall at 4.46 D)


def max_step(q0) -> float:
    """The step cap for a packing as tall as q0's top wall. Its settling under the load adds up
    over the rows, and so does the pre-compressed start's error: 0.37 D at the top of 126 rows
    (15,939 disks), where a fixed 0.05 D cap spent five capped Newton steps getting there."""
    return MAX_STEP * max(1.0, float(q0[-1]) / PAPER_HEIGHT)


class SparsePacking:
    """One genome's scene arrays, candidate list and Hessian pattern, rebuilt together."""

    def __init__(self, scene, k):
        self.k = k
        self.radius = scene.radius
        self.active = scene.active
        self.width = scene.width
        self.fext = scene.fext
        n = scene.n
        cap = 12 * n + 16
        self.pairs = np.zeros((cap, 2), np.int64)
        self.cpair = np.zeros(cap)
        self.ref = np.zeros(scene.n_dof)
        self.npairs = 0
        self.pattern = None
        self.ldl = None
        self.data = None

    def rebuild(self, q) -> bool:
        self.npairs = build_pairs(q, self.radius, self.active, SKIN, self.pairs, self.ref)
        if self.npairs < 0:
            return False
        pair_constants(self.k, self.radius, self.pairs, self.npairs, self.cpair)
        self._new_pattern(q)
        return True

    def _new_pattern(self, q):
        self.pattern = hessian_pattern(q, self.radius, self.active, self.pairs, self.npairs)
        self.ldl = SparseLDL(self.pattern)
        self.data = np.zeros(self.pattern.indices.size)

    def evaluate(self, q, f):
        """Forces into f, the Hessian into self.data; the energy."""
        p = self.pattern
        e, ok = forces_energy_hessian(q, self.k, self.radius, self.active, self.pairs, self.cpair, self.npairs,
                                      self.width, self.fext, p.wall_entry, p.slot, f, self.data)
        if not ok:  # a particle reached the top wall without an entry for it: widen the pattern
            self._new_pattern(q)
            p = self.pattern
            e, ok = forces_energy_hessian(q, self.k, self.radius, self.active, self.pairs, self.cpair, self.npairs,
                                          self.width, self.fext, p.wall_entry, p.slot, f, self.data)
        return e

    def energy(self, q, f):
        return forces_energy(q, self.k, self.radius, self.active, self.pairs, self.cpair, self.npairs, self.width,
                             self.fext, f)

    def free_pins(self, f):
        """Dofs with no stiffness and no force (newton._pin_free_particles)."""
        d = diagonal(self.pattern.size, self.pattern.slot, self.data)
        pinned = (d == 0.0) & (f == 0.0)
        pinned[:-1] |= np.repeat(~self.active, 2)
        pinned[-1] = False
        return pinned, d


def newton(q, pk: SparsePacking, tol_abs: float, max_iter: int, cap: float = MAX_STEP):
    """Newton in place on q (newton.newton_relax's iteration); (status, iterations, residual)."""
    m = q.size
    f = np.zeros(m)
    ft = np.zeros(m)
    if pk.pattern is None and not pk.rebuild(q):
        return CAPACITY, 0, np.inf
    e = pk.evaluate(q, f)
    # Once a full, unshifted step has been taken the iteration is in Newton's basin of the
    # minimum, and the pivots' test is left to the descent test (f . dq > 0) and the final
    # stability check: it costs a third of each refactorisation.
    near = False
    for it in range(max_iter):
        pinned, d = pk.free_pins(f)
        res = float(np.max(np.abs(f[~pinned]))) if np.any(~pinned) else 0.0
        if not np.isfinite(res):
            return NON_FINITE, it, res
        if res <= tol_abs:
            return CONVERGED, it, res
        pin(pk.pattern.rows, pk.pattern.cols, pk.pattern.slot, pinned, pk.data)
        maxdiag = float(d.max())
        floor = 1e-14 * maxdiag
        rhs = np.where(pinned, 0.0, f)
        dq = None
        if near and pk.ldl.factor(pk.data, 0.0, floor, check=False):
            dq = pk.ldl.solve(rhs)
            dq[pinned] = 0.0
            if not float(rhs @ dq) > 0.0:
                dq = None
        shift = 0.0
        if dq is None:
            for attempt in range(60):
                if pk.ldl.factor(pk.data, shift, floor):
                    break
                shift = max(8.0 * shift, 2e-3 * maxdiag)
            else:
                return STALLED, it, res
            dq = pk.ldl.solve(rhs)
            dq[pinned] = 0.0
        big = float(np.max(np.abs(dq)))
        alpha = 1.0 if big <= cap else cap / big
        slope = float(rhs @ dq)
        for ls in range(40):
            qt = q + alpha * dq
            et = pk.energy(qt, ft)
            rt = float(np.max(np.abs(ft[~pinned])))
            if et <= e - 1e-4 * alpha * slope or (abs(et - e) <= 1e-13 * (abs(e) + abs(et)) and rt < res):
                break
            alpha *= 0.5
        else:
            return STALLED, it, res
        near = shift == 0.0 and alpha == 1.0
        q[:] = qt
        if not list_still_valid(q, pk.ref, pk.radius, SKIN):
            if not pk.rebuild(q):
                return CAPACITY, it + 1, np.inf
        e = pk.evaluate(q, f)
    pinned, d = pk.free_pins(f)
    res = float(np.max(np.abs(f[~pinned])))
    return (CONVERGED if res <= tol_abs else MAX_STEPS), max_iter, res


def stability(q, pk: SparsePacking) -> bool:
    """The Hessian at a converged state positive definite, free particles and rattlers pinned
    (newton.stiffness_check's test)."""
    f = np.zeros(q.size)
    if not (list_still_valid(q, pk.ref, pk.radius, SKIN) or pk.rebuild(q)):
        return False
    pk.evaluate(q, f)
    pinned, d = pk.free_pins(np.zeros(q.size))
    mean = float(d[~pinned].mean())
    n = pk.radius.size
    rattler = pk.active & (d[0:2 * n:2] + d[1:2 * n:2] < RATTLER * mean)
    pinned[:-1] |= np.repeat(rattler, 2)
    pin(pk.pattern.rows, pk.pattern.cols, pk.pattern.slot, pinned, pk.data)
    mean = float(d[~pinned].mean())
    floor = 1e-13 * float(d.max())
    if pk.ldl.factor(pk.data, -SOFT_MODE * mean, floor):
        return True
    return pk.ldl.factor(pk.data, 0.0, floor)


def _bottom(q, k, scene) -> np.ndarray:
    out = np.zeros(scene.n_bottom)
    bottom_forces(q, k, scene.radius, scene.active, scene.bottom.astype(np.int64), out)
    return out / scene.f_in


def static_start(scene, k, f_in) -> np.ndarray:
    """Newton's start: the touching lattice compressed uniformly to carry the load, or, where the
    scene starts from a state solved under load (a disk file's), that state itself, md's start.
    Compressing a file's state once more put it past its equilibrium: on a 1,000-disk ``pack``
    file Newton failed in 60 iterations for every pattern, the file's own included, and md's
    state was reported with no static state beside it (benchmarks/pack_scene.py)."""
    if scene.loaded_start:
        return scene.q0.copy()
    return precompressed(scene.q0, scene.radius, k, f_in, scene.width, scene.n_bottom, 1.0)


def solve_large(scene, k, settings, md_dt: float):
    """One genome's (q, forces, alt_forces, info), the layout of protocol.solve_one's."""
    info = np.zeros(N_INFO)
    alt = np.full(scene.n_bottom, np.nan)
    f_in = scene.f_in
    floor = roundoff_floor(f_in, k, scene.radius, scene.n_bottom, scene.width, scene.q0[-1])
    tol_abs = max(settings.tol * f_in, floor)
    md_tol = max(tol_abs, 4.0 * floor)
    q = static_start(scene, k, f_in)
    pk = SparsePacking(scene, k)
    status, iters, res = newton(q, pk, tol_abs, settings.max_newton, max_step(scene.q0))
    stable = status == CONVERGED and stability(q, pk)
    if status == CONVERGED and not stable:
        status = SADDLE
    forces = _bottom(q, k, scene)
    failed = status not in (CONVERGED, SADDLE)
    # md, the paper's protocol itself, decides where the static path has a reason to be
    # doubted: it ended on a saddle or failed, or in a state whose contact network is not the
    # touching lattice's. There the order in which contacts opened and formed along the way, and
    # the inertia of the disks that moved, can decide the state: the unit-drag flow from the
    # touching lattice agreed with the static Newton on 105-disk rearranged states that md left
    # 0.04-0.09 F_i away (load 0.03 L), so it is no check of that. On a disk file's scene md
    # always decides: there a stable static state in the file's network was not md's in 2 of the
    # 14 patterns of a 1,000-disk pack file where both exist (by 1e-3 and 3e-2 F_i), and nothing
    # in the state (new or lost contacts, the largest move) told those two from the rest
    # (benchmarks/pack_scene.py)
    if settings.probe and (failed or status == SADDLE or scene.loaded_start or rearranged(scene, q)[0]):
        decided = _md_decides(scene, k, md_dt, md_tol, tol_abs, settings)
        if decided is not None:
            qm, res_m, it_m = decided
            iters += it_m
            fm = _bottom(qm, k, scene)
            differs = failed or status == SADDLE or np.max(np.abs(fm - forces)) > DIFF_TOL
            if differs and not failed:
                # a static state md does not reach: the default's own answer is in doubt
                info[I_DOUBT] = 1.0
                if status == CONVERGED:     # a second stable state: the static Newton's
                    info[I_MULTI] = 1.0
                    alt = forces
            if differs:
                # where the static Newton failed there is no other answer to doubt, but the
                # reported state is still md's
                info[I_BYMD] = 1.0
                q, forces, res, status, stable = qm, fm, res_m, CONVERGED, True
    info[I_STATUS] = status
    info[I_RESID] = res / f_in
    info[I_ITERS] = iters
    info[I_STABLE] = 1.0 if stable else 0.0
    info[I_PIVOT] = 1.0 if stable else 0.0
    info[I_NPAIRS] = pk.npairs
    return q, forces, alt, info


def _md_decides(scene, k, dt, md_tol, tol_abs, settings):
    """md's state from the touching lattice, polished and checked; None where md failed or
    ended on a saddle."""
    n = scene.n
    m = scene.n_dof
    cap = 12 * n + 16
    pairs = np.zeros((cap, 2), np.int64)
    cpair = np.zeros(cap)
    ref = np.zeros(m)
    f = np.zeros(m)
    q = scene.q0.copy()
    st_m, it_m, res_m, _ = md_decides(q, scene.mass, k, scene.radius, scene.active, scene.width, scene.fext, scene.f_in,
                                      dt, md_tol, settings.max_steps, pairs, cpair, ref, f)
    if st_m not in (CONVERGED, MAX_STEPS):
        return None
    pk = SparsePacking(scene, k)
    st, it, res = newton(q, pk, tol_abs, settings.max_newton)
    if st != CONVERGED or not stability(q, pk):
        return None
    return q, res, it_m + it
