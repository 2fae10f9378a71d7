"""The DEM kernels over LANES genomes at once, for SIMD.

Every genome of the paper's scene starts from the same touching lattice and, along the default
solver's common path, works on the same candidate list and band. So the kernels of
``granforce.dem.forces`` and ``granforce.dem.linalg.banded`` can run on several genomes in step, the
genome as the innermost (contiguous) index: arrays are (dofs, LANES), the band
(dofs, width, LANES), and each inner loop over the lanes is one vector instruction.

Each lane does exactly the arithmetic of the one-genome kernel, in the same order, so its
bits are the one-genome kernel's. A lane's contact that is open adds an exact zero where the
one-genome kernel skips it, and a band wider than a lane needs holds exact zeros: neither
changes a bit of a result.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.geometry.boundary import BOTTOM, LEFT, RIGHT, wall_overlap
from granforce.dem.geometry.contacts import SKIN, build_pairs
from granforce.dem.jit import kernel
from granforce.dem.laws.normal import (hertz_energy, hertz_force, hertz_pair_lateral, hertz_pair_stiffness,
                                       hertz_wall_stiffness, reduced_radius, series)

LANES = 8


@kernel
def pair_constants_lanes(k, radius, pairs, npairs, out):
    W = k.shape[1]
    for c in range(npairs):
        i = pairs[c, 0]
        j = pairs[c, 1]
        reff = np.sqrt(reduced_radius(radius[i], radius[j]))
        for lane in range(W):
            out[c, lane] = series(k[i, lane], k[j, lane]) * reff


# a wall candidate's kind is granforce.dem.geometry.boundary's wall number, the order in which the
# one-genome kernel visits them


# A disk within WALL_REACH (units of length, the disk diameter is 1) of a wall is that wall's
# candidate. The list holds while neither any disk nor the top wall has moved WALL_REACH / 2
# from where the list was built: no gap wider than WALL_REACH can close.
WALL_REACH = 0.5


@kernel
def wall_candidates(q, radius, active, width, walls):
    """Fill ``walls`` (rows: particle, wall kind) with the disk-wall pairs less than
    WALL_REACH apart; return their count. The lane kernels skip the walls a disk cannot reach,
    where the one-genome kernel checks all four and adds nothing for them."""
    n = radius.size
    wall = q[2 * n]
    count = 0
    for i in range(n):
        if not active[i]:
            continue
        for kind in range(4):
            if wall_overlap(kind, radius[i], q[2 * i], q[2 * i + 1], width, wall)[0] > -WALL_REACH:
                walls[count, 0] = i
                walls[count, 1] = kind
                count += 1
    return count


@kernel
def shared_lists(q0, radius, active, width):
    """The lists every lane starts from, built at the touching lattice: (pairs, npairs, walls,
    nwalls); npairs is -1 where the capacity does not suffice."""
    n = radius.size
    pairs = np.zeros((12 * n + 16, 2), dtype=np.int64)
    npairs = build_pairs(q0, radius, active, SKIN, pairs, np.zeros(q0.size))
    walls = np.zeros((4 * n, 2), dtype=np.int64)
    nwalls = wall_candidates(q0, radius, active, width, walls)
    return pairs, npairs, walls, nwalls


@kernel
def forces_lanes(q, k, radius, pairs, cpair, npairs, walls, nwalls, width, fext, f):
    """The forces of ``forces_energy`` per lane, f (dofs, W), over the candidate pairs and wall
    candidates. No energy: FIRE does not need it, and a force's bits do not depend on it."""
    W = q.shape[1]
    n = radius.size
    m = 2 * n + 1
    for a in range(m):
        for lane in range(W):
            f[a, lane] = fext[a]
    for c in range(npairs):
        i = pairs[c, 0]
        j = pairs[c, 1]
        s = radius[i] + radius[j]
        for lane in range(W):
            dx = q[2 * j, lane] - q[2 * i, lane]
            dy = q[2 * j + 1, lane] - q[2 * i + 1, lane]
            r2 = dx * dx + dy * dy
            touching = r2 < s * s
            r = np.sqrt(r2)
            d = s - r if touching else 0.0
            fm = hertz_force(cpair[c, lane], d)
            fx = fm * dx / r
            fy = fm * dy / r
            f[2 * i, lane] -= fx
            f[2 * i + 1, lane] -= fy
            f[2 * j, lane] += fx
            f[2 * j + 1, lane] += fy
    for c in range(nwalls):
        i = walls[c, 0]
        kind = walls[c, 1]
        ri = radius[i]
        sri = np.sqrt(ri)
        # each overlap rounded as the one-genome kernel rounds it
        if kind == LEFT:
            for lane in range(W):
                d = max(ri - q[2 * i, lane], 0.0)
                f[2 * i, lane] += hertz_force(k[i, lane] * sri, d)
        elif kind == RIGHT:
            for lane in range(W):
                d = max(q[2 * i, lane] + ri - width, 0.0)
                f[2 * i, lane] -= hertz_force(k[i, lane] * sri, d)
        elif kind == BOTTOM:
            for lane in range(W):
                d = max(ri - q[2 * i + 1, lane], 0.0)
                f[2 * i + 1, lane] += hertz_force(k[i, lane] * sri, d)
        else:
            for lane in range(W):
                d = max(q[2 * i + 1, lane] + ri - q[2 * n, lane], 0.0)
                fm = hertz_force(k[i, lane] * sri, d)
                f[2 * i + 1, lane] -= fm
                f[2 * n, lane] += fm


