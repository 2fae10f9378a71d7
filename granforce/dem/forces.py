"""The force scene's kernels: frictionless Hertz contacts between walls under a free top wall,
the (hertz, walls, free top) specialisation of the one core (docs/solver.md, "One core").

The law is :mod:`granforce.dem.laws.normal`'s ``hertz``, written once there and inlined here:
disk-disk F = k_eff sqrt(R_eff) d^1.5 with k_eff = k_i k_j/(k_i+k_j), R_eff = R_i R_j/(R_i+R_j);
disk-wall F = k_i sqrt(R_i) d^1.5; energy per contact (2/5) c d^2.5. The walls are unrolled in
:mod:`granforce.dem.geometry.boundary`'s order (left, right, bottom, top): the hot loop keeps its
branch per wall, and the sums their order, bit for bit. The external forces
``fext`` (one per dof: the point loads, and -load on the top wall) are constant, so they add
``-fext . q`` to the energy and nothing to the Hessian. Only the candidate pairs are looked
at; every disk-wall pair is checked.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.geometry.boundary import pair_separation
from granforce.dem.jit import inlined_kernel, kernel
from granforce.dem.laws.normal import (hertz_energy, hertz_force, hertz_pair_constant, hertz_pair_lateral,
                                       hertz_pair_stiffness, hertz_wall_constant, hertz_wall_stiffness)


@kernel
def pair_constants(k, radius, pairs, npairs, out):
    """c_ij = k_eff sqrt(R_eff) of each candidate pair, computed once per solve."""
    for c in range(npairs):
        i = pairs[c, 0]
        j = pairs[c, 1]
        out[c] = hertz_pair_constant(k[i], k[j], radius[i], radius[j])


@kernel
def external_forces(q, fext, f):
    """f = fext; returns their energy -fext . q. The top wall's term first and the point loads'
    after it, each only where it is not zero: a scene without point loads gets the bits of
    ``load * Y_wall`` (no -0.0 terms), and the loop costs a compare per dof."""
    m = q.size
    for a in range(m):
        f[a] = fext[a]
    energy = -(fext[m - 1] * q[m - 1])
    for a in range(m - 1):
        if fext[a] != 0.0:
            energy -= fext[a] * q[a]
    return energy


@kernel
def forces_energy(q, k, radius, active, pairs, cpair, npairs, width, fext, f):
    """Fill f with the net force on every degree of freedom; return the energy. The hot loop of
    FIRE and md, which need no Hessian (Newton and the flow use ``forces_energy_stiffness``)."""
    n = radius.size
    energy = external_forces(q, fext, f)
    wall = q[2 * n]
    for c in range(npairs):
        i = pairs[c, 0]
        j = pairs[c, 1]
        dx, dy, r2, s = pair_separation(q, radius, i, j)
        if r2 < s * s:
            r = np.sqrt(r2)
            d = s - r
            fm = hertz_force(cpair[c], d)
            energy += hertz_energy(fm, d)
            fx = fm * dx / r
            fy = fm * dy / r
            f[2 * i] -= fx
            f[2 * i + 1] -= fy
            f[2 * j] += fx
            f[2 * j + 1] += fy
    for i in range(n):
        if not active[i]:
            continue
        ri = radius[i]
        kw = hertz_wall_constant(k[i], ri)
        x = q[2 * i]
        y = q[2 * i + 1]
        d = ri - x
        if d > 0.0:
            fm = hertz_force(kw, d)
            f[2 * i] += fm
            energy += hertz_energy(fm, d)
        d = x + ri - width
        if d > 0.0:
            fm = hertz_force(kw, d)
            f[2 * i] -= fm
            energy += hertz_energy(fm, d)
        d = ri - y
        if d > 0.0:
            fm = hertz_force(kw, d)
            f[2 * i + 1] += fm
            energy += hertz_energy(fm, d)
        d = y + ri - wall
        if d > 0.0:
            fm = hertz_force(kw, d)
            f[2 * i + 1] -= fm
            f[2 * n] += fm
            energy += hertz_energy(fm, d)
    return energy


@kernel
def max_abs(f, pinned_dof):
    m = 0.0
    for a in range(f.size):
        if not pinned_dof[a]:
            v = abs(f[a])
            if v > m:
                m = v
    return m


@inlined_kernel
def hertz_pair_terms(c, d, r, dx, dy):
    """A touching pair's (energy, fx, fy, kxx, kyy, kxy): its energy, the force on the second
    disk along (dx, dy), and its 2x2 stiffness block, for the band and the sparse Hessian alike
    (granforce.dem.linalg.sparse_hessian) in one order of operations."""
    sd = np.sqrt(d)
    fm = hertz_force(c, d)
    fx = fm * dx / r
    fy = fm * dy / r
    kn = hertz_pair_stiffness(c, sd)
    kt = hertz_pair_lateral(c, d, sd, r)   # a compressed contact softens sideways
    nx = dx / r
    ny = dy / r
    kxx = kn * nx * nx + kt * (1.0 - nx * nx)
    kyy = kn * ny * ny + kt * (1.0 - ny * ny)
    kxy = (kn - kt) * nx * ny
    return hertz_energy(fm, d), fx, fy, kxx, kyy, kxy


@inlined_kernel
def hertz_wall_terms(kw, ki, sri, d):
    """A disk-wall contact's (force, energy, stiffness) at overlap d > 0."""
    sd = np.sqrt(d)
    fm = hertz_force(kw, d)
    return fm, hertz_energy(fm, d), hertz_wall_stiffness(ki, sri, sd)


