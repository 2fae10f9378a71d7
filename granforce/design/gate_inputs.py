"""A gate's inputs (docs/gates.md, "Inputs"): two or more particles whose state writes each
input bit, by ``stiffness`` (k = off or on, in k_soft), ``size`` (expansion e = off or on, the
diameter D (1 + e)) or ``press`` (a downward point load of off or on, in the scene's force units,
on the particle). Case "01" is the first input off and the second on, as Welch et al. write it.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np

ENCODINGS = ("stiffness", "size", "press")


@dataclass(frozen=True)
class GateInputs:
    particles: tuple        # 0-based
    encoding: str
    off: float
    on: float

    def __post_init__(self):
        if self.encoding not in ENCODINGS:
            raise ValueError(f"input encoding {self.encoding!r}: choose one of {', '.join(ENCODINGS)}")
        if len(set(self.particles)) != len(self.particles):
            raise ValueError("each input is its own particle")

    @property
    def cases(self) -> tuple[str, ...]:
        """Every input case, "00", "01", "10", "11" for two inputs (the first input first)."""
        return tuple("".join(bits) for bits in product("01", repeat=len(self.particles)))

    def apply(self, case: str, k: np.ndarray, expansion: np.ndarray, points: np.ndarray):
        """(k, expansion, points) of one case: copies, with each input particle's encoded value."""
        k, expansion, points = k.copy(), expansion.copy(), points.copy()
        for bit, p in zip(case, self.particles):
            value = self.on if bit == "1" else self.off
            if self.encoding == "stiffness":
                k[p] = value
            elif self.encoding == "size":
                expansion[p] = value
            else:
                points[p] = (0.0, -value)
        return k, expansion, points

    def overrides(self, what: str) -> np.ndarray:
        """The particles whose ``what`` ("stiffness" or "expansion") the cases set, not the genes."""
        mine = {"stiffness": "stiffness", "expansion": "size"}[what]
        return np.array(self.particles if self.encoding == mine else (), dtype=np.int64)