@kernel
def forces_stiffness_lanes(q, k, radius, pairs, cpair, npairs, walls, nwalls, width, fext, f, band, energy, need):
    """``forces_energy_stiffness`` per lane over the candidate pairs and wall candidates;
    need[l] > 0 where a lane's top-wall contact does not fit the band (its band is then
    invalid)."""
    W = q.shape[1]
    n = radius.size
    m = 2 * n + 1
    nb = band.shape[1]
    for a in range(m):
        for lane in range(W):
            f[a, lane] = fext[a]
        for b in range(nb):
            for lane in range(W):
                band[a, b, lane] = 0.0
    for lane in range(W):
        energy[lane] = -(fext[m - 1] * q[m - 1, lane])
        need[lane] = 0
    # the point loads' energy, in external_forces' order
    for a in range(m - 1):
        if fext[a] != 0.0:
            for lane in range(W):
                energy[lane] -= fext[a] * q[a, lane]
    for c in range(npairs):
        i = pairs[c, 0]
        j = pairs[c, 1]
        s = radius[i] + radius[j]
        lo = min(i, j)
        hi = max(i, j)
        off = 2 * (hi - lo)
        for lane in range(W):
            dx = q[2 * j, lane] - q[2 * i, lane]
            dy = q[2 * j + 1, lane] - q[2 * i + 1, lane]
            r2 = dx * dx + dy * dy
            touching = r2 < s * s
            r = np.sqrt(r2)
            d = s - r if touching else 0.0
            sd = np.sqrt(d)
            cp = cpair[c, lane] if touching else 0.0
            fm = hertz_force(cp, d)
            energy[lane] += hertz_energy(fm, d)
            fx = fm * dx / r
            fy = fm * dy / r
            f[2 * i, lane] -= fx
            f[2 * i + 1, lane] -= fy
            f[2 * j, lane] += fx
            f[2 * j + 1, lane] += fy
            kn = hertz_pair_stiffness(cp, sd)
            kt = hertz_pair_lateral(cp, d, sd, r)
            nx = dx / r
            ny = dy / r
            kxx = kn * nx * nx + kt * (1.0 - nx * nx)
            kyy = kn * ny * ny + kt * (1.0 - ny * ny)
            kxy = (kn - kt) * nx * ny
            band[2 * i, 0, lane] += kxx
            band[2 * i + 1, 0, lane] += kyy
            band[2 * i, 1, lane] += kxy
            band[2 * j, 0, lane] += kxx
            band[2 * j + 1, 0, lane] += kyy
            band[2 * j, 1, lane] += kxy
            band[2 * lo, off, lane] -= kxx
            band[2 * lo + 1, off - 1, lane] -= kxy
            band[2 * lo, off + 1, lane] -= kxy
            band[2 * lo + 1, off, lane] -= kyy
    for c in range(nwalls):
        i = walls[c, 0]
        kind = walls[c, 1]
        ri = radius[i]
        sri = np.sqrt(ri)
        # each overlap rounded as the one-genome kernel rounds it
        if kind == LEFT:
            for lane in range(W):
                d = max(ri - q[2 * i, lane], 0.0)
                sd = np.sqrt(d)
                fm = hertz_force(k[i, lane] * sri, d)
                f[2 * i, lane] += fm
                energy[lane] += hertz_energy(fm, d)
                band[2 * i, 0, lane] += hertz_wall_stiffness(k[i, lane], sri, sd)
        elif kind == RIGHT:
            for lane in range(W):
                d = max(q[2 * i, lane] + ri - width, 0.0)
                sd = np.sqrt(d)
                fm = hertz_force(k[i, lane] * sri, d)
                f[2 * i, lane] -= fm
                energy[lane] += hertz_energy(fm, d)
                band[2 * i, 0, lane] += hertz_wall_stiffness(k[i, lane], sri, sd)
        elif kind == BOTTOM:
            for lane in range(W):
                d = max(ri - q[2 * i + 1, lane], 0.0)
                sd = np.sqrt(d)
                fm = hertz_force(k[i, lane] * sri, d)
                f[2 * i + 1, lane] += fm
                energy[lane] += hertz_energy(fm, d)
                band[2 * i + 1, 0, lane] += hertz_wall_stiffness(k[i, lane], sri, sd)
        else:
            woff = 2 * n - (2 * i + 1)
            fits = woff < nb
            for lane in range(W):
                d = max(q[2 * i + 1, lane] + ri - q[2 * n, lane], 0.0)
                sd = np.sqrt(d)
                fm = hertz_force(k[i, lane] * sri, d)
                f[2 * i + 1, lane] -= fm
                f[2 * n, lane] += fm
                energy[lane] += hertz_energy(fm, d)
                if fits:
                    st = hertz_wall_stiffness(k[i, lane], sri, sd)
                    band[2 * i + 1, 0, lane] += st
                    band[2 * n, 0, lane] += st
                    band[2 * i + 1, woff, lane] -= st
                elif d > 0.0:
                    need[lane] = max(need[lane], woff + 1)


