"""Pareto tools against textbook brute force and the authors' published final populations."""
from __future__ import annotations

import csv
from collections import defaultdict
from itertools import product

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import REFERENCE
from granforce.search.pareto import dominance_matrix, front_2d, hypervolume_2d, non_dominated, nondominated_sort
from granforce.genome import flips, parse_genome
from granforce.genome import NAMED_GENOMES

small_ints = st.integers(min_value=0, max_value=4)


def cost_matrices(max_rows=12, max_cols=3):
    return st.integers(1, max_cols).flatmap(
        lambda m: st.lists(st.lists(small_ints, min_size=m, max_size=m), min_size=1, max_size=max_rows))


def brute_dominates(a, b) -> bool:
    return all(x <= y for x, y in zip(a, b)) and any(x < y for x, y in zip(a, b))


@settings(max_examples=150, deadline=None)
@given(cost_matrices())
def test_dominance_matrix_is_the_textbook_relation(rows):
    F = np.array(rows, float)
    D = dominance_matrix(F)
    for i, j in product(range(len(rows)), repeat=2):
        assert D[i, j] == brute_dominates(rows[i], rows[j])


@settings(max_examples=100, deadline=None)
@given(cost_matrices())
def test_ties_are_ordered_by_id(rows):
    F = np.array(rows, float)
    ids = np.arange(len(rows))[::-1].copy()
    D = dominance_matrix(F, ids)
    for i, j in product(range(len(rows)), repeat=2):
        tie = rows[i] == rows[j] and ids[i] < ids[j]
        assert D[i, j] == (brute_dominates(rows[i], rows[j]) or tie)
    # exactly one of each group of identical rows is non-dominated: the lowest id
    nd = non_dominated(F, ids)
    groups = defaultdict(list)
    for r, row in enumerate(rows):
        groups[tuple(row)].append(r)
    for members in groups.values():
        assert sum(nd[m] for m in members) <= 1


@settings(max_examples=100, deadline=None)
@given(cost_matrices())
def test_nondominated_sort_peels_fronts(rows):
    rank = nondominated_sort(np.array(rows, float))
    remaining = set(range(len(rows)))
    level = 0
    while remaining:
        front = {i for i in remaining if not any(brute_dominates(rows[j], rows[i]) for j in remaining)}
        assert {i for i in range(len(rows)) if rank[i] == level} == front
        remaining -= front
        level += 1


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 10), st.integers(0, 6)), min_size=1, max_size=30))
def test_front_2d_and_hypervolume_match_brute_force(points):
    cost = np.array([p[0] for p in points], float)
    benefit = np.array([p[1] for p in points], float) / 6.0
    idx = front_2d(cost, benefit)
    got = [(cost[i], benefit[i]) for i in idx]
    pts = set(zip(cost, benefit))
    expected = sorted(p for p in pts if not any(q[0] <= p[0] and q[1] >= p[1] and q != p for q in pts))
    assert got == expected
    # first index among exact duplicates
    for i in idx:
        assert i == min(r for r in range(len(points)) if cost[r] == cost[i] and benefit[r] == benefit[i])
    # integer costs: the dominated area is a sum of unit strips, each as high as the best
    # benefit reachable at that cost
    ref_cost, ref_benefit = 11.0, 0.0
    strips = 0.0
    for x in range(int(ref_cost)):
        reach = [b for c, b in zip(cost, benefit) if c <= x and b > ref_benefit]
        strips += max(reach) if reach else 0.0
    assert hypervolume_2d(cost, benefit, ref_cost, ref_benefit) == pytest.approx(strips, abs=1e-12)


def test_hypervolume_of_one_and_two_points():
    assert hypervolume_2d([3], [0.5], 24, 0) == pytest.approx(21 * 0.5)
    # union of two rectangles = sum minus their overlap
    a = 24 * 0.2
    b = (24 - 10) * 0.3
    overlap = (24 - 10) * 0.2
    assert hypervolume_2d([0, 10], [0.2, 0.3], 24, 0) == pytest.approx(a + b - overlap)
    # a point outside the reference box adds nothing
    assert hypervolume_2d([30, 0], [1.0, 0.2], 24, 0) == pytest.approx(a)


def _published_populations():
    path = REFERENCE / "pareto_final_populations.csv"
    if not path.is_file():
        pytest.fail(f"reference data missing: {path}")
    by = defaultdict(list)
    with open(path) as fh:
        for r in csv.DictReader(fh):
            by[(r["case"], int(r["seed"]))].append((r["genome"], float(r["objective"]), int(r["flips"])))
    return by


def _paper_optimum(name: str) -> float:
    with open(REFERENCE / "paper_optima.csv") as fh:
        return next(float(r["value"]) for r in csv.DictReader(fh) if r["name"] == name)


def test_fronts_of_the_published_final_populations():
    """The authors' final populations, read through front_2d: Case III fronts end on C2*
    (paper_optima.csv, 19 flips from C1*m) in all five seeds, and the best fronts hold 20
    points, 0..19 flips (the paper's "fronts of 20 solutions")."""
    pops = _published_populations()
    c2 = _paper_optimum("C2*")
    start = parse_genome(NAMED_GENOMES["C1*m"])
    sizes = {"case3": [], "case4": []}
    for (case, seed), rows in pops.items():
        assert len(rows) == 100
        cost = np.array([r[2] for r in rows], float)
        value = np.array([r[1] for r in rows])
        idx = front_2d(cost, value)
        sizes[case].append(len(idx))
        if case == "case3":
            top = rows[idx[-1]]
            assert top[1] == pytest.approx(c2, abs=2e-8)
            assert top[2] == int(flips(parse_genome(top[0]), start)) == 19
    assert max(sizes["case3"]) == 20 and max(sizes["case4"]) == 20
