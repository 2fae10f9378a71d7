"""The O(N) neighbour lists of large packings against every pair: the cell grid's candidate
list (granforce.dem.geometry.contacts.build_pairs above CELL_LIST_FROM disks), the contact network's and
the rearrangement test's k-d trees, each the same, in the same order, as the all-pairs result."""
from __future__ import annotations

import numpy as np
import pytest

from granforce.dem.geometry import contacts
from granforce.dem.geometry import rearranged as rearr
from granforce.dem.scene import lattice_scene


def _scene(L: int, poly: float):
    rows = tuple(L if r % 2 == 0 else L - 1 for r in range(L))
    return lattice_scene(rows=rows, polydispersity=poly, seed=3, load=0.002 * L, vacancies=(5, 17))


def _brute_candidates(q, radius, active, skin):
    n = radius.size
    x, y = q[0:2 * n:2], q[1:2 * n:2]
    out = []
    for i in range(n):
        for j in range(i + 1, n):
            if not (active[i] and active[j]):
                continue
            cut = (radius[i] + radius[j]) * (1.0 + skin)
            dx, dy = x[j] - x[i], y[j] - y[i]
            if abs(dx) < cut and dx * dx + dy * dy < cut * cut:
                out.append((i, j))
    return np.array(out, np.int64).reshape(-1, 2)


@pytest.mark.parametrize("L,poly,shake", [(9, 0.0, 0.0), (12, 0.05, 0.2), (21, 0.1, 0.35)])
def test_the_cell_grid_lists_the_pairs_every_pair_would(L, poly, shake):
    scene = _scene(L, poly)
    assert scene.n > contacts.CELL_LIST_FROM
    q = scene.q0 + shake * np.random.default_rng(L).standard_normal(scene.q0.size)
    pairs = np.zeros((20 * scene.n, 2), np.int64)
    ref = np.empty_like(q)
    m = contacts.build_pairs(q, scene.radius, scene.active, contacts.SKIN, pairs, ref)
    np.testing.assert_array_equal(pairs[:m], _brute_candidates(q, scene.radius, scene.active, contacts.SKIN))
    np.testing.assert_array_equal(ref, q)
    # too small a capacity is reported, not overrun
    assert contacts.build_pairs(q, scene.radius, scene.active, contacts.SKIN, pairs[:m - 1], ref) == -1


def test_the_contact_network_and_the_rearrangement_test_of_a_large_packing_are_every_pair_s(monkeypatch):
    scene = _scene(21, 0.05)
    rng = np.random.default_rng(0)
    q = scene.q0.copy()
    q[1:2 * scene.n:2] -= 0.1      # every disk pressed onto the floor, the lattice kept: no new contact
    moved = q + 0.02 * rng.standard_normal(q.size)
    moved[2 * 40:2 * 40 + 2] = moved[2 * 42:2 * 42 + 2] - [0.6, 0.0]   # onto a disk two places along its row
    states = np.stack([q, moved])
    k = np.where(rng.random(scene.n) < 0.5, 3.0, 1.0)
    big = [contacts.contact_network(s, k, scene.radius, scene.active, scene.width) for s in states]
    flags_big = rearr.rearranged(scene, states)
    monkeypatch.setattr(contacts, "CELL_LIST_FROM", 10 ** 9)   # the all-pairs paths
    small = [contacts.contact_network(s, k, scene.radius, scene.active, scene.width) for s in states]
    flags_small = rearr.rearranged(scene, states)
    for a, b in zip(big, small):
        for field in ("i", "j", "force", "point", "normal"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    np.testing.assert_array_equal(flags_big, flags_small)
    assert flags_big.tolist() == [False, True]
