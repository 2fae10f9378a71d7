"""What a search asks of a problem (granforce.search.problem.Problem) that is not the soft/stiff
patterns (a vibration gate, a friction scene): single-objective in AFPO's sense (no flips front,
no value bounds), a value missing wherever the evaluation failed."""
from __future__ import annotations

import numpy as np


class PlainProblem:
    """Mixin: the parts every such problem shares. A subclass has ``n``, ``maximize``,
    ``evaluator`` and ``constraints`` (what Afpo samples and mutates within)."""

    @property
    def bi_objective(self) -> bool:
        return False

    @property
    def bound_limits(self) -> list:
        return []

    def feasible(self, values: np.ndarray) -> np.ndarray:
        return ~np.isnan(np.atleast_2d(values)).any(axis=1)

    def afpo(self, population: int, rng, rate: float):
        from granforce.search.afpo import Afpo

        return Afpo(self.n, population, self.maximize, self.evaluator, rng, rate, constraints=self.constraints)
