"""Overdamped gradient flow, by linearly implicit Euler steps.

B dq/dt = F(q) with B a diagonal drag, one banded solve (K + B/h) dq = F per step and the step
h growing geometrically, so the path is followed closely while the contacts form and the last
steps are Newton steps. Two uses (granforce.dem.relax.protocol):

* from the touching lattice with unit drag (``FIRST_STEP``, ``GROWTH``): the inertia-free
  limit of the paper's damped dynamics, a second opinion on every state;
* from a late state of md with md's own drag (mass times ``DRAG``): md's creep. Once md's
  residual is small its motion is v = F / (DRAG m), which this follows in tens of steps where
  md's explicit steps take tens of thousands.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.geometry.contacts import list_still_valid
from granforce.dem.forces import forces_energy_stiffness
from granforce.dem.jit import kernel
from granforce.dem.linalg.banded import band_cholesky, band_solve
from granforce.dem.status import CONVERGED, MAX_STEPS, NEED_REBUILD, NEED_WIDER, NON_FINITE

FIRST_STEP = 1.0   # h of the first step (units of the unit-drag time)
GROWTH = 1.5       # h grows by this factor per accepted step
MAX_FLOW_STEPS = 400


@kernel
def gradient_flow(q, k, radius, active, pairs, cpair, npairs, ref, skin, width, fext, tol_abs, drag, first_step,
                  growth, band, work, f, dq):
    """Follow the flow in place on q until the residual is below tol_abs; ``drag`` holds B's
    diagonal. Returns (status, steps); NEED_WIDER / NEED_REBUILD ask the caller for a new
    band / list."""
    m = q.size
    nb = band.shape[1]
    h = first_step
    for s in range(MAX_FLOW_STEPS):
        energy, need = forces_energy_stiffness(q, k, radius, active, pairs, cpair, npairs, width, fext, f, band)
        res = 0.0
        for a in range(m):
            res = max(res, abs(f[a]))
        if not np.isfinite(res):
            return NON_FINITE, s
        if res < tol_abs:
            return CONVERGED, s
        if need:
            return NEED_WIDER, s
        for a in range(m):
            for t in range(nb):
                work[a, t] = band[a, t]
            work[a, 0] += drag[a] / h
        if band_cholesky(work, 0.0, 0.0) >= 0:
            h *= 0.25  # negative curvature stronger than B/h: a shorter step is still a descent
            continue
        for a in range(m):
            dq[a] = f[a]
        band_solve(work, dq)
        for a in range(m):
            q[a] += dq[a]
        h *= growth
        if not list_still_valid(q, ref, radius, skin):
            return NEED_REBUILD, s + 1
    return MAX_STEPS, MAX_FLOW_STEPS
