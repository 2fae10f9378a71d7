"""The boundaries of the one physics core: where a disk meets a wall, and the periodic box.

A scene's boundary is walls in x (at 0 and ``width``) or a periodic x (period ``lx``), a fixed
bottom wall at y = 0, and a top wall that is free (a degree of freedom, the last of q, under
the scene's load) or fixed (at y = ``ly``). The kernels of every law call these functions, so
the geometry is written once; inlined, they cost what the geometry written into each kernel
cost.

Walls are numbered in the order every kernel visits them, which fixes the order in which their
forces are summed; the contact network names them by the negative codes -1 - w.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.dem.jit import inlined_kernel

LEFT, RIGHT, BOTTOM, TOP = range(4)

X_KINDS = ("walls", "periodic")
TOP_KINDS = ("free", "fixed")


@dataclass(frozen=True)
class Boundary:
    """The kind of a scene's boundary; its sizes stay with the scene (``width``, ``lx``, ``ly``)."""

    x: str = "walls"
    top: str = "free"

    def __post_init__(self):
        if self.x not in X_KINDS:
            raise ValueError(f"boundary x {self.x!r}: choose one of {', '.join(X_KINDS)}")
        if self.top not in TOP_KINDS:
            raise ValueError(f"boundary top {self.top!r}: choose one of {', '.join(TOP_KINDS)}")


@inlined_kernel
def wall_overlap(w, ri, x, y, width, top):
    """(overlap, nx, ny) of a disk of radius ``ri`` at (x, y) with wall w: its overlap (> 0 in
    contact) and the unit normal from the disk to the wall. ``top`` is the top wall's height."""
    if w == LEFT:
        return ri - x, -1.0, 0.0
    if w == RIGHT:
        return x + ri - width, 1.0, 0.0
    if w == BOTTOM:
        return ri - y, 0.0, -1.0
    return y + ri - top, 0.0, 1.0


@inlined_kernel
def disk_wall_overlap(q, radius, i, w, width):
    """``wall_overlap`` of disk i with wall w in a state q whose last dof is a free top wall."""
    return wall_overlap(w, radius[i], q[2 * i], q[2 * i + 1], width, q[q.size - 1])


@inlined_kernel
def pair_separation(q, radius, i, j):
    """(dx, dy, r2, s) from disk i to disk j between walls: the separation, its square and the
    contact distance R_i + R_j (in contact where r2 < s^2)."""
    dx = q[2 * j] - q[2 * i]
    dy = q[2 * j + 1] - q[2 * i + 1]
    return dx, dy, dx * dx + dy * dy, radius[i] + radius[j]


@inlined_kernel
def wall_gap(w, y, top):
    """Distance of a centre at height y from the bottom wall (w = BOTTOM) or from a top wall at
    height ``top``: the variable of a law written in distances (harmonic)."""
    if w == BOTTOM:
        return y
    return top - y


@inlined_kernel
def min_image(dx, lx, inv_lx):
    """dx of a periodic x (period lx, inv_lx = 1 / lx) brought to its nearest image."""
    return dx - np.rint(dx * inv_lx) * lx
