"""How well a design computes a truth table from its output over the input cases (docs/gates.md).

``welch``: Welch et al.'s fitness (their afpo.py), the log of the mean output of the cases that
should be on over the mean of those that should be off, each output's magnitude taken, and an
output of exactly 0 floored at 1e-4 first. For AND that is F11 / mean(F00, F01, F10), for XOR
mean(F01, F10) / mean(F00, F11). It is unbounded where an off-output vanishes: a value of 7-30
is an off-output at zero, or at a solver's round-off.

``margin``: the smallest on-output less the largest off-output, in force units. Positive is a
working gate with that much room; it stays finite and smooth where the log ratio does not.
"""
from __future__ import annotations

import numpy as np

from granforce.vibration.gate import TRUTH_TABLES

MEASURES = ("welch", "margin")
WELCH_FLOOR = 1e-4


def truth_table(truth, cases: tuple[str, ...]) -> np.ndarray:
    """The 0/1 targets of ``cases`` for a named gate (two inputs) or a {case: 0|1} table."""
    if isinstance(truth, str):
        if truth not in TRUTH_TABLES or len(cases) != 4:
            raise ValueError(f"truth {truth!r}: a named gate takes two inputs; name one of {', '.join(TRUTH_TABLES)}")
        table = dict(zip(("00", "01", "10", "11"), TRUTH_TABLES[truth]))
    else:
        table = {str(c): v for c, v in dict(truth).items()}
    if set(table) != set(cases):
        raise ValueError(f"a truth table needs the cases {', '.join(cases)}, got {', '.join(sorted(table))}")
    bits = np.array([table[c] for c in cases], dtype=float)
    if not np.all((bits == 0) | (bits == 1)):
        raise ValueError("a static gate's truth table holds 0 and 1 only")
    if bits.min() == bits.max():
        raise ValueError("a truth table with no on case or no off case is no gate")
    return bits


def gate_value(measure: str, targets: np.ndarray, outputs: np.ndarray) -> np.ndarray:
    """The measure of outputs (..., cases) against 0/1 ``targets`` (cases,)."""
    out = np.abs(np.asarray(outputs, dtype=float))
    on = targets == 1
    if measure == "welch":
        out = np.where(out == 0.0, WELCH_FLOOR, out)
        return np.log(out[..., on].mean(axis=-1) / out[..., ~on].mean(axis=-1))
    if measure == "margin":
        return out[..., on].min(axis=-1) - out[..., ~on].max(axis=-1)
    raise ValueError(f"gate measure {measure!r}: choose one of {', '.join(MEASURES)}")


def gate_gradient(measure: str, targets: np.ndarray, outputs: np.ndarray, d_outputs: np.ndarray) -> np.ndarray:
    """d(measure)/d(genes) from the outputs (cases,) and their gradients (cases, genes), where the
    measure is differentiable (a floored output contributes nothing; margin's active cases)."""
    out = np.asarray(outputs, dtype=float)
    sign = np.sign(out)
    mag = np.abs(out)
    grad = d_outputs * sign[:, None]
    on = targets == 1
    if measure == "welch":
        floored = mag == 0.0
        grad = np.where(floored[:, None], 0.0, grad)
        mag = np.where(floored, WELCH_FLOOR, mag)
        return grad[on].mean(axis=0) / mag[on].mean() - grad[~on].mean(axis=0) / mag[~on].mean()
    lo = np.flatnonzero(on)[np.argmin(mag[on])]
    hi = np.flatnonzero(~on)[np.argmax(mag[~on])]
    return grad[lo] - grad[hi]
