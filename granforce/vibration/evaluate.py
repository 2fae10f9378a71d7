"""One compiled call per design for searches: static state from the lattice, then the linear
gains at every frequency, with nothing in Python between (a search evaluates designs by the
hundred thousand; the per-call overhead of the two-step API is a third of the cost)."""
from __future__ import annotations

import numpy as np

from granforce.dem import status as st
from granforce.dem.jit import kernel
from granforce.dem.periodic.scene import VibScene
from granforce.dem.periodic.static import HANDOVER, MAX_FIRE, MAX_NEWTON, TOL, static_kernel
from granforce.vibration.linear import dynamic_terms, response_kernel
from granforce.vibration.md import DT_RATIO


@kernel
def evaluate_kernel(q0, n, diameter, lx, ly, tenths, rule, reach, slot, drives, diags, outputs, gains):
    """gains (F, O, 4) of one design; returns (status, residual). nan gains unless converged."""
    q = q0.copy()
    k = tenths / 10.0
    # np.int64: a module constant is a literal to Numba, and each compiles a version of its own
    status, res, contacts, nf, nn = static_kernel(q, n, diameter, lx, ly, k, tenths, rule, reach, slot, HANDOVER, TOL,
                                                  np.int64(MAX_FIRE), np.int64(MAX_NEWTON))
    if status != st.CONVERGED:
        gains[:, :, :] = np.nan
        return status, res
    if not response_kernel(q, n, diameter, lx, ly, k, tenths, rule, reach, slot, drives, diags, outputs, gains):
        return st.CAPACITY, res
    return status, res


class LinearEvaluator:
    """Gains of many designs at fixed frequencies and outputs by the linear response
    (``discrete=True``: of the authors' integrator, the ``verlet`` method)."""

    def __init__(self, scene: VibScene, omegas, outputs, drag: float = 1.0, discrete: bool = False):
        self.scene = scene
        self.omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
        self.outputs = np.atleast_1d(np.asarray(outputs, dtype=np.int64))
        self.diags = dynamic_terms(self.omegas, float(drag), scene.diameter / DT_RATIO if discrete else None)

    def __call__(self, tenths: np.ndarray, drives: np.ndarray):
        """(gains (F, O, 4), status, residual) for tenths (n,) int64 and drives [source, in1, in2]."""
        s = self.scene
        gains = np.empty((self.omegas.size, self.outputs.size, 4))
        status, res = evaluate_kernel(s.q0, s.n, s.diameter, s.lx, s.ly, tenths, s.pair_rule, s.reach, s.slot, drives,
                                      self.diags, self.outputs, gains)
        return gains, int(status), float(res)
