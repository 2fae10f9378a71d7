"""Tangential contact laws: none, or a Coulomb spring with history (docs/solver.md, "Friction").

In two dimensions a contact's tangent plane is a line, so the spring is one number per
contact, the stretch xi along t = z x n (n the unit normal from the first body to the
second). Storing it along the current t is what LAMMPS and MercuryDPM do in 3-D when they
project the spring onto the new tangent plane and rescale it to its old length: the spring
follows the contact as it rotates.

The tangential force on the first body is F_t = -k_t xi along t, capped at mu F_n: where it
would exceed the cap the contact slides and the spring is cut back to F_t / k_t (LAMMPS
``tangential mindlin``'s rescaling). ``mindlin`` stiffness is kt_ratio k_eff a with the contact
radius a = sqrt(R_eff d), LAMMPS's ``tangential mindlin`` with ``hertz k_eff``; ``linear_history``
is kt_ratio k_eff, a constant per pair (units of k_soft D).

A scene without friction never reaches this module: its kernels are the frictionless ones.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.jit import inlined_kernel

TANGENTIAL_MODELS = ("mindlin", "linear_history")


@inlined_kernel
def tangential_stiffness(kt_ratio, k_eff, r_eff, overlap, mindlin):
    """k_t of a contact: kt_ratio k_eff sqrt(R_eff d) (Mindlin) or kt_ratio k_eff (linear)."""
    if mindlin:
        return kt_ratio * k_eff * np.sqrt(r_eff * overlap)
    return kt_ratio * k_eff


@inlined_kernel
def coulomb_spring(xi, slip, kt, cap):
    """The spring stretched by ``slip`` and capped: returns (new stretch, tangential force on the
    first body along t). Sliding cuts the spring back so that its force is the cap."""
    x = xi + slip
    ft = -kt * x
    if ft > cap:
        ft = cap
        x = -cap / kt
    elif ft < -cap:
        ft = -cap
        x = cap / kt
    return x, ft
