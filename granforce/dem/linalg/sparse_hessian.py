"""The Hessian of the Hertz energy as a sparse matrix with a fixed pattern, for packings too
large for the band (granforce.dem.static.large).

The pattern is fixed by the candidate list, not by the contacts: every listed pair gets its
2x2 block whether it touches or not, so the pattern, and with it the fill-reducing order and
the symbolic factorisation, stays the same for as long as the list does. Entries are the upper
triangle (row <= col) in CSC order; a kernel adds every contact's terms straight into the data
array through ``slot``. Each contact's terms come from the functions forces.forces_energy_stiffness uses, so the law is
written once.

Entry numbering, before CSC order: 3 per particle (xx, xy, yy), 4 per listed pair (the lower
particle's x, y against the higher's x, y), one per particle that may touch the top wall, and
the wall's own diagonal last.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from granforce.dem.forces import external_forces, pair_contact, wall_contacts
from granforce.dem.jit import kernel

# a particle whose top is within this many of its radii of the top wall at list time is given
# a wall entry; one that touches without it asks for a new pattern (NEED_PATTERN)
WALL_REACH = 1.0


@kernel
def _entries(pairs, npairs, wall_entry, n):
    count = 3 * n + 4 * npairs + 1
    for i in range(n):
        if wall_entry[i] >= 0:
            count += 1
    rows = np.empty(count, np.int64)
    cols = np.empty(count, np.int64)
    for i in range(n):
        rows[3 * i], cols[3 * i] = 2 * i, 2 * i
        rows[3 * i + 1], cols[3 * i + 1] = 2 * i, 2 * i + 1
        rows[3 * i + 2], cols[3 * i + 2] = 2 * i + 1, 2 * i + 1
    for c in range(npairs):
        lo = min(pairs[c, 0], pairs[c, 1])
        hi = max(pairs[c, 0], pairs[c, 1])
        e = 3 * n + 4 * c
        rows[e], cols[e] = 2 * lo, 2 * hi
        rows[e + 1], cols[e + 1] = 2 * lo, 2 * hi + 1
        rows[e + 2], cols[e + 2] = 2 * lo + 1, 2 * hi
        rows[e + 3], cols[e + 3] = 2 * lo + 1, 2 * hi + 1
    e = 3 * n + 4 * npairs
    for i in range(n):
        if wall_entry[i] >= 0:
            wall_entry[i] = e
            rows[e], cols[e] = 2 * i + 1, 2 * n
            e += 1
    rows[e], cols[e] = 2 * n, 2 * n
    return rows, cols


@dataclass(frozen=True, eq=False)
class HessianPattern:
    """The CSC structure of one candidate list's Hessian (upper triangle)."""

    indptr: np.ndarray
    indices: np.ndarray
    slot: np.ndarray        # entry number -> position in the CSC data array
    rows: np.ndarray        # (entries,) in entry order: for pinning
    cols: np.ndarray
    wall_entry: np.ndarray  # (n,) entry number of (2i+1, wall), or -1
    size: int

    def matrix(self, data: np.ndarray) -> sp.csc_matrix:
        return sp.csc_matrix((data, self.indices, self.indptr), shape=(self.size, self.size))


def hessian_pattern(q, radius, active, pairs, npairs: int) -> HessianPattern:
    n = radius.size
    wall = q[2 * n]
    near = active & (q[1:2 * n:2] + (1.0 + WALL_REACH) * radius > wall)
    wall_entry = np.where(near, 0, -1).astype(np.int64)
    rows, cols = _entries(pairs, npairs, wall_entry, n)
    order = np.lexsort((rows, cols))
    slot = np.empty_like(order)
    slot[order] = np.arange(order.size)
    m = 2 * n + 1
    indptr = np.zeros(m + 1, np.int64)
    np.add.at(indptr, cols + 1, 1)
    np.cumsum(indptr, out=indptr)
    return HessianPattern(indptr, rows[order].copy(), slot, rows, cols, wall_entry, m)


@kernel
def forces_energy_hessian(q, k, radius, active, pairs, cpair, npairs, width, fext, wall_entry, slot, f, data):
    """Forces, energy and Hessian values in the pattern's data array; returns (energy, ok):
    ok is False when a particle without a wall entry touches the top wall. Each contact's terms
    are forces.forces_energy_stiffness's (forces.pair_contact, wall_contacts)."""
    n = radius.size
    energy = external_forces(q, fext, f)
    for e in range(data.size):
        data[e] = 0.0
    for c in range(npairs):
        i = pairs[c, 0]
        j = pairs[c, 1]
        touching, en, kxx, kyy, kxy = pair_contact(q, radius, cpair[c], i, j, f)
        if touching:
            energy += en
            data[slot[3 * i]] += kxx
            data[slot[3 * i + 1]] += kxy
            data[slot[3 * i + 2]] += kyy
            data[slot[3 * j]] += kxx
            data[slot[3 * j + 1]] += kxy
            data[slot[3 * j + 2]] += kyy
            e = 3 * n + 4 * c
            data[slot[e]] -= kxx
            data[slot[e + 1]] -= kxy
            data[slot[e + 2]] -= kxy
            data[slot[e + 3]] -= kyy
    ok = True
    for i in range(n):
        if not active[i]:
            continue
        energy, s_left, s_right, s_floor, s_top = wall_contacts(q, k[i], radius[i], i, width, f, energy)
        data[slot[3 * i]] += s_left + s_right
        data[slot[3 * i + 2]] += s_floor
        if s_top > 0.0:
            if wall_entry[i] < 0:
                ok = False
                continue
            data[slot[3 * i + 2]] += s_top
            data[slot[data.size - 1]] += s_top
            data[slot[wall_entry[i]]] -= s_top
    return energy, ok


@kernel
def diagonal(n_dof, slot, data):
    """The Hessian's diagonal from the data array (the wall's is the last entry)."""
    out = np.zeros(n_dof)
    n = (n_dof - 1) // 2
    for i in range(n):
        out[2 * i] = data[slot[3 * i]]
        out[2 * i + 1] = data[slot[3 * i + 2]]
    out[n_dof - 1] = data[slot[data.size - 1]]
    return out


@kernel
def pin(rows, cols, slot, pinned, data):
    """Rows and columns of pinned dofs become the identity's."""
    for e in range(rows.size):
        if pinned[rows[e]] or pinned[cols[e]]:
            data[slot[e]] = 1.0 if rows[e] == cols[e] else 0.0


@kernel
def shift_diagonal(n_dof, slot, data, shift):
    n = (n_dof - 1) // 2
    for i in range(n):
        data[slot[3 * i]] += shift
        data[slot[3 * i + 2]] += shift
    data[slot[data.size - 1]] += shift
