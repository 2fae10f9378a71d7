"""The vibration scene: equal disks on a triangular lattice of ``rows`` x ``columns``,
periodic in x (Lx = columns d0), between fixed walls at y = 0 and y = Ly, compressed by
inflating the diameter; harmonic contacts. Lengths and stiffnesses are in the authors' units
(d0 = spacing), so that frequencies compare with theirs directly.

Stiffnesses are held as integer tenths: the authors' pair rule (k_i where k_i == k_j)
compares them, and an equality of integers is exact where one of floats is not. Reading them
from a user is :mod:`granforce.vibration.scene`'s.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.dem.geometry.boundary import Boundary
from granforce.dem.laws import Laws
from granforce.dem.laws.normal import PAIR_RULE_CODES

SQRT3 = np.sqrt(3.0)

PAIR_RULES = PAIR_RULE_CODES   # a rule's name -> the kernels' code
RULE_NAMES = {code: name for name, code in PAIR_RULES.items()}
PERIODIC_FIXED_TOP = Boundary("periodic", "fixed")


@dataclass(frozen=True, eq=False)
class VibScene:
    """Everything a solve needs besides the stiffnesses. Degrees of freedom interleaved,
    q = (x_0, y_0, x_1, y_1, ...), particles in lattice order (bottom row first)."""

    rows: int
    columns: int
    spacing: float
    diameter: float        # the inflated D
    q0: np.ndarray         # (2n,) the lattice
    lx: float
    ly: float
    pair_rule: int         # PAIR_RULES value
    compression: float
    slot: np.ndarray       # (n,) where each disk sits in the banded matrices' order
    reach: int             # the band's half-width in dofs: the farthest lattice neighbours in slot order

    @property
    def n(self) -> int:
        return self.rows * self.columns

    @property
    def n_dof(self) -> int:
        return 2 * self.n

    def k(self, tenths: np.ndarray) -> np.ndarray:
        return np.asarray(tenths, dtype=np.int64) / 10.0

    @property
    def laws(self) -> Laws:
        return Laws("harmonic", RULE_NAMES[self.pair_rule])

    @property
    def boundary(self) -> Boundary:
        return PERIODIC_FIXED_TOP


def ring_order(columns: int) -> np.ndarray:
    """Slot of each column when a periodic row is folded, 0, c-1, 1, c-2, ...: ring neighbours
    end up at most two slots apart, where the plain order puts the wrap-around pair c - 1
    apart. Over the rows the band then spans columns + 2 disks instead of 2 columns - 1,
    and a band factorisation costs about half (its work goes as the band's width squared)."""
    seq = []
    lo, hi = 0, columns - 1
    while lo <= hi:
        seq.append(lo)
        if hi != lo:
            seq.append(hi)
        lo, hi = lo + 1, hi - 1
    slot = np.empty(columns, dtype=np.int64)
    slot[np.array(seq)] = np.arange(columns)
    return slot


def _reach(rows: int, columns: int, slot: np.ndarray) -> int:
    far = 0
    for r in range(rows):
        for c in range(columns):
            i = r * columns + c
            nbrs = [r * columns + (c + 1) % columns]
            if r + 1 < rows:
                shift = (0, 1) if r % 2 else (-1, 0)
                nbrs += [(r + 1) * columns + (c + s) % columns for s in shift]
            for j in nbrs:
                far = max(far, abs(int(slot[j]) - int(slot[i])))
    return 2 * far + 1


def vib_scene(rows: int = 5, columns: int = 6, spacing: float = 0.1, compression: float = 0.1,
              pair_stiffness: str = "equal_same") -> VibScene:
    """Particle c + columns r sits at x = (c + (r mod 2)/2) d0, y = (r sqrt(3)/2 + 1/2) d0;
    D = d0 sqrt(1 + compression / phi0), phi0 the lattice's packing fraction at d0."""
    if rows < 2 or columns < 3:
        raise ValueError(f"a periodic lattice needs at least 2 rows and 3 columns, got {rows} x {columns}")
    d0 = float(spacing)
    n = rows * columns
    lx = columns * d0
    ly = (rows - 1) * SQRT3 / 2 * d0 + d0
    phi0 = n * np.pi * d0 ** 2 / 4 / (lx * ly)
    diameter = d0 * np.sqrt(1.0 + compression / phi0)
    q0 = np.empty(2 * n)
    for r in range(rows):
        for c in range(columns):
            i = r * columns + c
            q0[2 * i] = (c + 0.5 * (r % 2)) * d0
            q0[2 * i + 1] = r * SQRT3 / 2 * d0 + 0.5 * d0
    ring = ring_order(columns)
    slot = np.array([r * columns + ring[c] for r in range(rows) for c in range(columns)], dtype=np.int64)
    return VibScene(int(rows), int(columns), d0, float(diameter), q0, float(lx), float(ly),
                    PAIR_RULES[pair_stiffness], float(compression), slot, _reach(rows, columns, slot))
