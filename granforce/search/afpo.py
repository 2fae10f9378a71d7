"""Age-Fitness Pareto Optimization (Schmidt & Lipson 2011) over binary genomes.

Pure numpy: every random draw comes from one ``numpy.random.Generator``, so a seed fixes the
run bitwise. The rules (each one written down in docs/afpo.md):

* generation 0 is P random genomes of age 0 (a bi-objective run may put its start genome
  among them, see ``afpo.include_start``);
* every later generation first ages everyone by one, then adds P-1 children, each a mutated
  copy of a parent drawn uniformly from the population, that inherits its parent's age, plus
  one random newcomer of age 0;
* a child flips each bit with probability ``mutation_rate``, redrawn until at least one bit
  flips;
* genomes are evaluated through a :class:`GenomeCache`, so a genome is solved once per run;
  genomes whose solve did not converge are excluded (never enter the population) and counted;
* Pareto tournaments on (age down, every objective in its own sense) reduce the pool back to
  P; see :func:`reduce_population`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

import numpy as np

from granforce.search.pareto import dominance_matrix, non_dominated
from granforce.search.stop import checkpoint

# evaluate(genomes (m, n) uint8) -> (objectives (m, k) float, converged (m,) bool)
Evaluator = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]

# a gen-0 pool that keeps failing to converge means the solver settings are unusable
MAX_INITIAL_ROUNDS = 50


class InitialNotConverged(RuntimeError):
    """Generation 0 could not be filled in MAX_INITIAL_ROUNDS: the evaluator's settings are at
    fault, not the search, so its driver (which knows them) says which to change."""

    def __init__(self, have: int, created: int):
        super().__init__(f"only {have} of {created} random genomes converged; check the solver settings")
        self.have, self.created = have, created

# new genomes go to the evaluator in batches of this many, so Ctrl-C is heard between them; a
# fixed size (not one tuned to the clock) keeps a seed's run the same on every machine
EVALUATE_CHUNK = 1024


@dataclass
class Population:
    genomes: np.ndarray     # (P, n) uint8
    objectives: np.ndarray  # (P, k)
    ages: np.ndarray        # (P,) int64
    ids: np.ndarray         # (P,) int64, unique over the run, in creation order
    parents: np.ndarray     # (P,) int64, id of the parent, -1 for a random genome

    def __len__(self) -> int:
        return self.genomes.shape[0]

    def take(self, idx) -> "Population":
        return Population(self.genomes[idx], self.objectives[idx], self.ages[idx], self.ids[idx], self.parents[idx])

    @staticmethod
    def concat(a: "Population", b: "Population") -> "Population":
        return Population(*(np.concatenate([x, y]) for x, y in zip(
            (a.genomes, a.objectives, a.ages, a.ids, a.parents), (b.genomes, b.objectives, b.ages, b.ids, b.parents))))


@dataclass
class GenomeCache:
    """Every genome evaluated in a run, in the order first evaluated (this is also the run's
    archive). A genome that failed to converge is remembered too, so it is not retried."""

    n: int
    k: int
    genomes: list = field(default_factory=list)      # uint8 rows
    objectives: list = field(default_factory=list)   # float rows (NaN when not converged)
    converged: list = field(default_factory=list)
    generation: list = field(default_factory=list)   # generation of the first evaluation
    first_id: list = field(default_factory=list)     # id of the individual that carried it first
    index: dict = field(default_factory=dict)        # genome bytes -> row
    solves: int = 0
    hits: int = 0
    failures: int = 0
    # what a genome row holds: bits, or a continuous design's genes (granforce.design.genes)
    dtype: type = np.uint8

    def __len__(self) -> int:
        return len(self.genomes)

    def load(self, genomes, objectives, converged, generation, first_id) -> None:
        """Refill from a stored archive (when a run resumes)."""
        for row in range(len(genomes)):
            self._add(np.asarray(genomes[row], self.dtype), np.asarray(objectives[row], float), bool(converged[row]),
                      int(generation[row]), int(first_id[row]))

    def _add(self, genome, obj, conv, gen, ident) -> None:
        self.index[genome.tobytes()] = len(self.genomes)
        self.genomes.append(genome)
        self.objectives.append(obj)
        self.converged.append(conv)
        self.generation.append(gen)
        self.first_id.append(ident)

    def evaluate(self, genomes: np.ndarray, ids: np.ndarray, generation: int, evaluator: Evaluator):
        """Objectives and converged flags of each row, solving only genomes never seen before,
        all of them in one batch."""
        m = genomes.shape[0]
        rows = np.empty(m, dtype=np.int64)
        new_rows: list[int] = []
        new_keys: dict[bytes, int] = {}
        for r in range(m):
            if r and not r & 0xFFFF:
                checkpoint()
            key = genomes[r].tobytes()
            at = self.index.get(key)
            if at is not None:
                rows[r] = at
                self.hits += 1
            elif key in new_keys:
                rows[r] = -1 - new_keys[key]
                self.hits += 1
            else:
                new_keys[key] = len(new_rows)
                rows[r] = -1 - len(new_rows)
                new_rows.append(r)
        start = len(self.genomes)
        if new_rows:
            batch = genomes[new_rows]
            obj = np.empty((len(new_rows), self.k))
            conv = np.empty(len(new_rows), dtype=bool)
            for lo in range(0, len(new_rows), EVALUATE_CHUNK):
                hi = min(len(new_rows), lo + EVALUATE_CHUNK)
                o, c = evaluator(batch[lo:hi])
                obj[lo:hi] = np.asarray(o, dtype=float).reshape(hi - lo, self.k)
                conv[lo:hi] = np.asarray(c, dtype=bool)
                checkpoint()
            for b, r in enumerate(new_rows):
                self._add(batch[b].copy(), np.where(conv[b], obj[b], np.nan), bool(conv[b]), generation, int(ids[r]))
            self.solves += len(new_rows)
            self.failures += int((~conv).sum())
        rows = np.where(rows < 0, start + (-1 - rows), rows)
        obj = np.stack([self.objectives[i] for i in rows]) if m else np.zeros((0, self.k))
        conv = np.array([self.converged[i] for i in rows], dtype=bool)
        return obj, conv

    def arrays(self, since: int = 0):
        """The archive rows from ``since`` on, as arrays."""
        sl = slice(since, None)
        n_rows = len(self.genomes) - since
        if n_rows <= 0:
            return (np.zeros((0, self.n), self.dtype), np.zeros((0, self.k)), np.zeros(0, bool),
                    np.zeros(0, np.int64), np.zeros(0, np.int64))
        return (np.stack(self.genomes[sl]).astype(self.dtype), np.stack(self.objectives[sl]),
                np.array(self.converged[sl], bool), np.array(self.generation[sl], np.int64),
                np.array(self.first_id[sl], np.int64))


def mutate(parents: np.ndarray, rate: float, rng: np.random.Generator) -> np.ndarray:
    """Flip each bit with probability ``rate``; a row drawn with no flip is redrawn whole, so
    the number of flips follows the binomial conditioned on at least one."""
    mask = rng.random(parents.shape) < rate
    empty = np.flatnonzero(~mask.any(axis=1))
    while empty.size:
        mask[empty] = rng.random((empty.size, parents.shape[1])) < rate
        empty = empty[~mask[empty].any(axis=1)]
    return parents ^ mask.astype(np.uint8)


def selection_costs(pop: Population, maximize: Sequence[bool]) -> np.ndarray:
    """The minimisation matrix tournaments compare: age first, then each objective (columns
    of ``pop.objectives`` past the objectives hold bound quantities and are not compared)."""
    sign = np.where(np.asarray(maximize, bool), -1.0, 1.0)
    return np.column_stack([pop.ages.astype(float), pop.objectives[:, :sign.size] * sign])


def bound_violation(objectives: np.ndarray, k: int, bounds: Sequence[tuple[float, float]]) -> np.ndarray:
    """Each row's violation of the value bounds on its trailing columns (0: feasible): the
    sum of each excess relative to the bound's own scale."""
    out = np.zeros(objectives.shape[0])
    for c, (lo, hi) in enumerate(bounds):
        x = objectives[:, k + c]
        scale = max([abs(v) for v in (lo, hi) if np.isfinite(v)] + [1e-12])
        out += (np.maximum(lo - x, 0.0) + np.maximum(x - hi, 0.0)) / scale
    return out


