"""TOPSIS (Hwang & Yoon 1981): rank alternatives by their relative closeness to the ideal point.

Pure numpy. For a decision matrix X (m alternatives x n criteria), weights w >= 0 and a
benefit/cost flag per criterion:

1. normalise each column: ``vector`` r = x / ||x||_2 (the classic choice, and what the paper's
   authors used) or ``minmax`` r = (x - min) / (max - min);
2. weight: v = w * r;
3. ideal A+ = best of each column (max for a benefit, min for a cost), anti-ideal A- = worst;
4. D+ = ||v - A+||, D- = ||v - A-||, score C = D- / (D+ + D-), in [0, 1], higher is better.

Costs are handled by taking the column minimum as the ideal. pymcdm instead reflects a cost
column (1 - r for vector, (max - x)/(max - min) for min-max) and always takes the maximum; a
reflection moves every point by the same offset, so the distances, the scores and the ranking are
identical.

Weights are used as given: zero is allowed (the criterion is ignored) and they need not sum to
one. Scaling all weights by one factor scales D+ and D- alike, so the scores do not change.

Degenerate columns: a column with zero norm (vector) or zero range (min-max) carries no
information and normalises to 0. When an alternative has D+ = D- = 0 it sits on the ideal point,
and its score is 1.

Ties: scores closer than ``TIE_TOL`` count as equal, because a front can hold two patterns that
are physically identical (mirror images, such as C1* and C1*m) whose simulated forces differ in
the last bits (6e-16 for that pair). Tied alternatives are ordered by their criteria, one after
the other in column order, best first (smaller cost, larger benefit; values within a relative
``TIE_TOL`` count as equal), and then by their row index. The ranking is therefore a
deterministic function of the input that rounding noise cannot flip.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cmp_to_key
from typing import Sequence

import numpy as np

from granforce.errors import UserError

NORMALIZATIONS = ("vector", "minmax")
TIE_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class TopsisResult:
    scores: np.ndarray    # (m,) relative closeness C, higher is better
    order: np.ndarray     # (m,) row indices, best first, ties broken as documented
    d_plus: np.ndarray    # (m,) distance to the ideal point
    d_minus: np.ndarray   # (m,) distance to the anti-ideal point
    weighted: np.ndarray  # (m, n) weighted normalised matrix
    ideal: np.ndarray     # (n,)
    anti_ideal: np.ndarray

    @property
    def best(self) -> int:
        return int(self.order[0])

    @property
    def ranks(self) -> np.ndarray:
        """1-based rank of each row."""
        r = np.empty(self.order.size, dtype=np.int64)
        r[self.order] = np.arange(1, self.order.size + 1)
        return r


def check_weights(weights: Sequence[float], n: int, what: str = "weights") -> np.ndarray:
    w = np.asarray(weights, dtype=float).ravel()
    shown = ",".join(f"{v:g}" for v in w)
    if w.size != n:
        raise UserError(f"{what} {shown!r}: expected {n} numbers, got {w.size}")
    if not np.all(np.isfinite(w)):
        raise UserError(f"{what} {shown!r}: every weight must be a finite number")
    if np.any(w < 0):
        raise UserError(f"{what} {shown!r}: weights must not be negative")
    if not np.any(w > 0):
        raise UserError(f"{what} {shown!r}: at least one weight must be positive")
    return w


def normalize(matrix: np.ndarray, method: str = "vector") -> np.ndarray:
    """Column-wise normalisation of a decision matrix (no reflection of cost columns)."""
    x = np.asarray(matrix, dtype=float)
    if method == "vector":
        norm = np.sqrt(np.sum(x * x, axis=0))
        safe = np.where(norm > 0, norm, 1.0)
        return np.where(norm > 0, x / safe, 0.0)
    if method == "minmax":
        lo = x.min(axis=0)
        span = x.max(axis=0) - lo
        safe = np.where(span > 0, span, 1.0)
        return np.where(span > 0, (x - lo) / safe, 0.0)
    raise UserError(f"normalisation {method!r}: choose one of {', '.join(NORMALIZATIONS)}")


def topsis(matrix, weights, benefit: Sequence[bool], normalization: str = "vector",
           tie_tol: float = TIE_TOL) -> TopsisResult:
    x = np.asarray(matrix, dtype=float)
    if x.ndim != 2 or x.shape[0] == 0 or x.shape[1] == 0:
        raise UserError(f"TOPSIS needs a non-empty (alternatives x criteria) matrix, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        bad = int(np.argwhere(~np.isfinite(x))[0, 0])
        raise UserError(f"TOPSIS: alternative {bad} has a value that is not a finite number")
    n = x.shape[1]
    w = check_weights(weights, n)
    ben = np.asarray(benefit, dtype=bool).ravel()
    if ben.size != n:
        raise UserError(f"TOPSIS: {ben.size} benefit/cost flags for {n} criteria")
    v = normalize(x, normalization) * w
    ideal = np.where(ben, v.max(axis=0), v.min(axis=0))
    anti = np.where(ben, v.min(axis=0), v.max(axis=0))
    d_plus = np.sqrt(np.sum((v - ideal) ** 2, axis=1))
    d_minus = np.sqrt(np.sum((v - anti) ** 2, axis=1))
    total = d_plus + d_minus
    scores = np.where(total > 0, d_minus / np.where(total > 0, total, 1.0), 1.0)
    order = _tie_broken_order(scores, x, ben, tie_tol)
    return TopsisResult(scores, order, d_plus, d_minus, v, ideal, anti)


def _tie_broken_order(scores: np.ndarray, x: np.ndarray, ben: np.ndarray, tol: float) -> np.ndarray:
    def better_first(i: int, j: int) -> int:
        for c in range(x.shape[1]):
            a, b = x[i, c], x[j, c]
            # criteria values that agree to rounding noise count as equal, like the scores
            if abs(a - b) > tol * max(abs(a), abs(b)):
                return (-1 if a > b else 1) if ben[c] else (-1 if a < b else 1)
        return i - j

    desc = np.argsort(-scores, kind="stable")
    out: list[int] = []
    start = 0
    # the scores are sorted, so each tie group (within tol of its leader) is a contiguous run
    while start < desc.size:
        stop = start + 1
        while stop < desc.size and scores[desc[stop]] >= scores[desc[start]] - tol:
            stop += 1
        out.extend(sorted(desc[start:stop].tolist(), key=cmp_to_key(better_first)))
        start = stop
    return np.asarray(out, dtype=np.int64)


@dataclass(frozen=True, eq=False)
class FrontRanking:
    """TOPSIS over a bi-objective front: flips (a cost) and a force objective (a benefit)."""

    genomes: list[str]
    flips: np.ndarray
    values: np.ndarray
    result: TopsisResult

    @property
    def best(self) -> int:
        return self.result.best


def rank_front(genomes: Sequence[str], flips, values, weights, normalization: str = "vector") -> FrontRanking:
    """Rank the members of a front with weights W = [w_flips, w_force].

    Rows are first put in a canonical order (flips, then genome string), so the final row-index
    tie-break means: among points that tie in score, flips and force, the genome that sorts first
    as a string wins (C1* before C1*m), whatever order the front was stored in.
    """
    f = np.asarray(flips, dtype=float).ravel()
    val = np.asarray(values, dtype=float).ravel()
    genomes = [str(g) for g in genomes]
    if not (len(genomes) == f.size == val.size):
        raise UserError(f"front: {len(genomes)} genomes, {f.size} flip counts and {val.size} values do not match")
    if f.size == 0:
        raise UserError("front: holds no solutions")
    perm = sorted(range(f.size), key=lambda i: (f[i], genomes[i]))
    f, val, genomes = f[perm], val[perm], [genomes[i] for i in perm]
    res = topsis(np.column_stack([f, val]), weights, [False, True], normalization)
    return FrontRanking(genomes, f.astype(np.int64), val, res)
