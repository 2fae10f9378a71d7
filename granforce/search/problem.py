"""What a search asks of its problem: the members that AFPO's runs and random searches
(granforce.pipeline.evolve), the gradient design (granforce.pipeline.gradient_run) and the run
files (granforce.io.run_h5) read, whatever a genome means. The problems themselves (soft/stiff
patterns, the friction ramp, the vibrating gates) are granforce.design.problems'.

A problem may also have, and the runs then use:
``describe(genome) -> dict`` (a design as JSON, where a genome string does not say it),
``best_record(genome, ident, first, objectives) -> dict`` (the run file's best, where the runs
cannot re-solve it as a pattern), ``md_check(genome) -> dict | None`` (the best valued again by
the reference dynamics) and ``estimate_sample`` (how many genomes the up-front estimate times).
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Optional, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from granforce.search.afpo import Afpo


@runtime_checkable
class Problem(Protocol):
    @property
    def GENOME_KIND(self) -> str:
        """What a genome row is, for the run file's readers (docs/afpo.md), e.g. 'pattern'."""

    @property
    def n(self) -> int:
        """The length of a genome row."""

    @property
    def k(self) -> int:
        """The number of objectives: the first k value columns, the ones compared."""

    @property
    def names(self) -> list:
        """The name of every value column: the objectives', then the value bounds' quantities."""

    @property
    def maximize(self) -> list:
        """Per value column, whether larger is better (a bound's column: False, never compared)."""

    @property
    def primary(self) -> int:
        """The column that "best" is best in."""

    @property
    def flips(self) -> Optional[int]:
        """The flips objective's column of a bi-objective run against a start genome, else None."""

    @property
    def bi_objective(self) -> bool:
        """True for a run of one force against its flips from a start (flips is set)."""

    @property
    def specs(self) -> list:
        """The objectives' specs, in column order (a flips spec holds its start genome)."""

    @property
    def value_bounds(self) -> list:
        """(spec, lo, hi) of every bound decided after the evaluation, in column order after the k."""

    @property
    def bound_limits(self) -> list:
        """(lo, hi) of every value bound."""

    @property
    def constraints(self) -> object:
        """What a genome must satisfy, and what Afpo samples and mutates within (None: any bits)."""

    @property
    def settings(self) -> object:
        """What the run file records as its 'solver' attribute (its __dict__ as JSON)."""

    @property
    def scene(self) -> object:
        """The scene a genome is evaluated on (the first of several)."""

    def evaluator(self, genomes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(values (m, len(names)), converged (m,)) of a (m, n) stack of genomes."""

    def feasible(self, values: np.ndarray) -> np.ndarray:
        """Per row of values: every value there and within every value bound."""

    def afpo(self, population: int, rng: np.random.Generator, rate: float) -> Afpo:
        """An AFPO search of ``population`` over this problem, mutating at ``rate``."""
