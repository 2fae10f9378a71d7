"""The vibration scene's kernels: harmonic contacts in a box periodic in x between a fixed
bottom and a fixed top wall, the (harmonic, periodic x, fixed top) specialisation of the one
core (docs/solver.md, "One core"): the contact list, the forces and the banded Hessian.

The law is :mod:`granforce.dem.laws.normal`'s ``harmonic`` (pair energy 0.5 k_ij (1 - r/D)^2,
wall energy 0.5 k_i (1 - g/R)^2, R = D/2, g the distance to the wall), k_ij by the scene's
pair-stiffness rule; the geometry (minimum image, wall gaps) is :mod:`granforce.dem.geometry.boundary`'s.
The candidate list holds the pairs within 1.2 D; callers rebuild it once any disk has moved
more than half the skin since it was built, so it never misses a contact.

Every minimum image here multiplies by 1/lx, where the list and the Hessian once divided by lx.
The two roundings differ only within an ulp of half a period, and a pair that far apart is
neither listed nor in contact, nor a move that long within the skin, as long as lx > 2.4 D
(true of every lattice of 3 columns or more below a compression of about 0.5): no result moves.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.geometry.boundary import BOTTOM, TOP, min_image, wall_gap
from granforce.dem.jit import kernel
from granforce.dem.laws.normal import (harmonic_pair_curvatures, harmonic_pair_force, harmonic_wall_force,
                                       harmonic_wall_stiffness, pair_stiffness)

LIST_FACTOR = 1.2


@kernel
def build_list(q, n, diameter, lx, pairs):
    """Pairs (i < j) within LIST_FACTOR D under the minimum image in x; returns their count."""
    r_list = LIST_FACTOR * diameter
    inv_lx = 1.0 / lx
    m = 0
    for i in range(n):
        for j in range(i + 1, n):
            dy = q[2 * j + 1] - q[2 * i + 1]
            if abs(dy) < r_list:
                dx = min_image(q[2 * j] - q[2 * i], lx, inv_lx)
                if abs(dx) < r_list and dx * dx + dy * dy < r_list * r_list:
                    if m < pairs.shape[0]:
                        pairs[m, 0] = i
                        pairs[m, 1] = j
                    m += 1
    return m


@kernel
def list_stale(q, q_list, n, diameter, lx):
    """True once some disk has moved more than half the skin since the list was built."""
    half_skin = 0.5 * (LIST_FACTOR - 1.0) * diameter
    inv_lx = 1.0 / lx
    for i in range(n):
        dx = min_image(q[2 * i] - q_list[2 * i], lx, inv_lx)
        dy = q[2 * i + 1] - q_list[2 * i + 1]
        if dx * dx + dy * dy > half_skin * half_skin:
            return True
    return False


@kernel
def forces(q, f, n, diameter, lx, ly, k, tenths, rule, pairs, n_pairs):
    """f = -dE/dq, walls first and then the listed pairs in order (the authors' order of
    summation). Returns the number of contacts."""
    for a in range(2 * n):
        f[a] = 0.0
    r = 0.5 * diameter
    inv_r = 1.0 / r
    inv_d = 1.0 / diameter
    inv_lx = 1.0 / lx
    cont = 0
    for i in range(n):
        y = q[2 * i + 1]
        d_up = wall_gap(TOP, y, ly)
        if d_up < r:
            f[2 * i + 1] -= harmonic_wall_force(k[i], d_up, inv_r)
            cont += 1
        d_bot = wall_gap(BOTTOM, y, ly)
        if d_bot < r:
            f[2 * i + 1] += harmonic_wall_force(k[i], d_bot, inv_r)
            cont += 1
    for p in range(n_pairs):
        i = pairs[p, 0]
        j = pairs[p, 1]
        dy = q[2 * j + 1] - q[2 * i + 1]
        if abs(dy) < diameter:
            dx = min_image(q[2 * j] - q[2 * i], lx, inv_lx)
            if abs(dx) < diameter:
                dist2 = dx * dx + dy * dy
                if dist2 < diameter * diameter:
                    c = harmonic_pair_force(pair_stiffness(tenths[i], tenths[j], k[i], k[j], rule), inv_d,
                                            1.0 / np.sqrt(dist2))
                    f[2 * i] += c * dx
                    f[2 * j] -= c * dx
                    f[2 * i + 1] += c * dy
                    f[2 * j + 1] -= c * dy
                    cont += 1
    return cont


@kernel
def hessian_band(q, band, n, diameter, lx, ly, k, tenths, rule, pairs, n_pairs, slot):
    """Upper band storage of d2E/dq2 with disk i at dofs 2 slot[i], 2 slot[i] + 1:
    band[a, t] = H[a, a + t]. Returns False when a contact couples dofs farther apart than the
    band holds (it cannot happen near the lattice)."""
    w = band.shape[1] - 1
    for a in range(band.shape[0]):
        for t in range(w + 1):
            band[a, t] = 0.0
    r = 0.5 * diameter
    inv_lx = 1.0 / lx
    for i in range(n):
        y = q[2 * i + 1]
        if wall_gap(TOP, y, ly) < r:
            band[2 * slot[i] + 1, 0] += harmonic_wall_stiffness(k[i], r)
        if wall_gap(BOTTOM, y, ly) < r:
            band[2 * slot[i] + 1, 0] += harmonic_wall_stiffness(k[i], r)
    ok = True
    for p in range(n_pairs):
        i = pairs[p, 0]
        j = pairs[p, 1]
        dy = q[2 * j + 1] - q[2 * i + 1]
        dx = min_image(q[2 * j] - q[2 * i], lx, inv_lx)
        dist = np.sqrt(dx * dx + dy * dy)
        if dist < diameter:
            a = 2 * min(slot[i], slot[j])
            b = 2 * max(slot[i], slot[j])
            if b - a + 1 > w:
                ok = False
                continue
            d2, d1 = harmonic_pair_curvatures(pair_stiffness(tenths[i], tenths[j], k[i], k[j], rule), dist, diameter)
            nx = dx / dist
            ny = dy / dist
            hxx = d2 * nx * nx + d1 * (1.0 - nx * nx)
            hyy = d2 * ny * ny + d1 * (1.0 - ny * ny)
            hxy = (d2 - d1) * nx * ny
            band[a, 0] += hxx
            band[a, 1] += hxy
            band[a + 1, 0] += hyy
            band[b, 0] += hxx
            band[b, 1] += hxy
            band[b + 1, 0] += hyy
            off = b - a
            band[a, off] -= hxx
            band[a, off + 1] -= hxy
            band[a + 1, off - 1] -= hxy
            band[a + 1, off] -= hyy
    return ok