def constrained_dominance(D: np.ndarray, violation: np.ndarray) -> np.ndarray:
    """Feasibility first (Deb 2000): a feasible member dominates every infeasible one; of two
    infeasible members the smaller violation dominates; two feasible ones compare by ``D``."""
    feas = violation <= 0.0
    both = feas[:, None] & feas[None, :]
    neither = ~feas[:, None] & ~feas[None, :]
    return (both & D) | (feas[:, None] & ~feas[None, :]) | (neither & (violation[:, None] < violation[None, :]))


def reduce_population(costs: np.ndarray, ids: np.ndarray, target: int, rng: np.random.Generator,
                      violation: np.ndarray | None = None) -> np.ndarray:
    """Indices (ascending) of the ``target`` survivors of Pareto tournaments.

    A tournament takes two distinct random members; if one dominates the other (costs with
    age in column 0; identical costs: the lower id dominates), the dominated one is removed,
    otherwise nothing happens. Because a tournament between two members that do not dominate
    each other changes nothing, the next effective tournament is a uniformly random pair
    among those where one dominates the other, and that is what is drawn here.

    Members of the non-dominated set are never removed (dominance is transitive, so whoever
    dominates a member is dominated by a non-dominated one too). When that set alone holds
    ``target`` or more members, tournaments would end with exactly that set; it is then cut
    to ``target`` keeping first the members that are non-dominated with age ignored (by a
    uniform random choice if even those are too many), and filling up with a uniform random
    choice among the rest of the non-dominated set.
    """
    m = costs.shape[0]
    if m <= target:
        return np.arange(m)
    D = dominance_matrix(costs, ids)
    if violation is not None and np.any(violation > 0):
        D = constrained_dominance(D, violation)
    front = ~D.any(axis=0)
    if front.sum() >= target:
        return _truncate_front(costs, ids, np.flatnonzero(front), target, rng)
    i, j = _comparable_pairs(D)
    loser = np.where(D[i, j], j, i)
    alive = np.ones(m, dtype=bool)
    size = m
    while size > target:
        checkpoint()
        # i, j, loser hold the open pairs (both members alive), in their original order
        pick = rng.integers(i.size)
        gone = loser[pick]
        alive[gone] = False
        size -= 1
        keep = (i != gone) & (j != gone)
        i, j, loser = i[keep], j[keep], loser[keep]
    return np.flatnonzero(alive)


