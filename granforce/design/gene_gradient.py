"""The gradient design of continuous genes (docs/gates.md, "Gradient design"): bounded
quasi-Newton (scipy's L-BFGS-B) on the adjoint's gradient, restarted until the budget is spent.

The landscape is smooth only between contact changes: where a size gene opens or closes a
contact the gradient jumps, and a floored Welch output is flat. So each local run is short
(``local`` evaluations), and each restart starts either from a random design or, with
probability ``kick``, from the best so far moved by a normal step of ``sigma`` of each gene's
range (a basin hop). Every evaluation is one design: all its input cases solved and their
adjoints taken, the same unit as an AFPO evaluation.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
from scipy.optimize import minimize

from granforce.search.stop import checkpoint

LOCAL = 60
KICK = 0.5
SIGMA = 0.1
INFEASIBLE = 1e3    # what L-BFGS-B minimises at an infeasible design: far worse than any value


@dataclass
class GeneTrace:
    """Every design a run evaluated, in order (its evaluation count is its index + 1)."""

    genes: list = field(default_factory=list)
    values: list = field(default_factory=list)
    feasible: list = field(default_factory=list)
    restarts: int = 0

    @property
    def evaluations(self) -> int:
        return len(self.genes)

    def best(self) -> Optional[int]:
        """The index of the best feasible design (the first of equal ones), or None."""
        v = np.where(np.array(self.feasible, bool), np.array(self.values, float), -np.inf)
        if not np.isfinite(v).any():
            return None
        return int(np.argmax(v))


def gradient_design(problem, budget: int, rng: np.random.Generator, objective: int = 0, local: int = LOCAL,
                    kick: float = KICK, sigma: float = SIGMA,
                    progress: Optional[Callable[[GeneTrace], None]] = None) -> GeneTrace:
    """Maximise ``problem``'s objective ``objective`` over its genes in ``budget`` evaluations."""
    space = problem.space
    lo, span = space.lower, space.upper - space.lower
    trace = GeneTrace()
    best_u = None
    best_value = -np.inf

    def fun(u):
        nonlocal best_u, best_value
        checkpoint()
        genes = lo + np.clip(u, 0.0, 1.0) * span
        value, grad, ok = problem.value_and_gradient(genes, objective)
        trace.genes.append(genes)
        trace.values.append(value if ok else np.nan)
        trace.feasible.append(bool(ok))
        if progress is not None:
            progress(trace)
        if not ok:
            return INFEASIBLE, np.zeros_like(u)
        if value > best_value:
            best_value, best_u = value, u.copy()
        return -value, -grad * span

    while trace.evaluations < budget:
        if best_u is not None and rng.random() < kick:
            start = np.clip(best_u + sigma * rng.standard_normal(space.size), 0.0, 1.0)
        else:
            start = rng.random(space.size)
        trace.restarts += 1
        minimize(fun, start, jac=True, method="L-BFGS-B", bounds=[(0.0, 1.0)] * space.size,
                 options={"maxfun": min(local, budget - trace.evaluations), "ftol": 1e-12, "gtol": 1e-10})
    del trace.genes[budget:], trace.values[budget:], trace.feasible[budget:]
    return trace
