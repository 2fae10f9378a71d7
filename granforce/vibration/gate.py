"""Logic-gate objectives on the four gains g00, g01, g10, g11 (GECCO 2023).

``worst`` = max |target - g| over the cases (the authors' fitness), ``mean`` its average (their
"nandness"); both are minimised. ``round``: each gain rounded to that many decimals first, as
the authors round to 2; by default nothing is rounded."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CASE_KEYS = ("00", "01", "10", "11")
TRUTH_TABLES = {
    "NAND": (1, 1, 1, 0),
    "AND": (0, 0, 0, 1),
    "OR": (0, 1, 1, 1),
    "XOR": (0, 1, 1, 0),
    "NOR": (1, 0, 0, 0),
    "XNOR": (1, 0, 0, 1),
}


@dataclass(frozen=True)
class GateSpec:
    name: str
    truth: tuple            # targets for cases 00, 01, 10, 11
    omega: float
    output: int             # 0-based
    measure: str = "worst"  # "worst" | "mean"
    round: int | None = None
    kind: str = "gate"
    maximize: bool = False
    integer: bool = False
    solved: bool = True


def gate_error(spec: GateSpec, gains: np.ndarray) -> np.ndarray:
    """Gate error of gains (..., 4)."""
    g = np.asarray(gains, dtype=float)
    if spec.round is not None:
        g = np.round(g, spec.round)
    err = np.abs(np.asarray(spec.truth, dtype=float) - g)
    return err.max(axis=-1) if spec.measure == "worst" else err.mean(axis=-1)
