"""The gradient design of continuous genes (docs/gates.md, "Gradient design"): bounded
quasi-Newton (scipy's L-BFGS-B) on the adjoint's gradient, restarted until the budget is spent.

The landscape is smooth only between contact changes: where a size gene opens or closes a
contact the gradient jumps, and a floored Welch output is flat. So each local run is short
(``local`` evaluations), and each restart starts either from a random design or, with
probability ``kick``, from the best so far moved by a normal step of ``sigma`` of each gene's
range (a basin hop). Every evaluation is one design: all its input cases solved and their
adjoints taken, the same unit as an AFPO evaluation.

The search runs on u in [0, 1] per gene. A stiffness gene whose range spans a factor of
``LOG_FROM`` or more is mapped logarithmically (k = k_min (k_max / k_min)^u), an expansion
linearly: a contact's force goes as k, and what decides a gate is how the stiffnesses compare,
not their differences. Uniform in k, a random start lands below 1.5 k_soft one time in 20 on
Welch et al.'s range [0.5, 10]; the XOR gate of their stiffness encoding has its best designs
there (k = 0.86 and 1.52 beside the maximum), and measured on that cell at 2,000 evaluations,
5 seeds: uniform starts reached 0.2416 at best, logarithmic ones 0.3162 (their best of 30 seeds:
0.2695), the AND cell unchanged (1.13142).

A size design (every live gene an expansion, few enough for its corners) first takes the
structured starts of granforce.design.continuous.gene_scan, then local runs from their best, then restarts
that stay near the best (probability SCAN_KICK, steps of SCAN_SIGMA, SCAN_LOCAL evaluations a
run): its best values sit on contact edges, reached by small moves. Measured on Welch et al.'s
size-only cells, 5 seeds at 2,000 evaluations: XOR 0.25673 at best (before: 0.25648; their best
0.25671), NAND 0.27242 on every seed (before: 0.2502; theirs 0.27197), AND and OR still at or
above theirs. Stiffness designs keep the uniform restarts: with these starts their XOR cell
stopped at 0.24156 on every seed, against 0.3163 without.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
from scipy.optimize import minimize

from granforce.design.continuous import gene_scan
from granforce.search.stop import checkpoint

LOCAL = 60
KICK = 0.5
SIGMA = 0.1
LOG_FROM = 4.0      # a stiffness range of at least this ratio is searched in log k
INFEASIBLE = 1e3    # what L-BFGS-B minimises at an infeasible design: far worse than any value
SCAN_KICK = 0.8     # a size design's restarts after its structured starts (module doc)
SCAN_SIGMA = 0.05
SCAN_LOCAL = 30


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


def gene_map(space):
    """(u -> genes, genes -> d genes / d u) of the search's unit cube (module doc)."""
    lo, hi = space.lower, space.upper
    logarithmic = np.zeros(space.size, dtype=bool)
    logarithmic[:space.stiffness_genes.size] = True
    logarithmic &= (lo > 0.0) & (hi >= LOG_FROM * np.where(lo > 0.0, lo, np.inf))
    ratio = np.log(np.where(logarithmic, hi / np.where(logarithmic, lo, 1.0), 1.0))
    span = hi - lo

    def to_genes(u):
        genes = lo + u * span
        genes[logarithmic] = lo[logarithmic] * np.exp(u[logarithmic] * ratio[logarithmic])
        genes[u >= 1.0] = hi[u >= 1.0]   # the ends of the range to the bit
        genes[u <= 0.0] = lo[u <= 0.0]
        return genes

    def slope(genes):
        return np.where(logarithmic, genes * ratio, span)

    return to_genes, slope


def gradient_design(problem, budget: int, rng: np.random.Generator, objective: int = 0, local: int = LOCAL,
                    kick: float = KICK, sigma: float = SIGMA,
                    progress: Optional[Callable[[GeneTrace], None]] = None) -> GeneTrace:
    """Maximise ``problem``'s objective ``objective`` over its genes in ``budget`` evaluations."""
    space = problem.space
    to_genes, slope = gene_map(space)
    trace = GeneTrace()
    best_u = None
    best_value = -np.inf

    def record(u, genes, value, ok: bool) -> None:
        """One evaluation into the trace, and the best so far."""
        nonlocal best_u, best_value
        trace.genes.append(genes)
        trace.values.append(value if ok else np.nan)
        trace.feasible.append(ok)
        if progress is not None:
            progress(trace)
        if ok and value > best_value:
            best_value, best_u = value, u.copy()

    def fun(u):
        checkpoint()
        genes = to_genes(np.clip(u, 0.0, 1.0))
        value, grad, ok = problem.value_and_gradient(genes, objective)
        record(u, genes, value, bool(ok))
        if not ok:
            return INFEASIBLE, np.zeros_like(u)
        return -value, -grad * slope(genes)

    def local_run(start, evaluations):
        minimize(fun, start, jac=True, method="L-BFGS-B", bounds=[(0.0, 1.0)] * space.size,
                 options={"maxfun": min(evaluations, budget - trace.evaluations), "ftol": 1e-12, "gtol": 1e-10})

    def value_only(u):
        """One evaluation without the adjoint: the scans need only the value."""
        checkpoint()
        genes = to_genes(np.clip(u, 0.0, 1.0))
        values, feasible = problem.evaluator(genes[None, :])
        ok = bool(feasible[0])
        value = float(values[0, objective]) if ok else np.nan
        record(u, genes, value, ok)
        return value if ok else -np.inf

    live = problem.live_genes() if hasattr(problem, "live_genes") else np.arange(space.size)
    if getattr(problem, "size_design", lambda: False)() and gene_scan.fits(live, budget):
        kick, sigma, local = SCAN_KICK, SCAN_SIGMA, SCAN_LOCAL
        starts = gene_scan.scan_starts(value_only, rng.random(space.size), live, problem.mirror_gene_pairs(), rng,
                                       lambda: budget - trace.evaluations)
        for _, start in starts:
            if trace.evaluations < budget:
                trace.restarts += 1
                local_run(start, local)

    while trace.evaluations < budget:
        if best_u is not None and rng.random() < kick:
            start = np.clip(best_u + sigma * rng.standard_normal(space.size), 0.0, 1.0)
        else:
            start = rng.random(space.size)
        trace.restarts += 1
        local_run(start, local)
    del trace.genes[budget:], trace.values[budget:], trace.feasible[budget:]
    return trace
