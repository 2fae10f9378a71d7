"""Normal contact laws: force, energy and stiffness of a disk-disk and a disk-wall contact.

``hertz`` (the force scene): F = c d^1.5 in the overlap d, energy (2/5) F d, with
c = k_eff sqrt(R_eff) for a pair (k_eff, R_eff the series stiffness and reduced radius) and
c = k_i sqrt(R_i) at a wall. ``harmonic`` (the vibration scene): energy 0.5 k (1 - r/D)^2 in the
centre distance r of a pair, 0.5 k_i (1 - g/R)^2 in a disk's distance g from a wall.

Each law is written in the variable its kernels were written in (the overlap for Hertz, the
distance for harmonic) and with their grouping of products: floating-point products do not
associate, so a regrouped law would move the certified 23-disk values and the GECCO gains by
round-off.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.jit import inlined_kernel

SERIES = 0       # pair stiffness rule: k_i k_j / (k_i + k_j)
EQUAL_SAME = 1   # the GECCO authors': k_i where the stiffnesses are equal, else in series


@inlined_kernel
def series(ki, kj):
    return ki * kj / (ki + kj)


@inlined_kernel
def reduced_radius(ri, rj):
    return ri * rj / (ri + rj)


@inlined_kernel
def pair_stiffness(ti, tj, ki, kj, rule):
    """k_ij by the scene's rule; ``ti``, ``tj`` the stiffnesses as integer tenths, which
    ``EQUAL_SAME`` compares exactly where floats might not be equal."""
    if rule == EQUAL_SAME and ti == tj:
        return ki
    return series(ki, kj)


# ---- hertz --------------------------------------------------------------------------------------

@inlined_kernel
def hertz_pair_constant(ki, kj, ri, rj):
    """c_ij = k_eff sqrt(R_eff)."""
    return series(ki, kj) * np.sqrt(reduced_radius(ri, rj))


@inlined_kernel
def hertz_wall_constant(ki, ri):
    return ki * np.sqrt(ri)


@inlined_kernel
def hertz_force(c, d):
    """c d^1.5 at overlap d > 0."""
    return c * d * np.sqrt(d)


@inlined_kernel
def hertz_energy(force, d):
    """(2/5) F d: the energy of a contact carrying ``force`` at overlap d."""
    return 0.4 * force * d


@inlined_kernel
def hertz_pair_stiffness(c, sd):
    """dF/dd = 1.5 c sqrt(d), given sd = sqrt(d)."""
    return 1.5 * c * sd


@inlined_kernel
def hertz_pair_lateral(c, d, sd, r):
    """F / r with the sign of a stiffness: a compressed contact softens sideways."""
    return -c * d * sd / r


@inlined_kernel
def hertz_wall_stiffness(ki, sri, sd):
    """dF/dd of a wall contact, 1.5 k_i sqrt(R_i) sqrt(d), given sri = sqrt(R_i) and sd = sqrt(d)
    (grouped as the wall constant is not: (1.5 k_i) sqrt(R_i), the kernels' bits)."""
    return 1.5 * ki * sri * sd


# ---- harmonic -----------------------------------------------------------------------------------

@inlined_kernel
def harmonic_pair_force(kij, inv_d, inv_dist):
    """-E'(r) / r with E' = -k (1 - r/D) / D, from 1/D and 1/r: one division, not three. The
    force on the first disk is this times (x_j - x_i)."""
    return -kij * inv_d * (inv_dist - inv_d)


@inlined_kernel
def harmonic_pair_curvatures(kij, dist, diameter):
    """(E''(r), E'(r) / r) of a pair at centre distance r."""
    return kij / (diameter * diameter), -kij * (1.0 - dist / diameter) / diameter / dist


@inlined_kernel
def harmonic_wall_force(ki, gap, inv_r):
    """The push away from a wall at distance ``gap`` < R from the centre: k_i (1 - g/R) / R."""
    return ki * (1.0 - gap * inv_r) * inv_r


@inlined_kernel
def harmonic_wall_stiffness(ki, r):
    return ki / (r * r)


# ---- linear (Welch et al. 2025's static gates; LAMMPS's undamped hooke) -----------------------------
# F = k d in the overlap d for a pair (k_ij by the pair rule) and at a wall (k_i), energy 0.5 k d^2:
# their MD_functions.py. Unlike ``harmonic``, k is not divided by D^2 or R^2, so a disk's size
# changes where its spring acts, not how stiff it is.


# ---- every law by code: the composed scene's kernels (granforce.dem.composed), which branch per
# contact on the law; the specialised kernels above keep their own arithmetic --------------------

HERTZ = 0
HARMONIC = 1
LINEAR = 2
LAW_CODES = {"hertz": HERTZ, "harmonic": HARMONIC, "linear": LINEAR}


@inlined_kernel
def pair_law(law, kij, ri, rj, d):
    """(force, energy, dF/dd) of a pair contact at overlap d > 0, k_ij given by the pair rule."""
    if law == HERTZ:
        c = kij * np.sqrt(reduced_radius(ri, rj))
        sd = np.sqrt(d)
        fm = c * d * sd
        return fm, 0.4 * fm * d, 1.5 * c * sd
    if law == HARMONIC:
        s = ri + rj
        kd = kij / (s * s)
        return kd * d, 0.5 * kd * d * d, kd
    return kij * d, 0.5 * kij * d * d, kij


@inlined_kernel
def wall_law(law, ki, ri, d):
    """(force, energy, dF/dd) of a disk of radius ri at overlap d > 0 with a flat wall."""
    if law == HERTZ:
        c = ki * np.sqrt(ri)
        sd = np.sqrt(d)
        fm = c * d * sd
        return fm, 0.4 * fm * d, 1.5 * c * sd
    if law == HARMONIC:
        kd = ki / (ri * ri)
        return kd * d, 0.5 * kd * d * d, kd
    return ki * d, 0.5 * ki * d * d, ki
PAIR_RULE_CODES = {"series": SERIES, "equal_same": EQUAL_SAME}