@inlined_kernel
def pair_contact(q, radius, c_pair, i, j, f):
    """Adds a listed pair's force to f where it touches; (touching, energy, kxx, kyy, kxy), its
    stiffness block for the band or the sparse Hessian (granforce.dem.linalg.sparse_hessian) to store."""
    dx, dy, r2, s = pair_separation(q, radius, i, j)
    if r2 < s * s:
        r = np.sqrt(r2)
        e, fx, fy, kxx, kyy, kxy = hertz_pair_terms(c_pair, s - r, r, dx, dy)
        f[2 * i] -= fx
        f[2 * i + 1] -= fy
        f[2 * j] += fx
        f[2 * j + 1] += fy
        return True, e, kxx, kyy, kxy
    return False, 0.0, 0.0, 0.0, 0.0


@inlined_kernel
def wall_contacts(q, ki, ri, i, width, f, energy):
    """Adds disk i's wall forces to f (the top wall's reaction to its dof) and their energies to
    ``energy``, in the walls' order; (energy, left, right, floor, top): each wall's stiffness, 0
    where it does not touch. Every sum is taken in the order it always was, so the bits are."""
    n = (q.size - 1) // 2
    kw = hertz_wall_constant(ki, ri)
    sri = np.sqrt(ri)
    x = q[2 * i]
    y = q[2 * i + 1]
    s_left = s_right = s_floor = s_top = 0.0
    d = ri - x
    if d > 0.0:
        fm, e, s_left = hertz_wall_terms(kw, ki, sri, d)
        f[2 * i] += fm
        energy += e
    d = x + ri - width
    if d > 0.0:
        fm, e, s_right = hertz_wall_terms(kw, ki, sri, d)
        f[2 * i] -= fm
        energy += e
    d = ri - y
    if d > 0.0:
        fm, e, s_floor = hertz_wall_terms(kw, ki, sri, d)
        f[2 * i + 1] += fm
        energy += e
    d = y + ri - q[2 * n]
    if d > 0.0:
        fm, e, s_top = hertz_wall_terms(kw, ki, sri, d)
        f[2 * i + 1] -= fm
        f[2 * n] += fm
        energy += e
    return energy, s_left, s_right, s_floor, s_top


@kernel
def forces_energy_stiffness(q, k, radius, active, pairs, cpair, npairs, width, fext, f, band):
    """``forces_energy`` and the Hessian of the energy in one pass over the contacts, which
    share their roots and divisions (Newton and the implicit flow need both at every point).
    The Hessian covers all dofs, the top wall (the last dof) included, as upper band storage
    band[col, row - col] = K[row, col] (row >= col). The wall couples only to the particles
    touching it, the top row in a packing, so it fits the band the pairs need. Returns
    (energy, 0), or (energy, the band width needed) when a particle further down touches the
    wall (band then invalid). Forces, energy and stiffness are the separate kernels' bits."""
    n = radius.size
    nb = band.shape[1]
    energy = external_forces(q, fext, f)
    for a in range(band.shape[0]):
        for b in range(nb):
            band[a, b] = 0.0
    for c in range(npairs):
        i = pairs[c, 0]
        j = pairs[c, 1]
        touching, e, kxx, kyy, kxy = pair_contact(q, radius, cpair[c], i, j, f)
        if touching:
            energy += e
            lo = min(i, j)
            hi = max(i, j)
            # diagonal blocks
            band[2 * i, 0] += kxx
            band[2 * i + 1, 0] += kyy
            band[2 * i, 1] += kxy
            band[2 * j, 0] += kxx
            band[2 * j + 1, 0] += kyy
            band[2 * j, 1] += kxy
            # off-diagonal block (hi rows, lo cols): -Kc
            off = 2 * (hi - lo)
            band[2 * lo, off] -= kxx              # (2hi, 2lo)
            band[2 * lo + 1, off - 1] -= kxy      # (2hi, 2lo+1)
            band[2 * lo, off + 1] -= kxy          # (2hi+1, 2lo)
            band[2 * lo + 1, off] -= kyy          # (2hi+1, 2lo+1)
    need = 0
    for i in range(n):
        if not active[i]:
            continue
        energy, s_left, s_right, s_floor, s_top = wall_contacts(q, k[i], radius[i], i, width, f, energy)
        if s_left > 0.0:
            band[2 * i, 0] += s_left
        if s_right > 0.0:
            band[2 * i, 0] += s_right
        if s_floor > 0.0:
            band[2 * i + 1, 0] += s_floor
        if s_top > 0.0:
            off = 2 * n - (2 * i + 1)
            if off >= nb:
                need = max(need, off + 1)
                continue
            band[2 * i + 1, 0] += s_top
            band[2 * n, 0] += s_top
            band[2 * i + 1, off] -= s_top
    return energy, need


@kernel
def assemble_stiffness(q, k, radius, active, pairs, cpair, npairs, width, band):
    """The Hessian alone (see ``forces_energy_stiffness``); returns 0 or the band width needed."""
    f = np.empty(q.size)
    energy, need = forces_energy_stiffness(q, k, radius, active, pairs, cpair, npairs, width, np.zeros(q.size), f,
                                           band)
    return need


@kernel
def bottom_forces(q, k, radius, active, bottom, out):
    """Force of each bottom-row particle on the bottom wall (0 at a vacancy or a gap)."""
    for b in range(bottom.size):
        i = bottom[b]
        d = radius[i] - q[2 * i + 1]
        out[b] = hertz_force(hertz_wall_constant(k[i], radius[i]), d) if (d > 0.0 and active[i]) else 0.0
