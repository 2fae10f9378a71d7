"""Constraints on a pattern alone, held by construction (bounds on solved values are
decided after the solve: :func:`granforce.search.afpo.bound_violation`).

Pattern constraints are fixed particles and bounds on counts (soft or stiff particles among
some sites) and flip counts (from a start genome). Every such quantity is a sum over
particles of a 0/1 term, so a dynamic programme over the particles, its state the running
sums, counts the patterns that satisfy them exactly and draws them uniformly: generation 0,
newcomers and random-search samples are uniform over the feasible patterns, children are
mutations restricted to the free particles, redrawn until they satisfy the bounds. Pure numpy.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import numpy as np

# a child whose mutation keeps breaking a bound after this many draws becomes a uniform sample
MAX_MUTATION_DRAWS = 1000


@dataclass(frozen=True, eq=False)
class SumBound:
    """lo <= number of particles p in ``sites`` whose bit differs from ``ref[p]`` <= hi.

    A count of soft particles is ``ref = 1`` on its sites (soft differs from stiff), a count of
    stiff ones ``ref = 0``; a flip count is ``ref = start`` on every site."""

    sites: np.ndarray   # (s,) 0-based particles
    ref: np.ndarray     # (n,) uint8
    lo: int
    hi: int
    label: str = ""

    def values(self, genomes: np.ndarray) -> np.ndarray:
        g = np.atleast_2d(genomes)
        return np.count_nonzero(g[:, self.sites] != self.ref[self.sites][None, :], axis=1)


@dataclass(frozen=True, eq=False)
class PatternConstraints:
    n: int
    fixed: dict = field(default_factory=dict)       # 0-based particle -> bit
    sums: tuple = ()                                 # SumBound

    @property
    def empty(self) -> bool:
        return not self.fixed and not self.sums

    @property
    def free(self) -> np.ndarray:
        mask = np.ones(self.n, bool)
        mask[list(self.fixed)] = False
        return mask

    def satisfied(self, genomes: np.ndarray) -> np.ndarray:
        g = np.atleast_2d(genomes)
        ok = np.ones(g.shape[0], bool)
        for p, bit in self.fixed.items():
            ok &= g[:, p] == bit
        for b in self.sums:
            v = b.values(g)
            ok &= (v >= b.lo) & (v <= b.hi)
        return ok

    # ---- the dynamic programme ------------------------------------------------------------

    def _terms(self) -> np.ndarray:
        """(n, 2, k): how much particle p with bit 0 or 1 adds to each sum."""
        k = len(self.sums)
        t = np.zeros((self.n, 2, k), np.int64)
        for c, b in enumerate(self.sums):
            for p in b.sites:
                t[p, 1 - int(b.ref[p]), c] = 1
        return t

    def _completions(self) -> list[dict]:
        """counts[p][state]: patterns of particles p.. that, from the running sums ``state``
        over particles < p, end within every bound (states over a bound's hi are pruned)."""
        if hasattr(self, "_cache"):
            return self._cache
        terms = self._terms()
        hi = np.array([b.hi for b in self.sums], np.int64)
        lo = np.array([b.lo for b in self.sums], np.int64)
        # states reachable before each particle
        reach = [{(0,) * len(self.sums)}]
        for p in range(self.n):
            nxt = set()
            for s in reach[-1]:
                for bit in self._bits(p):
                    t = tuple(np.add(s, terms[p, bit]).tolist())
                    if all(a <= h for a, h in zip(t, hi)):
                        nxt.add(t)
            reach.append(nxt)
        counts = [dict() for _ in range(self.n + 1)]
        for s in reach[self.n]:
            counts[self.n][s] = int(all(a >= m for a, m in zip(s, lo)))
        for p in range(self.n - 1, -1, -1):
            for s in reach[p]:
                total = 0
                for bit in self._bits(p):
                    t = tuple(np.add(s, terms[p, bit]).tolist())
                    total += counts[p + 1].get(t, 0)
                counts[p][s] = total
        object.__setattr__(self, "_cache", counts)
        object.__setattr__(self, "_term_cache", terms)
        return counts

    def _bits(self, p: int) -> tuple:
        return (self.fixed[p],) if p in self.fixed else (0, 1)

    def count(self) -> int:
        """The number of patterns that satisfy every constraint (exact)."""
        if self.empty:
            return 1 << self.n
        return self._completions()[0][(0,) * len(self.sums)]

    def sample(self, rng: np.random.Generator, m: int) -> np.ndarray:
        """m patterns drawn uniformly from the feasible ones (raises when there are none)."""
        if self.empty:
            return rng.integers(0, 2, size=(m, self.n), dtype=np.uint8)
        counts = self._completions()
        terms = self._term_cache
        if counts[0][(0,) * len(self.sums)] == 0:
            raise ValueError("no pattern satisfies the constraints")
        out = np.zeros((m, self.n), np.uint8)
        u = rng.random((m, self.n))
        for r in range(m):
            s = (0,) * len(self.sums)
            for p in range(self.n):
                options = []
                for bit in self._bits(p):
                    t = tuple(np.add(s, terms[p, bit]).tolist())
                    options.append((bit, t, counts[p + 1].get(t, 0)))
                total = sum(c for _, _, c in options)
                pick = options[0] if u[r, p] * total < options[0][2] else options[-1]
                out[r, p] = pick[0]
                s = pick[1]
        return out

    def mutate(self, parents: np.ndarray, rate: float, rng: np.random.Generator) -> np.ndarray:
        """Children of feasible parents that satisfy every constraint: each free bit flips with
        probability ``rate`` (at least one), redrawn until the child satisfies the bounds."""
        from granforce.search.afpo import mutate

        free = self.free.astype(np.uint8)
        out = np.empty_like(parents)
        for r in range(parents.shape[0]):
            parent = parents[r:r + 1]
            for _ in range(MAX_MUTATION_DRAWS):
                child = mutate(np.zeros_like(parent), rate, rng) & free
                if not child.any():
                    continue
                child ^= parent
                if self.satisfied(child)[0]:
                    break
            else:
                child = self.sample(rng, 1)
            out[r] = child[0]
        return out

    def feasible_indices(self, chunk: int = 1 << 20):
        """Yield, chunk by chunk, the pattern indices (bit p = particle p) that satisfy every
        constraint, in increasing order."""
        total = 1 << self.n
        shifts = np.arange(self.n, dtype=np.int64)
        for start in range(0, total, chunk):
            idx = np.arange(start, min(start + chunk, total), dtype=np.int64)
            if self.empty:
                yield idx
                continue
            g = ((idx[:, None] >> shifts) & 1).astype(np.uint8)
            yield idx[self.satisfied(g)]
