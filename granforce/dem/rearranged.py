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
    walls = np.stack([x - r, scene.width - x - r, y - r, scene.q0[2 * n] - y - r], axis=1) < BOND_GAP
    return np.stack([i[far], j[far]], axis=1), walls & scene.active[:, None]


def rearranged(scene: Scene, q: np.ndarray) -> np.ndarray:
    """(g,) bool for states q (g, 2n+1): a contact the lattice does not have, or a bottom-row
    disk off the floor."""
    q = np.atleast_2d(q)
    n = scene.n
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
