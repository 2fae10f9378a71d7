"""Candidate contact lists and the contact network of a solved state.

The candidate list holds every disk pair within ``(R_i + R_j)(1 + skin)`` at build time; it
stays valid while no disk has moved more than a quarter of the smallest skin gap since then,
because two disks then cannot have closed that gap. The skin is as wide as a triangular
lattice allows (next-nearest neighbours sit at sqrt(3) D) so that a whole relaxation from the
touching lattice, top-row travel included, runs on the list it started with. Disk-wall pairs are not listed: every
one is checked by the force kernel.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.dem.jit import inlined_kernel, kernel

SKIN = 0.6


# above this many disks the candidate list comes from a cell grid, O(N), not from every pair
CELL_LIST_FROM = 64


@inlined_kernel
def is_candidate(q, radius, skin, i, j):
    """Disks i and j closer than (R_i + R_j)(1 + skin)."""
    cut = (radius[i] + radius[j]) * (1.0 + skin)
    dx = q[2 * j] - q[2 * i]
    if abs(dx) >= cut:
        return False
    dy = q[2 * j + 1] - q[2 * i + 1]
    return dx * dx + dy * dy < cut * cut


@kernel
def build_pairs(q, radius, active, skin, pairs, ref):
    """Fill ``pairs`` with candidate pairs (i < j, in (i, j) order); return their count, or -1
    when the capacity is too small. ``ref`` records the positions the list was built at."""
    if radius.size > CELL_LIST_FROM:
        return _cell_pairs(q, radius, active, skin, pairs, ref)
    n = radius.size
    count = 0
    cap = pairs.shape[0]
    for a in range(q.size):
        ref[a] = q[a]
    for i in range(n):
        if not active[i]:
            continue
        for j in range(i + 1, n):
            if not active[j]:
                continue
            if is_candidate(q, radius, skin, i, j):
                if count >= cap:
                    return -1
                pairs[count, 0] = i
                pairs[count, 1] = j
                count += 1
    return count


@kernel
def _cell_pairs(q, radius, active, skin, pairs, ref):
    """The same list as the all-pairs loop, from a grid of cells at least one cutoff wide: each
    disk looks at its own and the eight neighbouring cells, and its partners j > i are sorted,
    so that the list, and every solve on it, is the same to the bit."""
    n = radius.size
    for a in range(q.size):
        ref[a] = q[a]
    rmax = 0.0
    xmin, ymin, xmax, ymax = np.inf, np.inf, -np.inf, -np.inf
    for i in range(n):
        if active[i]:
            rmax = max(rmax, radius[i])
            xmin = min(xmin, q[2 * i])
            xmax = max(xmax, q[2 * i])
            ymin = min(ymin, q[2 * i + 1])
            ymax = max(ymax, q[2 * i + 1])
    if not rmax > 0.0:
        return 0
    size = 2.0 * rmax * (1.0 + skin)
    nx = int((xmax - xmin) / size) + 1
    ny = int((ymax - ymin) / size) + 1
    cell = np.empty(n, np.int64)
    start = np.zeros(nx * ny + 1, np.int64)
    for i in range(n):
        if active[i]:
            c = int((q[2 * i] - xmin) / size) * ny + int((q[2 * i + 1] - ymin) / size)
            cell[i] = c
            start[c + 1] += 1
        else:
            cell[i] = -1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    members = np.empty(start[nx * ny], np.int64)
    fill = start[:-1].copy()
    for i in range(n):
        if cell[i] >= 0:
            members[fill[cell[i]]] = i
            fill[cell[i]] += 1
    found = np.empty(n, np.int64)
    count = 0
    cap = pairs.shape[0]
    for i in range(n):
        if cell[i] < 0:
            continue
        cx = cell[i] // ny
        cy = cell[i] % ny
        m = 0
        for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
            for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
                c = gx * ny + gy
                for s in range(start[c], start[c + 1]):
                    j = members[s]
                    if j <= i:
                        continue
                    if is_candidate(q, radius, skin, i, j):
                        found[m] = j
                        m += 1
        if count + m > cap:
            return -1
        part = np.sort(found[:m])
        for t in range(m):
            pairs[count, 0] = i
            pairs[count, 1] = part[t]
            count += 1
    return count


@kernel
def move_limit2(radius, skin):
    """Squared displacement since the list was built beyond which it may miss a contact."""
    rmin = radius[0]
    for i in range(radius.size):
        if radius[i] < rmin:
            rmin = radius[i]
    limit = 0.5 * skin * rmin
    return limit * limit


@kernel
def list_still_valid(q, ref, radius, skin):
    """True while no disk has moved far enough to close a listed-out gap."""
    n = radius.size
    limit2 = move_limit2(radius, skin)
    for i in range(n):
        dx = q[2 * i] - ref[2 * i]
        dy = q[2 * i + 1] - ref[2 * i + 1]
        if dx * dx + dy * dy > limit2:
            return False
    return True


@kernel
def band_width(pairs, npairs, q, radius, active):
    """Lower band storage width (number of stored diagonals) the Hessian needs: the widest
    listed pair, and the wall (last dof) with every particle within a radius of touching it."""
    w = 2
    for c in range(npairs):
        off = 2 * abs(pairs[c, 1] - pairs[c, 0]) + 2
        if off > w:
            w = off
    n = radius.size
    wall = q[2 * n]
    for i in range(n):
        if active[i] and q[2 * i + 1] + 2.0 * radius[i] > wall:
            w = max(w, 2 * n - 2 * i)
    return w


@dataclass(frozen=True)
class ContactNetwork:
    """Every contact carrying force in a solved state. Walls are negative indices:
    -1 left, -2 right, -3 bottom, -4 top."""

    i: np.ndarray            # (m,) first body (a particle)
    j: np.ndarray            # (m,) second body (a particle or a wall)
    force: np.ndarray        # (m,) normal force, units of k_soft D^2
    point: np.ndarray        # (m, 2) contact point
    normal: np.ndarray       # (m, 2) unit normal from i towards j

    WALL_NAMES = {-1: "left", -2: "right", -3: "bottom", -4: "top"}


def overlapping_pairs(x, y, radius, idx) -> np.ndarray:
    """(m, 2) overlapping pairs i < j of the disks ``idx``, in (i, j) order: every pair for a
    small packing, a k-d tree (O(N log N)) for a large one, where an N x N array would not fit."""
    if idx.size <= CELL_LIST_FROM:
        dx = x[None, idx] - x[idx, None]
        dy = y[None, idx] - y[idx, None]
        s = radius[idx, None] + radius[None, idx]
        a, b = np.nonzero(np.triu(np.hypot(dx, dy) < s, 1))
        return np.stack([idx[a], idx[b]], axis=1)
    from scipy.spatial import cKDTree

    cand = cKDTree(np.column_stack([x[idx], y[idx]])).query_pairs(2.0 * radius[idx].max(), output_type="ndarray")
    i, j = idx[cand[:, 0]], idx[cand[:, 1]]
    i, j = np.minimum(i, j), np.maximum(i, j)
    keep = np.hypot(x[j] - x[i], y[j] - y[i]) < radius[i] + radius[j]
    out = np.stack([i[keep], j[keep]], axis=1)
    return out[np.lexsort((out[:, 1], out[:, 0]))]


def contact_network(q: np.ndarray, k: np.ndarray, radius: np.ndarray, active: np.ndarray, width: float) -> ContactNetwork:
    """All overlapping pairs (done once per reported solve)."""
    n = radius.size
    x = q[0:2 * n:2]
    y = q[1:2 * n:2]
    wall = q[2 * n]
    rows_i, rows_j, forces, points, normals = [], [], [], [], []
    idx = np.flatnonzero(active)
    for i, j in overlapping_pairs(x, y, radius, idx):
        dxy = np.array([x[j] - x[i], y[j] - y[i]])
        r = float(np.hypot(dxy[0], dxy[1]))
        d = radius[i] + radius[j] - r
        c = k[i] * k[j] / (k[i] + k[j]) * np.sqrt(radius[i] * radius[j] / (radius[i] + radius[j]))
        nrm = dxy / r
        rows_i.append(i), rows_j.append(j), forces.append(c * d**1.5)
        points.append(np.array([x[i], y[i]]) + nrm * (radius[i] - d / 2)), normals.append(nrm)
    for i in idx:
        kw = k[i] * np.sqrt(radius[i])
        for wall_id, d, nrm, pt in (
            (-1, radius[i] - x[i], (-1.0, 0.0), (0.0, y[i])),
            (-2, x[i] + radius[i] - width, (1.0, 0.0), (width, y[i])),
            (-3, radius[i] - y[i], (0.0, -1.0), (x[i], 0.0)),
            (-4, y[i] + radius[i] - wall, (0.0, 1.0), (x[i], wall)),
        ):
            if d > 0:
                rows_i.append(i), rows_j.append(wall_id), forces.append(kw * d**1.5)
                points.append(np.array(pt)), normals.append(np.array(nrm))
    m = len(forces)
    return ContactNetwork(
        np.asarray(rows_i, dtype=np.int64).reshape(m),
        np.asarray(rows_j, dtype=np.int64).reshape(m),
        np.asarray(forces, dtype=float).reshape(m),
        np.asarray(points, dtype=float).reshape(m, 2),
        np.asarray(normals, dtype=float).reshape(m, 2),
    )


def rattlers(network: ContactNetwork, active: np.ndarray) -> np.ndarray:
    """Active particles that carry no force (no contact)."""
    n = active.size
    touched = np.zeros(n, dtype=bool)
    touched[network.i] = True
    touched[network.j[network.j >= 0]] = True
    return np.flatnonzero(active & ~touched)