def _comparable_pairs(D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(i, j), i < j, of every pair where one dominates the other, in row-major order: by
    blocks of rows, so that Ctrl-C is heard between them at any population size."""
    m = D.shape[0]
    step = max(1, (1 << 24) // max(m, 1))
    rows, cols = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    for lo in range(0, m, step):
        hi = min(m, lo + step)
        r, c = np.nonzero(np.triu(D[lo:hi] | D[:, lo:hi].T, lo + 1))
        rows.append(r + lo)
        cols.append(c)
        checkpoint()
    return np.concatenate(rows), np.concatenate(cols)


def _truncate_front(costs, ids, front_idx, target, rng) -> np.ndarray:
    inner = non_dominated(costs[front_idx, 1:], ids[front_idx])
    first = front_idx[inner]
    rest = front_idx[~inner]
    if first.size >= target:
        return np.sort(rng.choice(first, size=target, replace=False))
    fill = rng.choice(rest, size=target - first.size, replace=False)
    return np.sort(np.concatenate([first, fill]))


@dataclass
class GenerationStats:
    generation: int
    new: int          # individuals created this generation (children and newcomers)
    solves: int       # genomes solved this generation
    hits: int         # genomes served by the cache this generation
    failures: int     # solves this generation that did not converge
    excluded: int     # individuals dropped because their genome did not converge


class Afpo:
    """One AFPO run, advanced a generation at a time; its whole state is ``population``,
    ``next_id``, ``generation``, the generator and the cache, so a run can be stopped after
    any generation and continued bitwise identically."""

    def __init__(self, n: int, population: int, maximize: Sequence[bool], evaluator: Evaluator,
                 rng: np.random.Generator, mutation_rate: float = 0.05, cache: GenomeCache | None = None,
                 constraints=None, bounds: Sequence[tuple[float, float]] = ()):
        """``constraints``: a :class:`granforce.search.constraints.PatternConstraints` that every
        genome drawn or bred satisfies; ``bounds``: (lo, hi) of the value bounds, whose
        quantities the evaluator returns as columns after the objectives' (feasibility first)."""
        if population < 2:
            raise ValueError("AFPO needs a population of at least 2")
        self.n = n
        self.size = population
        self.maximize = tuple(bool(m) for m in maximize)
        self.bounds = tuple((float(lo), float(hi)) for lo, hi in bounds)
        self.k = len(self.maximize) + len(self.bounds)
        self.constraints = None if constraints is None or constraints.empty else constraints
        self.evaluator = evaluator
        self.rng = rng
        self.rate = mutation_rate
        self.dtype = getattr(self.constraints, "dtype", np.uint8)
        self.cache = cache if cache is not None else GenomeCache(n, self.k, dtype=self.dtype)
        self.population: Population | None = None
        self.next_id = 0
        self.generation = -1

    def restore(self, population: Population, next_id: int, generation: int) -> None:
        self.population = population
        self.next_id = int(next_id)
        self.generation = int(generation)

    def _random(self, count: int) -> np.ndarray:
        """Random genomes: uniform over all patterns, or over those the constraints allow."""
        if self.constraints is None:
            return self.rng.integers(0, 2, size=(count, self.n), dtype=np.uint8)
        return self.constraints.sample(self.rng, count)

    def _new_ids(self, count: int) -> np.ndarray:
        ids = np.arange(self.next_id, self.next_id + count, dtype=np.int64)
        self.next_id += count
        return ids

    def _evaluate(self, genomes, ids, counters):
        before = (self.cache.solves, self.cache.hits, self.cache.failures)
        obj, conv = self.cache.evaluate(genomes, ids, self.generation, self.evaluator)
        counters[0] += self.cache.solves - before[0]
        counters[1] += self.cache.hits - before[1]
        counters[2] += self.cache.failures - before[2]
        counters[3] += int((~conv).sum())
        return obj, conv

    def initial(self, given: np.ndarray | None = None) -> GenerationStats:
        """Generation 0: the ``given`` genomes (if any) and random ones up to P; one that does
        not converge is replaced by another random genome."""
        self.generation = 0
        counters = [0, 0, 0, 0]
        parts: list[Population] = []
        have = 0
        created = 0
        given = (np.zeros((0, self.n), self.dtype) if given is None
                 else np.asarray(given, self.dtype).reshape(-1, self.n))
        if len(given) > self.size:
            raise ValueError(f"{len(given)} given genomes do not fit a population of {self.size}")
        for _ in range(MAX_INITIAL_ROUNDS):
            want = self.size - have
            genomes = self._random(want - len(given))
            genomes = np.concatenate([given, genomes])
            given = given[:0]
            ids = self._new_ids(want)
            created += want
            obj, conv = self._evaluate(genomes, ids, counters)
            parts.append(Population(genomes[conv], obj[conv], np.zeros(int(conv.sum()), np.int64), ids[conv],
                                    np.full(int(conv.sum()), -1, np.int64)))
            have += int(conv.sum())
            if have == self.size:
                break
        else:
            raise InitialNotConverged(have, created)
        pop = parts[0]
        for p in parts[1:]:
            pop = Population.concat(pop, p)
        self.population = pop
        return GenerationStats(0, created, *counters)

    def step(self) -> GenerationStats:
        """One generation: age, breed P-1 children and one newcomer, evaluate, reduce to P."""
        pop = self.population
        self.generation += 1
        pop.ages = pop.ages + 1
        nchild = self.size - 1
        parent_rows = self.rng.integers(0, len(pop), size=nchild)
        if self.constraints is None:
            children = mutate(pop.genomes[parent_rows], self.rate, self.rng)
        else:
            children = self.constraints.mutate(pop.genomes[parent_rows], self.rate, self.rng)
        newcomer = self._random(1)
        genomes = np.concatenate([children, newcomer])
        ids = self._new_ids(self.size)
        ages = np.concatenate([pop.ages[parent_rows], [0]]).astype(np.int64)
        parents = np.concatenate([pop.ids[parent_rows], [-1]]).astype(np.int64)
        counters = [0, 0, 0, 0]
        obj, conv = self._evaluate(genomes, ids, counters)
        newborn = Population(genomes, obj, ages, ids, parents).take(conv)
        pool = Population.concat(pop, newborn)
        violation = bound_violation(pool.objectives, len(self.maximize), self.bounds) if self.bounds else None
        keep = reduce_population(selection_costs(pool, self.maximize), pool.ids, self.size, self.rng, violation)
        self.population = pool.take(keep)
        return GenerationStats(self.generation, self.size, *counters)


def best_index(objectives: np.ndarray, ids: np.ndarray, maximize: Sequence[bool], primary: int,
               tie_costs: Sequence[int] = ()) -> int:
    """Row of the best individual: the best value of the primary objective; ties go to the
    lowest value of each ``tie_costs`` column (flips), then to the lowest id."""
    sign = -1.0 if maximize[primary] else 1.0
    keys = [ids] + [objectives[:, c] * (-1.0 if maximize[c] else 1.0) for c in reversed(list(tie_costs))]
    keys.append(objectives[:, primary] * sign)
    return int(np.lexsort(keys)[0])


# generations in a row that solve no new genome end a budgeted run: a small space (a mirror
# search's 2^13 patterns, a test's 2^8) can hold fewer genomes than the budget
IDLE_GENERATIONS = 50


def run_to_budget(algo: "Afpo", budget: int, space: Optional[int] = None, progress=None) -> None:
    """Step an initialised ``algo`` until the next generation would pass ``budget`` solves, every
    one of a finite ``space``'s genomes is solved, or IDLE_GENERATIONS generations solve nothing
    new. ``progress(solves, budget)`` after each generation."""
    P = algo.size
    idle = 0
    if progress:
        progress(algo.cache.solves, budget)
    while algo.cache.solves + P <= budget and (space is None or algo.cache.solves < space) and idle < IDLE_GENERATIONS:
        before = algo.cache.solves
        algo.step()
        idle = idle + 1 if algo.cache.solves == before else 0
        if progress:
            progress(algo.cache.solves, budget)
