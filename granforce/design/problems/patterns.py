"""The search problem of the paper's scene: a genome is a soft/stiff pattern, one 0/1 byte a
particle, valued by the frictionless solve of every load case (granforce.design.evaluate), or
read from an enumeration's table of the same scene and solver. Its objectives may be a force
against the flips from a start (the paper's bi-objective runs), and value bounds decide after
the solve whether a design is feasible."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from granforce.search.afpo import Afpo


class ValueBounded:
    """Mixin: AFPO over soft/stiff patterns whose value bounds are decided after the solve. A
    subclass has ``n``, ``k``, ``maximize``, ``evaluator``, ``constraints`` and ``value_bounds``."""

    @property
    def bound_limits(self) -> list:
        return [(lo, hi) for _, lo, hi in self.value_bounds]

    def feasible(self, values: np.ndarray) -> np.ndarray:
        """Rows within every value bound (pattern constraints hold by construction)."""
        from granforce.search.afpo import bound_violation

        v = np.atleast_2d(values)
        return ~np.isnan(v).any(axis=1) & (bound_violation(v, self.k, self.bound_limits) <= 0.0)

    def afpo(self, population: int, rng, rate: float):
        return Afpo(self.n, population, self.maximize[:self.k], self.evaluator, rng, rate,
                    constraints=self.constraints, bounds=self.bound_limits)


@dataclass
class PatternProblem(ValueBounded):
    scenes: list                 # one per load case
    settings: object
    specs: list
    names: list                  # the objectives', then the value bounds' quantities
    maximize: list               # likewise (a bound's column: False, it is never compared)
    primary: int                 # the first solved objective: "best" means best in this one
    flips: Optional[int]         # the flips objective of a bi-objective run
    n: int
    k: int = 0                   # the number of objectives (the columns compared)
    value_bounds: list = field(default_factory=list)   # (spec, lo, hi) decided after the solve
    constraints: object = None   # PatternConstraints, held by construction
    table: object = None         # from an enumeration of this scene and solver: (values, converged) of every pattern
    # what a genome row is, for the run file's readers (docs/afpo.md): here one 0/1 byte a particle
    GENOME_KIND = "pattern"

    @property
    def scene(self):
        return self.scenes[0]

    def evaluator(self, genomes: np.ndarray):
        from granforce.design.evaluate import simulate_genomes

        if self.table is not None:
            return self._looked_up(genomes)

        sim = simulate_genomes(self.scenes, genomes, self.settings, self.specs, bounds=self.value_bounds)
        values = np.column_stack([sim.objectives, sim.bound_values]) if self.value_bounds else sim.objectives
        return values, sim.converged

    def read_from(self, enum) -> None:
        """Let an enumeration of this scene and solver (granforce.design.exhaustive.Enumeration)
        answer the evaluations: every pattern's value of every quantity, worked out once (NaN
        where not converged)."""
        from granforce.design.exhaustive import objective_values

        values = np.column_stack([objective_values(q, enum) for q in self.specs + [b[0] for b in self.value_bounds]])
        values[~enum.converged] = np.nan
        self.table = (values, enum.converged)

    def _looked_up(self, genomes: np.ndarray):
        """The evaluator's answer from the table: the solver's values, without the solve."""
        from granforce.design.exhaustive import indices_of

        values, converged = self.table
        idx = indices_of(genomes)
        return values[idx], converged[idx]

    @property
    def bi_objective(self) -> bool:
        return self.flips is not None
