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

from granforce.dem.jit import kernel

SKIN = 0.6


@kernel
def build_pairs(q, radius, active, skin, pairs, ref):
    """Fill ``pairs`` with candidate pairs (i < j); return their count, or -1 when the
    capacity is too small. ``ref`` records the positions the list was built at."""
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
            cut = (radius[i] + radius[j]) * (1.0 + skin)
            dx = q[2 * j] - q[2 * i]
            if abs(dx) >= cut:
                continue
            dy = q[2 * j + 1] - q[2 * i + 1]
            if dx * dx + dy * dy < cut * cut:
                if count >= cap:
                    return -1
                pairs[count, 0] = i
                pairs[count, 1] = j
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


def contact_network(q: np.ndarray, k: np.ndarray, radius: np.ndarray, active: np.ndarray, width: float) -> ContactNetwork:
    """All overlapping pairs, found by brute force (done once per reported solve)."""
    n = radius.size
    x = q[0:2 * n:2]
    y = q[1:2 * n:2]
    wall = q[2 * n]
    rows_i, rows_j, forces, points, normals = [], [], [], [], []
    idx = np.flatnonzero(active)
    dx = x[None, idx] - x[idx, None]
    dy = y[None, idx] - y[idx, None]
    dist = np.hypot(dx, dy)
    s = radius[idx, None] + radius[None, idx]
    a, b = np.nonzero(np.triu(dist < s, 1))
    for u, v in zip(a, b):
        i, j = idx[u], idx[v]
        r = dist[u, v]
        d = s[u, v] - r
        c = k[i] * k[j] / (k[i] + k[j]) * np.sqrt(radius[i] * radius[j] / (radius[i] + radius[j]))
        nrm = np.array([dx[u, v], dy[u, v]]) / r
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