@kernel
def cholesky_lanes(U, shift, pivot_floor, failed):
    """``band_cholesky`` of (A + shift I) per lane; failed[l] is set where a pivot is not above
    pivot_floor[l]. A failed lane goes on with a unit pivot, so that it computes no NaN; its
    factor is garbage and must not be used."""
    W = U.shape[2]
    m = U.shape[0]
    w = U.shape[1] - 1
    for lane in range(W):
        failed[lane] = False
    for a in range(m):
        for lane in range(W):
            if shift[lane] != 0.0:
                U[a, 0, lane] += shift[lane]
    inv = np.empty(W)
    for j in range(m):
        for lane in range(W):
            d = U[j, 0, lane]
            bad = not d > pivot_floor[lane]
            failed[lane] = failed[lane] or bad
            root = np.sqrt(d) if not bad else 1.0
            U[j, 0, lane] = root
            inv[lane] = 1.0 / root
        reach = min(w, m - 1 - j)
        for t in range(1, reach + 1):
            for lane in range(W):
                U[j, t, lane] *= inv[lane]
        for c in range(1, reach + 1):
            for t in range(0, reach - c + 1):
                for lane in range(W):
                    U[j + c, t, lane] -= U[j, c, lane] * U[j, c + t, lane]


@kernel
def solve_lanes(U, b):
    """``band_solve`` per lane, in place on b (dofs, LANES)."""
    W = U.shape[2]
    m = U.shape[0]
    w = U.shape[1] - 1
    for j in range(m):
        reach = min(w, m - 1 - j)
        for lane in range(W):
            b[j, lane] = b[j, lane] / U[j, 0, lane]
        for t in range(1, reach + 1):
            for lane in range(W):
                b[j + t, lane] -= U[j, t, lane] * b[j, lane]
    s = np.empty(W)
    for j in range(m - 1, -1, -1):
        reach = min(w, m - 1 - j)
        for lane in range(W):
            s[lane] = b[j, lane]
        for t in range(1, reach + 1):
            for lane in range(W):
                s[lane] -= U[j, t, lane] * b[j + t, lane]
        for lane in range(W):
            b[j, lane] = s[lane] / U[j, 0, lane]
