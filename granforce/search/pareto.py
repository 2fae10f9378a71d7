"""Pareto dominance, non-dominated sorting, and the two-objective fronts and hypervolume.

Everything here works on a cost matrix ``F`` (n x m) in which every column is minimised;
negate a column to maximise it. Rows holding NaN must be removed by the caller.
"""
from __future__ import annotations

import numpy as np


def dominance_matrix(F: np.ndarray, ids: np.ndarray | None = None) -> np.ndarray:
    """``D[i, j]`` is True when row i dominates row j: no worse in every column and better
    in at least one. With ``ids``, two rows with identical costs are ordered by id (the
    lower id dominates), which keeps the relation a strict partial order, so that
    exact duplicates can be told apart."""
    from granforce.search.stop import checkpoint

    F = np.asarray(F, dtype=float)
    n = F.shape[0]
    ids = None if ids is None else np.asarray(ids)
    D = np.empty((n, n), dtype=bool)
    # by blocks of rows, so that Ctrl-C is heard between them at any size; in each block,
    # column by column: a few (rows, n) operations instead of one (rows, n, m) broadcast
    step = max(1, (1 << 24) // max(n, 1))
    for lo in range(0, n, step):
        hi = min(n, lo + step)
        le = np.ones((hi - lo, n), dtype=bool)
        lt = np.zeros((hi - lo, n), dtype=bool)
        for c in range(F.shape[1]):
            col = F[:, c]
            le &= col[lo:hi, None] <= col[None, :]
            lt |= col[lo:hi, None] < col[None, :]
        block = le & lt
        if ids is not None:
            block |= le & ~lt & (ids[lo:hi, None] < ids[None, :])
        D[lo:hi] = block
        checkpoint()
    return D


def non_dominated(F: np.ndarray, ids: np.ndarray | None = None) -> np.ndarray:
    """Mask of the rows no other row dominates."""
    F = np.asarray(F, dtype=float)
    if F.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    return ~dominance_matrix(F, ids).any(axis=0)


def nondominated_sort(F: np.ndarray) -> np.ndarray:
    """Front number of each row: 0 for the non-dominated rows, 1 for those that only rows of
    front 0 dominate, and so on (Deb's fast non-dominated sort)."""
    F = np.asarray(F, dtype=float)
    n = F.shape[0]
    rank = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return rank
    D = dominance_matrix(F)
    count = D.sum(axis=0)  # how many rows dominate each row
    current = np.flatnonzero(count == 0)
    level = 0
    while current.size:
        rank[current] = level
        count = count - D[current].sum(axis=0)
        count[rank >= 0] = -1
        current = np.flatnonzero(count == 0)
        level += 1
    return rank


def front_2d(cost: np.ndarray, benefit: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated points of a (cost down, benefit up) set, one index per
    distinct (cost, benefit) point (the lowest index among exact duplicates), sorted by cost
    ascending (and so by benefit ascending too)."""
    cost = np.asarray(cost, dtype=float)
    benefit = np.asarray(benefit, dtype=float)
    if cost.size == 0:
        return np.zeros(0, dtype=np.int64)
    # lexsort is stable, so among exact duplicates the lowest index comes first
    order = np.lexsort((-benefit, cost))
    keep = []
    best = -np.inf
    for i in order:
        if benefit[i] > best:
            keep.append(i)
            best = benefit[i]
    return np.asarray(keep, dtype=np.int64)


def hypervolume_2d(cost: np.ndarray, benefit: np.ndarray, ref_cost: float, ref_benefit: float) -> float:
    """Area dominated by the points and bounded by the reference point (ref_cost, ref_benefit),
    which must be worse than every point that should count (higher cost, lower benefit);
    points outside that box add nothing."""
    cost = np.asarray(cost, dtype=float)
    benefit = np.asarray(benefit, dtype=float)
    inside = (cost < ref_cost) & (benefit > ref_benefit)
    idx = front_2d(cost[inside], benefit[inside])
    c = cost[inside][idx]
    b = benefit[inside][idx]
    # staircase: each front point owns the strip from its cost to the next point's cost
    right = np.append(c[1:], ref_cost)
    return float(np.sum((right - c) * (b - ref_benefit)))
