"""A file scene's packing switched to a pattern in place, frictionless (issue 34, item 4).

A disk file holds a packing jammed under its load with the file's own pattern (its stiffness
column, else every disk soft). What that packing becomes when its pattern is switched in place
is a quasi-static path in the stiffness: from the start state (the file's positions relaxed by
the sparse static Newton of granforce.dem.static.large with the file's own k, once, reusable),
every particle's k moves linearly to the target's, k(s) = k_from + s (k_to - k_from), s 0 to 1,
and the packing follows it as a sequence of static solves, each from the one before.

The steps are chosen adaptively: first the whole change in one Newton solve; a step is taken
where its Newton converges, its state is stable (the Hessian positive definite,
large.stability) and it keeps the contact network of the step before (no contact carrying
more than ``NETWORK_TOL`` F_i opened or closed). A step that fails is shortened, from the state
before it: one whose Newton converged but changed the network ends just before its first
changed contact opens or closes (_shortened), any other is halved, down to 2^-``MAX_DEPTH`` of
the path; after a step is taken the next one doubles again. Why the network: a continuous
path opens a contact only after its force has gone to zero, so over a short enough step it
carries little force at the step's start; a
converged, stable Newton state reached through a contact that carried real force may be
another branch, a jump the packing does not make quasi-statically. At the finest step a
converged, stable state is taken even where a contact changed (the change is then continuous
at that resolution); where even the finest step ends on no minimum (twice: a step shortened
to an event can come under the finest where nothing failed), the path has a snap there
(an instability, where the packing moves dynamically), and md (granforce.dem.relax.protocol.
md_decides' protocol, the paper's damped dynamics, its creep on the sparse Hessian:
granforce.dem.static.sparse_flow) takes that step from the last good state, polished by the
Newton and checked stable, and the result says so (``md``).

Where the target has one stable state and nothing snaps, the end state is the target's static
state reached from the file's: the same as md from the file's positions wherever md ends in that
state (tests/test_file_in_place.py). It costs a few Newton iterations, not md's 1-6 s
(benchmarks/pack_scene.py, docs/scenes.md "Solvers").
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np

from granforce.dem.geometry.contacts import SKIN, list_still_valid
from granforce.dem.forces import bottom_forces, pair_constants
from granforce.dem.relax.md import md_timestep
from granforce.dem.relax.protocol import roundoff_floor
from granforce.dem.scene import Scene
from granforce.dem.static.large import SparsePacking, max_step, newton, stability
from granforce.dem.static.sparse_flow import md_decides_sparse
from granforce.dem.status import CONVERGED, SADDLE

MAX_DEPTH = 5          # halvings of a step: down to 1/32 of the stiffness change
# a try's Newton iterations: a step on the path converges in 3-7 from the state before (1,000
# disks); one that has not in 15 is past a snap, where 60 more did not either (its residual
# stalls at 1e-6-1e-4 F_i: the branch has ended), and is halved instead
TRY_NEWTON = 15
NETWORK_TOL = 1e-3     # x F_i: a contact carrying more than this at a step's end that opens or closes is a change
TOL = 1e-12            # residual / F_i, the solver's default (granforce.dem.solve.SolverSettings.tol)
MAX_NEWTON = 60
EVENT_AIM = 0.9        # a step shortened to a change ends this fraction of the way to it (_shortened)
EVENT_FLOOR = 1.0 / 64.0
MD_MAX_STEPS = 2_000_000


@dataclass(frozen=True, eq=False)
class FileStart:
    """The state a file scene's switches start from: its positions relaxed under its load with
    the pattern ``k`` (the file's own by default)."""
    k: np.ndarray          # (n,) the start's per-particle stiffness
    q: np.ndarray          # (2n+1,) its state
    status: int            # granforce.dem.status code of its Newton
    residual: float        # max |force| / F_i
    stable: bool
    forces: np.ndarray     # F_o,p / F_i of the bottom disks
    tol: float             # the residual tolerance / F_i it was solved to
    # per thread, the candidate list, Hessian pattern and symbolic factorisation at q that every
    # switch from here starts on (_Packing.at_start): a fifth of a one-step switch at 1,000 disks
    lists: dict = field(default_factory=dict, repr=False, compare=False)

    def __getstate__(self):   # a factorisation does not pickle: another process builds its own
        return {**self.__dict__, "lists": {}}


@dataclass(frozen=True, eq=False)
class FileSwitch:
    """One pattern's in-place state (module doc)."""
    q: np.ndarray          # (2n+1,) the end state
    forces: np.ndarray     # F_o,p / F_i of the bottom disks
    status: int            # CONVERGED where the end state is a converged minimum
    residual: float        # max |force| / F_i at the end
    stable: bool
    steps: int             # the static solves taken (1: the whole change at once)
    tries: int             # static solves tried, the rejected ones included
    depth: int             # the finest step taken: -log2 of its share of the path, rounded up (0: one step)
    md: bool               # md took a step where even the finest step ended on no minimum
    md_steps: int          # md's time steps, all its steps together
    iterations: int        # Newton iterations, every try's together
    changed: int           # force-carrying contacts opened or closed, start to end

    @property
    def converged(self) -> bool:
        return self.status == CONVERGED

    @property
    def split(self) -> bool:
        return self.steps > 1 or self.md


def tolerance(scene: Scene, k: np.ndarray, tol: float) -> float:
    """The absolute residual tolerance: tol F_i, not under what double precision resolves."""
    floor = roundoff_floor(scene.f_in, k, scene.radius, scene.n_bottom, scene.width, scene.q0[-1])
    return max(tol * scene.f_in, floor)


def floor_forces(scene: Scene, k: np.ndarray, q: np.ndarray) -> np.ndarray:
    out = np.zeros(scene.n_bottom)
    bottom_forces(q, k, scene.radius, scene.active, scene.bottom.astype(np.int64), out)
    return out / scene.f_in


def network(scene: Scene, pk: SparsePacking, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(keys, forces): every closed contact of q, a pair (i, j) keyed i (n + 4) + j, a disk's
    wall w (0 left, 1 right, 2 floor, 3 top) i (n + 4) + n + w, sorted; its Hertz force. The
    candidate list holds every overlapping pair (its skin), so this is O(n)."""
    n, r = scene.n, scene.radius
    p = pk.pairs[:pk.npairs]
    i, j = p[:, 0], p[:, 1]
    x, y = q[0:2 * n:2], q[1:2 * n:2]
    d = r[i] + r[j] - np.hypot(x[j] - x[i], y[j] - y[i])
    closed = d > 0.0
    keys = [np.minimum(i, j)[closed] * (n + 4) + np.maximum(i, j)[closed]]
    forces = [pk.cpair[:pk.npairs][closed] * d[closed] ** 1.5]
    kw = pk.k * np.sqrt(r)
    for w, dw in enumerate((r - x, x + r - scene.width, r - y, y + r - q[2 * n])):
        touch = (dw > 0.0) & scene.active
        keys.append(np.flatnonzero(touch) * (n + 4) + n + w)
        forces.append(kw[touch] * dw[touch] ** 1.5)
    keys, forces = np.concatenate(keys), np.concatenate(forces)
    order = np.argsort(keys)
    return keys[order], forces[order]


def changed_keys(before, after, tol_force: float) -> np.ndarray:
    """The keys of the contacts closed at one end and open at the other that carry more than
    tol_force at the end where they are closed."""
    (kb, fb), (ka, fa) = before, after
    lost = ~np.isin(kb, ka, assume_unique=True) & (fb > tol_force)
    gained = ~np.isin(ka, kb, assume_unique=True) & (fa > tol_force)
    return np.concatenate([kb[lost], ka[gained]])


def network_changes(before, after, tol_force: float) -> int:
    """How many contacts changed_keys lists."""
    return int(changed_keys(before, after, tol_force).size)


def overlaps(scene: Scene, q: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """The overlap (negative: the gap) at q of each contact key of ``network``."""
    n, r = scene.n, scene.radius
    i, rest = np.divmod(keys, n + 4)
    x, y = q[0:2 * n:2], q[1:2 * n:2]
    pair = rest < n
    j = np.where(pair, rest, 0)
    wall = np.where(pair, 0, rest - n)
    to_wall = np.choose(wall, (r[i] - x[i], x[i] + r[i] - scene.width, r[i] - y[i], y[i] + r[i] - q[2 * n]))
    return np.where(pair, r[i] + r[j] - np.hypot(x[j] - x[i], y[j] - y[i]), to_wall)


def first_event(scene: Scene, q_from: np.ndarray, q_to: np.ndarray, keys: np.ndarray) -> float:
    """The fraction of the move q_from -> q_to at which the first of the contacts ``keys``
    opens or closes, its overlap interpolated linearly between the two (1.0 where none
    crosses zero in between)."""
    d0, d1 = overlaps(scene, q_from, keys), overlaps(scene, q_to, keys)
    crossing = (d0 > 0.0) != (d1 > 0.0)
    if not crossing.any():
        return 1.0
    return float(np.min(d0[crossing] / (d0[crossing] - d1[crossing])))


class _Packing:
    """One candidate list and Hessian pattern, carried from step to step: a step changes k, not
    the geometry, so only the pair constants are new (the symbolic factorisation is kept)."""

    def __init__(self, scene: Scene, k, q):
        self.pk = SparsePacking(scene, np.array(k, dtype=float))
        self.pk.rebuild(q)

    @classmethod
    def at_start(cls, scene: Scene, start: FileStart) -> "_Packing":
        """A packing at the start's state and k: its list, pattern and symbolic factorisation
        those of the last switch from ``start`` in this thread (a switch runs to its end before
        the next one starts in a thread, and refactors every value it solves with), else new."""
        kept = start.lists.get(threading.get_ident())
        if kept is None:
            packing = cls(scene, start.k, start.q)
            pk = packing.pk
            start.lists[threading.get_ident()] = (pk.npairs, pk.pairs.copy(), pk.cpair.copy(), pk.ref.copy(),
                                                  pk.pattern, pk.ldl)
            return packing
        packing = cls.__new__(cls)
        pk = packing.pk = SparsePacking(scene, np.array(start.k, dtype=float))
        npairs, pairs, cpair, ref, pattern, ldl = kept
        pk.npairs, pk.pattern, pk.ldl = npairs, pattern, ldl
        pk.pairs[:], pk.cpair[:], pk.ref[:] = pairs, cpair, ref
        pk.data = np.zeros(pattern.indices.size)
        return packing

    def cover(self, q):
        """The candidate list rebuilt where it no longer covers q (a rejected try moved it)."""
        if not list_still_valid(q, self.pk.ref, self.pk.radius, SKIN):
            self.pk.rebuild(q)

    def set_k(self, k):
        pk = self.pk
        pk.k = k
        pair_constants(k, pk.radius, pk.pairs, pk.npairs, pk.cpair)

    def newton(self, q, k, tol_abs, cap, max_newton=MAX_NEWTON):
        """Newton from q (in place) at k, its state's stability not yet tested: (status,
        iterations, residual)."""
        self.set_k(k)
        return newton(q, self.pk, tol_abs, max_newton, cap)

    def stable(self, q, status) -> tuple[int, bool]:
        """(status, stable) of a Newton's end: SADDLE where it converged on no minimum."""
        stable = status == CONVERGED and stability(q, self.pk)
        return (SADDLE if status == CONVERGED and not stable else status), stable

    def solve(self, q, k, tol_abs, cap, max_newton=MAX_NEWTON):
        """Newton from q (in place) at k: (status, iterations, residual, stable)."""
        status, it, res = self.newton(q, k, tol_abs, cap, max_newton)
        status, stable = self.stable(q, status)
        return status, it, res, stable


def file_start(scene: Scene, k: np.ndarray | None = None, tol: float = TOL) -> FileStart:
    """The start of every switch of ``scene`` (a file's, loaded_start): its positions relaxed by
    the static Newton under its load with ``k`` (default the file's own pattern, all soft)."""
    k = scene.stiffness(np.zeros(scene.n, np.uint8)).astype(float) if k is None else np.asarray(k, dtype=float)
    q = scene.q0.copy()
    packing = _Packing(scene, k, q)
    status, _, res, stable = packing.solve(q, k, tolerance(scene, k, tol), max_step(scene.q0))
    return FileStart(k, q, int(status), float(res / scene.f_in), bool(stable), floor_forces(scene, k, q), float(tol))


def _md_step(scene: Scene, q, k, tol_abs, packing: _Packing):
    """md from q (the last good state) at k, polished by the Newton: (state or None, md steps,
    Newton iterations, residual). md_decides' protocol with its creep on the sparse Hessian
    (sparse_flow): on a disordered packing the band creep was four fifths of a snap's solve."""
    qm = q.copy()
    floor = tolerance(scene, k, 0.0)
    packing.set_k(k)
    _, steps, _ = md_decides_sparse(qm, packing.pk, scene.mass, scene.f_in,
                                    md_timestep(max(scene.k_ratio, float(k.max()))), max(tol_abs, 4.0 * floor),
                                    MD_MAX_STEPS)
    if not np.all(np.isfinite(qm)):
        return None, steps, 0, np.inf
    packing.pk.rebuild(qm)
    st, it, res, stable = packing.solve(qm, k, tol_abs, max_step(scene.q0))
    return (qm if st == CONVERGED else None), steps, it, res


def _shortened(scene: Scene, q, trial, changed: np.ndarray | None) -> float:
    """The factor a rejected try's step is multiplied by: a half, or less where a converged try
    that changed the network saw its first change early. The next try then ends EVENT_AIM of
    the way to where that contact's overlap crosses zero (linearly between the two states):
    there it still carries a fraction of its force, the step after it crosses with less, and
    within two or three such steps under the network's tolerance. Halving alone spent a
    rejected try on every level down to an early change. Any other failure is halved."""
    if changed is None or changed.size == 0:
        return 0.5
    t = first_event(scene, q, trial, changed)
    return min(max(EVENT_AIM * t, EVENT_FLOOR), 0.5)


def switch_file_state(scene: Scene, start: FileStart, k_to, tol: float | None = None, max_depth: int = MAX_DEPTH,
                      network_tol: float = NETWORK_TOL, md: bool = True, max_newton: int = TRY_NEWTON,
                      trace: list | None = None, events: bool = True) -> FileSwitch:
    """The state of the per-particle stiffness ``k_to`` (units of k_soft) as ``start``'s packing
    switched to it in place (module doc). ``tol``: the residual / F_i (default the start's);
    ``max_depth``: the finest step, 2^-max_depth of the path, under which a change is taken and a
    second failure goes to md; ``network_tol``: x F_i, the force above which an
    opened or closed contact rejects a step; ``md``: let md take a step the finest Newton step
    cannot (False: report the failure); ``max_newton``: a try's Newton iterations; ``trace``: a
    list that receives (s from, s to, status, iterations, residual / F_i, contacts changed) of
    every try; ``events``: a step that changed the network early shortened to just before its
    first change, halved at most (_shortened; False: halved)."""
    k_from = start.k
    k_to = np.asarray(k_to, dtype=float)
    tol = start.tol if tol is None else float(tol)
    cap = max_step(scene.q0)
    tol_force = network_tol * scene.f_in
    q = start.q.copy()
    packing = _Packing.at_start(scene, start)
    net0 = net = network(scene, packing.pk, q)
    lo, h = 0.0, 1.0
    steps = tries = depth = iterations = md_steps = 0
    used_md = failed = False
    status, res, stable = CONVERGED, start.residual * scene.f_in, start.stable
    finest = 0.5 ** max_depth
    while lo < 1.0:
        h = min(h, 1.0 - lo)
        hi = lo + h if h < 1.0 - lo else 1.0
        # the path's own k at the end, not k_from + (k_to - k_from) rounded: the end is k_to exactly
        k = k_to if hi == 1.0 else k_from + (k_to - k_from) * hi
        tol_abs = tolerance(scene, k, tol)
        trial = q.copy()
        st, it, r = packing.newton(trial, k, tol_abs, cap, max_newton)
        tries += 1
        iterations += it
        level = int(np.ceil(-np.log2(h) - 1e-9))
        coarse = h > finest * (1.0 + 1e-9)
        net_trial = network(scene, packing.pk, trial) if st == CONVERGED else None
        changed = changed_keys(net, net_trial, tol_force) if st == CONVERGED else None
        changes = changed.size if changed is not None else -1
        if coarse and changes > 0:
            ok = False   # shortened whatever its stability: the test's two factorisations are spared
        else:
            st, ok = packing.stable(trial, st)
            changes = changes if ok else -1
        if trace is not None:
            trace.append((lo, hi, st, it, r / scene.f_in, changes))
        no_minimum = not ok and changes < 0
        # a shortened step can come under the finest without the path having failed there: md,
        # the most expensive step by far, waits for a second failure (halving came to two)
        if not ok and (coarse or (events and no_minimum and not failed)):
            # shorten the step from the same state; the candidate list follows q back
            h *= _shortened(scene, q, trial, changed if changes > 0 else None) if events else 0.5
            failed = no_minimum
            packing.cover(q)
            continue
        if not ok:
            if not md:
                q, status, res, stable = trial, st, r, False
                break
            qm, used, it_m, r_m = _md_step(scene, q, k, tol_abs, packing)
            used_md, md_steps, iterations = True, md_steps + used, iterations + it_m
            if qm is None:
                q, status, res, stable = q, st, r, False
                break
            trial, r, net_trial = qm, r_m, network(scene, packing.pk, qm)
        q, res, status, stable = trial, r, CONVERGED, True
        net = net_trial
        steps += 1
        depth = max(depth, level)
        lo = hi
        h = min(1.0, 2.0 * h)   # a step taken: try twice as far next
        failed = False
    return FileSwitch(q, floor_forces(scene, k_to, q), int(status), float(res / scene.f_in), bool(stable), steps,
                      tries, depth, used_md, md_steps, iterations, network_changes(net0, net, tol_force))


def switch_file_patterns(scene: Scene, genomes, start: FileStart | None = None, **options) -> tuple:
    """FileSwitch of each genome (a string, a list of them or a (g, n) array) of a file scene,
    every one from the same ``start`` (default file_start(scene)); ``options`` as
    switch_file_state's."""
    from granforce.dem.solve import as_genome_matrix

    g = as_genome_matrix(genomes, scene.n)
    start = file_start(scene) if start is None else start
    return tuple(switch_file_state(scene, start, scene.stiffness(row).astype(float), **options) for row in g)


def file_in_place(scene: Scene, genomes, start: FileStart | None = None, **options):
    """granforce.dem.solve.solve's SolveResult for the in-place protocol: each genome's state is
    the file's packing switched to it in place (switch_file_patterns). ``decided_by_md`` says
    where md took a step; ``doubt`` and ``multistable`` stay False (no second state is looked
    for); ``iterations`` counts Newton iterations and md steps."""
    from granforce.dem.geometry.rearranged import rearranged
    from granforce.dem.solve import SolveResult, as_genome_matrix, overlap_max

    g = as_genome_matrix(genomes, scene.n)
    rows = switch_file_patterns(scene, g, start, **options)
    q = np.array([r.q for r in rows]).reshape(len(rows), scene.n_dof)
    flag = np.zeros(len(rows), bool)
    return SolveResult(
        genomes=g, q=q, forces=np.array([r.forces for r in rows]).reshape(len(rows), scene.n_bottom),
        alt_forces=np.full((len(rows), scene.n_bottom), np.nan),
        status=np.array([r.status for r in rows], np.int64), residual=np.array([r.residual for r in rows]),
        iterations=np.array([r.iterations + r.md_steps for r in rows], np.int64),
        stable=np.array([r.stable for r in rows], bool), multistable=flag, doubt=flag.copy(),
        decided_by_md=np.array([r.md for r in rows], bool), rearranged=rearranged(scene, q), load=scene.load,
        f_in=scene.f_in, overlap_max=overlap_max(scene, q))
