"""Which disks are driven and which one is read: 0-based indices (the CLI speaks 1..N)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.errors import UserError


@dataclass(frozen=True)
class Drives:
    source: int
    in1: int
    in2: int

    def indices(self) -> np.ndarray:
        return np.array([self.source, self.in1, self.in2], dtype=np.int64)

    def check(self, n: int, outputs=()) -> "Drives":
        """Bad ports are a UserError naming the particle (numbered 1..n)."""
        for what, p in (("source", self.source), ("input", self.in1), ("input", self.in2)):
            if not 0 <= p < n:
                raise UserError(f"{what} particle {p + 1} does not exist (particles are 1..{n})")
        if self.in1 == self.in2:
            raise UserError(f"the two inputs are the same particle {self.in1 + 1}")
        for p in (self.in1, self.in2):
            if p == self.source:
                raise UserError(f"input {p + 1} is the source particle")
        for o in outputs:
            if not 0 <= o < n:
                raise UserError(f"output particle {o + 1} does not exist (particles are 1..{n})")
            if o in (self.in1, self.in2):
                raise UserError(f"input {o + 1} is the output particle")
            if o == self.source:
                raise UserError(f"output {o + 1} is the source particle")
        return self


CASES = ((0, 0), (0, 1), (1, 0), (1, 1))
