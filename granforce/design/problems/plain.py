"""What a search asks of a problem (granforce.search.problem.Problem) that is not the soft/stiff
patterns (a vibration gate, a friction scene): single-objective in AFPO's sense (no flips front,
no value bounds), a value missing wherever the evaluation failed."""
from __future__ import annotations

import numpy as np

# Why an evaluated pattern has no value, as the run file's archive/reason stores it
# (docs/afpo.md): a search excludes both, and reports them apart.
VALUED, NOT_CONVERGED, REARRANGED = 0, 1, 2
EXCLUDED_REASONS = {NOT_CONVERGED: "not converged", REARRANGED: "rearranged inside a slope's range"}


def reason_codes(problem, genomes: np.ndarray, converged: np.ndarray) -> np.ndarray:
    """A code of EXCLUDED_REASONS for every row (VALUED where converged): what the problem
    recorded for the pattern (its ``reasons``, genome bytes -> code), else NOT_CONVERGED."""
    known = getattr(problem, "reasons", {})
    return np.array([VALUED if ok else known.get(np.asarray(g, np.uint8).tobytes(), NOT_CONVERGED)
                     for g, ok in zip(genomes, converged)], dtype=np.uint8)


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
