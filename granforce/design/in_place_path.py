"""The stiffness path of a switch in place (docs/switching.md, "Switching in place"): every
particle's k at each step from the start's to the target's, and, where the schedule has them,
the step's time and molten fractions.

The path is the general thing a switch in place follows (granforce.design.in_place.follow_path),
whatever made it: the ``linear`` schedule's equal steps, the ``thermal`` schedule's steps along
the heat model's transient, or a caller's own sequence of k vectors (a search protocol, a
frictional switch).

Thermal: a core's stiffness follows its molten fraction m,

    k = k_stiff - (k_stiff - k_soft) m,

or, with a modulus curve of points (m, k / k_soft), k = k_soft g(m), g interpolated linearly
between the points. A curve covers m = 0 (k_stiff / k_soft, the scene's k_ratio) and m = 1
(1: a molten core is soft by definition), and k never rises as the core melts.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# the law's k at the transient's ends must be the patterns' own to this (relative): the heat
# model ends a switch only once every core is fully molten or solid
END_TOL = 1e-12


@dataclass(frozen=True, eq=False)
class StiffnessPath:
    schedule: str                        # "linear", "thermal", or a caller's own name
    k: np.ndarray                        # (S+1, n): k[0] the start's, k[-1] the target's, units of k_soft
    fraction: np.ndarray                 # (S+1,) of the way, 0 to 1 (thermal: of the stiffness travel)
    times_s: np.ndarray | None = None    # (S+1,) seconds into the switch, where the schedule has a time
    molten: np.ndarray | None = None     # (S+1, n) molten fractions, where the heat model gives them
    modulus: tuple | None = None         # the (m, k / k_soft) points the thermal schedule used

    def __post_init__(self):
        k = np.asarray(self.k, float)
        if k.ndim != 2 or k.shape[0] < 2 or np.asarray(self.fraction).shape != (k.shape[0],):
            raise ValueError(f"a stiffness path needs (S+1, n) stiffnesses and S+1 fractions, S >= 1; got {k.shape}")
        if not np.all(np.isfinite(k)) or np.any(k <= 0):
            raise ValueError("a stiffness path's k must be finite and positive")

    @property
    def steps(self) -> int:
        return self.k.shape[0] - 1


def linear_path(k_a, k_b, steps: int) -> StiffnessPath:
    """Every particle from k_a to k_b together, in ``steps`` equal steps."""
    k_a, k_b = np.asarray(k_a, float), np.asarray(k_b, float)
    fraction = np.arange(steps + 1) / steps
    k = k_a + (k_b - k_a) * fraction[:, None]
    # B's own k at the end, not k_a + (k_b - k_a) rounded, so that the end compares with B fresh
    k[-1] = k_b
    return StiffnessPath("linear", k, fraction)


def modulus_problem(points, k_ratio: float | None = None) -> str | None:
    """What is wrong with a modulus curve of (molten fraction, k / k_soft) points, in words, or
    None; ``k_ratio`` (k_stiff / k_soft) checks the solid end where it is known."""
    p = np.asarray(points, float)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 2:
        return "give at least two [molten fraction, k / k_soft] points"
    m, g = p[:, 0], p[:, 1]
    if not (np.all(np.isfinite(p)) and np.all(g > 0)):
        return "every point must be finite, and k / k_soft positive"
    if np.any(np.diff(m) <= 0):
        return "the molten fractions must increase from point to point"
    if m[0] != 0.0 or m[-1] != 1.0:
        return f"the molten fractions must run from 0 to 1 (a solid and a molten core), not {m[0]:g} to {m[-1]:g}"
    rise = np.flatnonzero(np.diff(g) > 0)
    if rise.size:
        i = int(rise[0])
        return (f"k must not rise as the core melts (the curve must be increasing in k towards the solid), but "
                f"k / k_soft rises from {g[i]:g} at {m[i]:g} to {g[i + 1]:g} at {m[i + 1]:g}")
    if g[-1] != 1.0:
        return f"a molten core is soft: k / k_soft at molten fraction 1 must be 1, not {g[-1]:g}"
    if k_ratio is not None and abs(g[0] - k_ratio) > END_TOL * k_ratio:
        return f"a solid core is stiff: k / k_soft at molten fraction 0 must be the scene's k_ratio {k_ratio:g}, " \
               f"not {g[0]:g}"
    return None


def stiffness_of_molten(molten, k_soft, k_stiff, modulus=None) -> np.ndarray:
    """Each core's k at molten fractions ``molten`` (any shape ending in the particles): the
    linear law, or ``modulus``'s curve (module doc)."""
    m = np.asarray(molten, float)
    k_soft, k_stiff = np.asarray(k_soft, float), np.asarray(k_stiff, float)
    if modulus is None:
        return k_stiff - (k_stiff - k_soft) * m
    p = np.asarray(modulus, float)
    return k_soft * np.interp(m, p[:, 0], p[:, 1])


def thermal_path(transient, k_a, k_b, k_soft, k_stiff, steps: int, modulus=None, follows=None) -> StiffnessPath:
    """The path along the heat model's ``transient`` (granforce.thermal.transient.Transient: its
    ``times_s`` and ``molten_fraction``): ``steps`` steps of equal stiffness travel (the sum over
    the particles of |dk|), so they fall where the cores melt or solidify and none where they
    only warm; at each, the molten fractions interpolated linearly in time and k by the law.
    ``follows``: (n,) bool, the particles whose k follows the heat model (default all; the
    others, vacancies, keep k_a and take k_b at the end). The law's k at the transient's start
    and end must be k_a and k_b (END_TOL), which the steps then take exactly."""
    times, m = np.asarray(transient.times_s, float), np.asarray(transient.molten_fraction, float)
    k_a, k_b = np.asarray(k_a, float), np.asarray(k_b, float)
    follows = np.ones(k_a.size, bool) if follows is None else np.asarray(follows, bool)
    law = np.where(follows, stiffness_of_molten(m, k_soft, k_stiff, modulus), k_a)
    for row, want, what in ((0, k_a, "start"), (-1, k_b, "end")):
        gap = np.abs(law[row] - want)[follows]
        if gap.size and np.max(gap / want[follows]) > END_TOL:
            raise ValueError(f"the heat model's transient does not {what} on the {what} pattern's stiffness "
                             f"(k off by up to {np.max(gap):.3g} k_soft)")
    travel = np.r_[0.0, np.cumsum(np.abs(np.diff(law, axis=0)).sum(axis=1))]
    if travel[-1] <= 0.0:
        raise ValueError("the heat model's transient changes no stiffness")
    at_times, at_molten = [times[0]], [m[0]]
    for s in range(1, steps + 1):
        want = travel[-1] if s == steps else travel[-1] * s / steps
        j = min(int(np.searchsorted(travel, want)), travel.size - 1)   # first sample that travelled as far
        u = 1.0 if travel[j] == want else (want - travel[j - 1]) / (travel[j] - travel[j - 1])
        at_times.append(times[j - 1] + u * (times[j] - times[j - 1]))
        at_molten.append(m[j - 1] + u * (m[j] - m[j - 1]))
    molten = np.array(at_molten)
    k = np.where(follows, stiffness_of_molten(molten, k_soft, k_stiff, modulus), k_a)
    k[0], k[-1] = k_a, k_b
    return StiffnessPath("thermal", k, np.arange(steps + 1) / steps, np.array(at_times), molten,
                         None if modulus is None else tuple(map(tuple, np.asarray(modulus, float).tolist())))
