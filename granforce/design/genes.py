"""Continuous design variables (docs/gates.md, "Design variables"): each particle's stiffness
k_i (units of k_soft) and expansion e_i (its diameter is D (1 + e_i)), each a gene with bounds
or a fixed value. A design is one row of genes: the stiffness genes of the particles that have
one, in particle order, then their expansion genes.

The mutation is Welch et al.'s (their material.py): each gene with probability ``rate`` moves
by a uniform step in [-step, step] (stiffness 0.5, expansion 0.005 by default) and is clipped to
its bounds. A child may equal its parent; the run's cache (granforce.search.afpo.GenomeCache)
then pays no solve for it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STIFFNESS_STEP = 0.5
EXPANSION_STEP = 0.005


@dataclass(frozen=True, eq=False)
class GeneSpace:
    """Per-particle bounds: ``k_lo == k_hi`` (or ``e_lo == e_hi``) is a fixed value, no gene."""

    k_lo: np.ndarray      # (n,)
    k_hi: np.ndarray
    e_lo: np.ndarray
    e_hi: np.ndarray
    k_step: float = STIFFNESS_STEP
    e_step: float = EXPANSION_STEP
    empty = False         # granforce.search.afpo.Afpo's constraints hook: it draws and mutates through us
    dtype = np.float64    # and stores its rows as floats

    def __post_init__(self):
        for lo, hi, what in ((self.k_lo, self.k_hi, "stiffness"), (self.e_lo, self.e_hi, "expansion")):
            if lo.shape != hi.shape or lo.shape != self.k_lo.shape:
                raise ValueError(f"{what} bounds need one (min, max) per particle")
            if np.any(lo > hi):
                raise ValueError(f"{what}: a min is above its max")
        if np.any(self.k_lo <= 0):
            raise ValueError("stiffness must be positive")
        if np.any(self.e_lo <= -1):
            raise ValueError("an expansion of -1 or less is no disk")

    @property
    def n(self) -> int:
        return int(self.k_lo.size)

    @property
    def stiffness_genes(self) -> np.ndarray:
        """Particles (0-based) whose stiffness is a gene."""
        return np.flatnonzero(self.k_hi > self.k_lo)

    @property
    def expansion_genes(self) -> np.ndarray:
        return np.flatnonzero(self.e_hi > self.e_lo)

    @property
    def size(self) -> int:
        return int(self.stiffness_genes.size + self.expansion_genes.size)

    @property
    def lower(self) -> np.ndarray:
        return np.concatenate([self.k_lo[self.stiffness_genes], self.e_lo[self.expansion_genes]])

    @property
    def upper(self) -> np.ndarray:
        return np.concatenate([self.k_hi[self.stiffness_genes], self.e_hi[self.expansion_genes]])

    @property
    def steps(self) -> np.ndarray:
        return np.concatenate([np.full(self.stiffness_genes.size, self.k_step),
                               np.full(self.expansion_genes.size, self.e_step)])

    def decode(self, genes) -> tuple[np.ndarray, np.ndarray]:
        """(k, e), each (m, n), of design rows ``genes`` (m, size) (or one row, giving (n,))."""
        g = np.asarray(genes, dtype=np.float64)
        one = g.ndim == 1
        g = np.atleast_2d(g)
        m = g.shape[0]
        k = np.broadcast_to(self.k_lo, (m, self.n)).copy()
        e = np.broadcast_to(self.e_lo, (m, self.n)).copy()
        ns = self.stiffness_genes.size
        k[:, self.stiffness_genes] = g[:, :ns]
        e[:, self.expansion_genes] = g[:, ns:]
        return (k[0], e[0]) if one else (k, e)

    def encode(self, k, e) -> np.ndarray:
        """The gene row of per-particle ``k`` and ``e`` (n,) (their fixed entries must match)."""
        return np.concatenate([np.asarray(k, float)[self.stiffness_genes], np.asarray(e, float)[self.expansion_genes]])

    def problem(self, genes) -> str | None:
        """Why a design row is no design (its count, a non-finite or out-of-bounds gene), or None."""
        g = np.asarray(genes, dtype=np.float64)
        if g.shape != (self.size,):
            return f"expected {self.size} genes, got {g.size}"
        if not np.all(np.isfinite(g)):
            return "genes must be finite numbers"
        out = np.flatnonzero((g < self.lower - 1e-12) | (g > self.upper + 1e-12))
        if out.size:
            i = int(out[0])
            return f"gene {i + 1} = {g[i]:g} is outside its bounds [{self.lower[i]:g}, {self.upper[i]:g}]"
        return None

    def sample(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """``count`` designs uniform within the bounds."""
        return self.lower + (self.upper - self.lower) * rng.random((count, self.size))

    def mutate(self, parents: np.ndarray, rate: float, rng: np.random.Generator) -> np.ndarray:
        """Welch et al.'s mutation of each row: each gene with probability ``rate`` moves by
        U(-step, step), clipped to its bounds."""
        moved = rng.random(parents.shape) < rate
        delta = rng.uniform(-1.0, 1.0, parents.shape) * self.steps
        return np.clip(np.where(moved, parents + delta, parents), self.lower, self.upper)


def gene_space(n: int, stiffness=None, expansion=0.0, fixed_stiffness: dict | None = None) -> GeneSpace:
    """A space from per-scene choices: ``stiffness`` a (min, max) pair or a number (fixed, for
    every particle), ``expansion`` likewise; ``fixed_stiffness`` {0-based particle: k} pins some."""
    def bounds(value, default):
        if value is None:
            value = default
        if isinstance(value, (tuple, list)):
            lo, hi = (float(v) for v in value)
        else:
            lo = hi = float(value)
        return np.full(n, lo), np.full(n, hi)

    k_lo, k_hi = bounds(stiffness, 1.0)
    for i, k in (fixed_stiffness or {}).items():
        k_lo[i] = k_hi[i] = float(k)
    e_lo, e_hi = bounds(expansion, 0.0)
    return GeneSpace(k_lo, k_hi, e_lo, e_hi)
