"""Has a solved state left the lattice's contact network?

The lattice's bonds are the body pairs (two disks, or a disk and a wall) whose gap in the
touching lattice, the start of every relaxation, is under ``BOND_GAP``: nearest neighbours
(gap 0, or the polydispersity's few per cent), a long row's end disks and the side walls, the
bottom row and the floor, the top row and the top wall. Next-nearest neighbours sit sqrt(3) - 1
= 0.73 D apart and a short row's end disks 0.5 D from the side walls, so a contact across any
other pair means a disk has moved past a neighbour: the packing has rearranged. That covers
the paper's high-load collapse (a disk squeezed down onto the floor) and a pressed disk sliding
into the gap at a side wall, and it says nothing about a lattice contact that merely opens,
which happens in ordinary states (a short row's horizontal contacts, a stiff disk lifting off
a softer neighbour). The one lost bond that does count is a bottom-row disk's floor contact,
as before this module: the reported values are those contacts' forces.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.scene import Scene

BOND_GAP = 0.25   # units of D: a gap in the touching lattice under this is a lattice bond
_CHUNK = 8192     # genomes per pass, to keep the (genomes, pairs) arrays small


def lattice_bonds(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """(pairs, walls): pairs an (m, 2) array of the disk pairs (i < j, both active) that are
    not lattice bonds, walls an (n, 4) bool array, True where a disk and a wall (left, right,
    bottom, top) are a lattice bond."""
    n = scene.n
    x = scene.q0[0:2 * n:2]
    y = scene.q0[1:2 * n:2]
    r = scene.radius
    i, j = np.triu_indices(n, 1)
    keep = scene.active[i] & scene.active[j]
    i, j = i[keep], j[keep]
    gap = np.hypot(x[j] - x[i], y[j] - y[i]) - r[i] - r[j]
    far = gap >= BOND_GAP
    return np.stack([i[far], j[far]], axis=1), lattice_bonds_walls(scene)


def _bond_keys(scene: Scene) -> np.ndarray:
    """Sorted keys i * n + j (i < j) of the lattice's disk-disk bonds, from a k-d tree."""
    from scipy.spatial import cKDTree

    n = scene.n
    idx = np.flatnonzero(scene.active)
    x, y, r = scene.q0[0:2 * n:2], scene.q0[1:2 * n:2], scene.radius
    cand = cKDTree(np.column_stack([x[idx], y[idx]])).query_pairs(2.0 * r[idx].max() + BOND_GAP,
                                                                  output_type="ndarray")
    i, j = idx[cand[:, 0]], idx[cand[:, 1]]
    i, j = np.minimum(i, j), np.maximum(i, j)
    bond = np.hypot(x[j] - x[i], y[j] - y[i]) - r[i] - r[j] < BOND_GAP
    return np.sort(i[bond] * n + j[bond])


def _rearranged_large(scene: Scene, q: np.ndarray) -> np.ndarray:
    """The same test for a packing too large to list every pair that is not a bond: the
    overlapping pairs of each state (k-d tree) against the lattice's bonds."""
    from granforce.dem.geometry.contacts import overlapping_pairs

    n = scene.n
    keys = _bond_keys(scene)
    walls = lattice_bonds_walls(scene)
    r = scene.radius
    idx = np.flatnonzero(scene.active)
    bottom = scene.bottom[scene.active[scene.bottom]]
    out = np.zeros(q.shape[0], dtype=bool)
    for g, state in enumerate(q):
        x, y, top = state[0:2 * n:2], state[1:2 * n:2], state[2 * n]
        pairs = overlapping_pairs(x, y, r, idx)
        hit = bool(pairs.size) and not np.isin(pairs[:, 0] * n + pairs[:, 1], keys).all()
        overlaps = np.stack([r - x, x + r - scene.width, r - y, y + r - top], axis=1) > 0.0
        hit = hit or bool(np.any(overlaps & ~walls & scene.active[:, None]))
        out[g] = hit or bool(np.any(y[bottom] >= r[bottom]))
    return out


def lattice_bonds_walls(scene: Scene) -> np.ndarray:
    """The walls half of :func:`lattice_bonds`, O(N): (n, 4) bool."""
    n = scene.n
    x = scene.q0[0:2 * n:2]
    y = scene.q0[1:2 * n:2]
    r = scene.radius
    walls = np.stack([x - r, scene.width - x - r, y - r, scene.q0[2 * n] - y - r], axis=1) < BOND_GAP
    return walls & scene.active[:, None]


def rearranged(scene: Scene, q: np.ndarray) -> np.ndarray:
    """(g,) bool for states q (g, 2n+1): a contact the lattice does not have, or a bottom-row
    disk off the floor."""
    from granforce.dem.geometry.contacts import CELL_LIST_FROM

    q = np.atleast_2d(q)
    n = scene.n
    if n > CELL_LIST_FROM:
        return _rearranged_large(scene, q)
    pairs, walls = lattice_bonds(scene)
    r = scene.radius
    active = scene.active
    bottom = scene.bottom[active[scene.bottom]]
    out = np.zeros(q.shape[0], dtype=bool)
    for lo in range(0, q.shape[0], _CHUNK):
        qc = q[lo:lo + _CHUNK]
        x = qc[:, 0:2 * n:2]
        y = qc[:, 1:2 * n:2]
        top = qc[:, 2 * n:2 * n + 1]
        i, j = pairs[:, 0], pairs[:, 1]
        dist2 = (x[:, j] - x[:, i]) ** 2 + (y[:, j] - y[:, i]) ** 2
        hit = np.any(dist2 < (r[i] + r[j]) ** 2, axis=1)
        overlaps = np.stack([r - x, x + r - scene.width, r - y, y + r - top], axis=2) > 0.0
        hit |= np.any(overlaps & ~walls[None] & active[None, :, None], axis=(1, 2))
        hit |= np.any(y[:, bottom] >= r[bottom], axis=1)
        out[lo:lo + _CHUNK] = hit
    return out
