"""The gradient design's physics on a composed scene with friction (granforce.design.gradient):
each pattern relaxed along its path as the searches relax it
(granforce.design.problems.composed_friction), and the first-order model of its floor-force
objective through the final state's sticking tangent
(granforce.design.sensitivity.composed_friction).

A frictional state is its path's: its springs carry the relaxation's history, so the run file's
``gradient/q`` (positions alone) cannot rebuild it. A resumed run relaxes the current pattern
again instead; the relaxation is deterministic (its nudges seeded), so the state, and the model
made from it, are the ones the step was made with (the stored q is checked against it).
"""
from __future__ import annotations

import numpy as np

from granforce.design.gradient import LinearModel


class FrictionalPhysics:
    def __init__(self, problem):
        self.prob = problem
        self.spec = problem.specs[problem.primary]

    def solve(self, genome: np.ndarray):
        """(objectives row, valued, the relaxation: granforce.dem.composed.friction's run)."""
        run = self.prob.relax(genome)
        values, why = self.prob.values(genome, run=run)
        if why:
            self.prob.reasons[np.asarray(genome, np.uint8).tobytes()] = why
        return values, why == 0, run

    def model(self, genome: np.ndarray, run) -> LinearModel | None:
        """dO/dk of the force objective at the run's final state; None where the derivative is
        not defined (a contact at the Coulomb limit, a singular tangent: the moves then go in a
        random order, as at a frictionless state with no model)."""
        from granforce.design.sensitivity.composed_friction import composed_frictional_sensitivity

        s = composed_frictional_sensitivity(run, self.spec)
        if s.reason:
            return None
        return LinearModel(np.array([s.value]), np.nan_to_num(s.dk)[None, :])   # a rattler's modulus enters nothing

    def stored(self, run) -> np.ndarray:
        return run.stages[-1].state.q

    def restored(self, genome: np.ndarray, q):
        run = self.prob.relax(genome)
        if not np.array_equal(run.stages[-1].state.q, q):
            raise RuntimeError("the current pattern's relaxation is not the one the run file stored")
        return run
