"""md's creep (protocol.md_decides) with its implicit steps on the sparse Hessian, for packings
too disordered for the band.

md_decides runs md until its residual is CREEP_FROM F_i and then follows md's creep limit,
B dq/dt = F with B = DRAG m, by linearly implicit Euler steps (relax.flow.gradient_flow), each one
Cholesky of (K + B/h) in its band. The paper's lattice numbered row by row has a band of a few
disks; a disordered 1,000-disk ``pack`` file's is about 150 unknowns whatever its numbering
(docs/scenes.md), so that one band Cholesky costs ~2e7 flops and the creep of an in-place snap
took 4.6 of a 5.6 s solve. The same steps here factor the candidate list's sparse Hessian
(large.SparsePacking, its sparse_ldl factorisation with a fill-reducing order, kept while the
list is): the same h schedule, the same test of a step (a factorisation that fails, one whose
matrix is not positive definite, shortens h by 4), the same tolerance and the same list
rebuilds (h starts again at ``first_step`` on each new list, as the band flow's does). Only the
order of the round-off differs, so it ends in md_decides' state to the solver's tolerance
(tests/test_sparse_creep.py).

Used by the in-place path alone (granforce.dem.static.continuation); md_decides itself, which the
paper's 23-disk results come from, is unchanged.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.geometry.contacts import SKIN, list_still_valid
from granforce.dem.relax.flow import MAX_FLOW_STEPS
from granforce.dem.relax.md import DRAG, md_relax
from granforce.dem.relax.protocol import CREEP_FIRST_STEP, CREEP_FROM, CREEP_GROWTH
from granforce.dem.status import CAPACITY, CONVERGED, MAX_STEPS, NEED_REBUILD, NON_FINITE

MAX_LISTS = 50   # protocol._flow's: the candidate lists one flow may build


def diagonal_slots(pattern) -> np.ndarray:
    """(m,) where each coordinate's diagonal entry sits in the pattern's data array."""
    n = (pattern.size - 1) // 2
    slots = np.empty(pattern.size, np.int64)
    slots[0:2 * n:2] = pattern.slot[0:3 * n:3]
    slots[1:2 * n:2] = pattern.slot[2:3 * n:3]
    slots[2 * n] = pattern.slot[pattern.slot.size - 1]
    return slots


def _flow_on_list(q, pk, tol_abs, drag, first_step, growth, f):
    """gradient_flow's steps on pk's candidate list, in place on q: (status, steps)."""
    h = first_step
    for s in range(MAX_FLOW_STEPS):
        pk.evaluate(q, f)   # may widen the pattern (a disk reaching the top wall): slots after it
        res = float(np.max(np.abs(f)))
        if not np.isfinite(res):
            return NON_FINITE, s
        if res < tol_abs:
            return CONVERGED, s
        matrix = pk.data.copy()
        matrix[diagonal_slots(pk.pattern)] += drag / h
        if not pk.ldl.factor(matrix, 0.0, 0.0):
            h *= 0.25   # negative curvature stronger than B/h: a shorter step is still a descent
            continue
        q += pk.ldl.solve(f)
        h *= growth
        if not list_still_valid(q, pk.ref, pk.radius, SKIN):
            return NEED_REBUILD, s + 1
    return MAX_STEPS, MAX_FLOW_STEPS


def creep_flow(q, pk, tol_abs: float, drag: np.ndarray, first_step: float, growth: float):
    """The gradient flow B dq/dt = F (B = diag(drag)) in place on q to the residual tol_abs, on
    fresh candidate lists of pk (a large.SparsePacking at the flow's k): protocol._flow's
    (status, steps)."""
    f = np.zeros(q.size)
    if not pk.rebuild(q):
        return CAPACITY, 0
    total = 0
    for _ in range(MAX_LISTS):
        status, steps = _flow_on_list(q, pk, tol_abs, drag, first_step, growth, f)
        total += steps
        if status != NEED_REBUILD:
            return status, total
        if not pk.rebuild(q):
            return CAPACITY, total
    return MAX_STEPS, total


def md_decides_sparse(q, pk, mass, f_in: float, dt: float, md_tol: float, max_steps: int):
    """protocol.md_decides with its creep on the sparse Hessian: md (the same numba kernel) to
    CREEP_FROM F_i, the creep flow to md_tol, and where the creep does not converge md from the
    same start to the end instead. In place on q; pk a large.SparsePacking at md's k. Returns
    (status, md and creep steps, residual)."""
    m = q.size
    n = pk.radius.size
    cap = 12 * n + 16
    pairs, cpair, ref, f = np.zeros((cap, 2), np.int64), np.zeros(cap), np.zeros(m), np.zeros(m)
    q_start = q.copy()
    md = (mass, pk.k, pk.radius, pk.active, pairs, cpair, ref, SKIN, pk.width, pk.fext, dt, DRAG)
    status, steps, res, _ = md_relax(q, *md, max(md_tol, CREEP_FROM * f_in), max_steps, f)
    if status != CONVERGED or res <= md_tol:
        return status, steps, res
    st_creep, creep_steps = creep_flow(q, pk, md_tol, DRAG * mass, CREEP_FIRST_STEP, CREEP_GROWTH)
    steps += creep_steps
    if st_creep == CONVERGED:
        pk.rebuild(q)
        pk.energy(q, f)
        return CONVERGED, steps, float(np.max(np.abs(f)))
    q[:] = q_start
    status, more, res, _ = md_relax(q, *md, md_tol, max_steps, f)
    return status, steps + more, res
