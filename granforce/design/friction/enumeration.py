"""Every pattern of a friction scene, each relaxed along its own path, and the best of them.

A frictional state is a path's, not a pattern's alone: the springs of its contacts carry the
history of the ramp (or of the box's one relaxation) that made it. So a friction scene's
enumeration has no table of single solves to read, no mirror pairs solved once (the seeded
nudges off a saddle need not mirror) and no second opinion by another relaxer: each pattern the
constraints allow is valued by its search problem (granforce.design.problems.friction or
.composed_friction) exactly as `evolve` and `random-search` value it, and the optimum is the
best valued pattern of them all. A pattern whose relaxation did not converge, or rearranged
inside a slope's range, is excluded and counted (EXCLUDED_REASONS).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from granforce.design.exhaustive import TIE_TOL, Certificate, genomes_of
from granforce.design.problems.plain import EXCLUDED_REASONS, VALUED, reason_codes
from granforce.genome import genome_to_str

# patterns a kept chunk holds: a frictional relaxation costs 50 ms to a second (8 to 23 disks),
# so a killed run loses seconds, not the 32,768 solves of a frictionless chunk
CHUNK = 64


@dataclass(frozen=True)
class FrictionRows:
    """The valued patterns of an enumeration, in its order."""
    values: np.ndarray       # (rows, k) every objective, NaN where excluded
    reason: np.ndarray       # (rows,) uint8: VALUED, or the code of EXCLUDED_REASONS
    seconds: float

    @property
    def valued(self) -> np.ndarray:
        return self.reason == VALUED

    def excluded(self) -> dict:
        """{why: patterns} of those without a value, by EXCLUDED_REASONS."""
        return {why: int(np.sum(self.reason == code)) for code, why in EXCLUDED_REASONS.items()}

    def arrays(self) -> dict:
        """As granforce.io.enumerate_progress keeps a chunk."""
        return {"values": self.values, "reason": self.reason, "converged": self.valued,
                "seconds": np.float64(self.seconds)}

    def part(self, start: int, stop: int) -> "FrictionRows":
        """Rows start to stop (their seconds apportioned by count)."""
        share = (stop - start) / max(1, self.reason.size)
        return FrictionRows(self.values[start:stop], self.reason[start:stop], self.seconds * share)

    @classmethod
    def from_arrays(cls, arrays: dict) -> "FrictionRows":
        return cls(arrays["values"], arrays["reason"].astype(np.uint8), float(arrays["seconds"]))

    @classmethod
    def join(cls, parts: list["FrictionRows"], k: int) -> "FrictionRows":
        if not parts:
            return cls(np.empty((0, k)), np.empty(0, np.uint8), 0.0)
        return cls(np.concatenate([p.values for p in parts]), np.concatenate([p.reason for p in parts]),
                   float(sum(p.seconds for p in parts)))


def allowed_patterns(problem) -> np.ndarray:
    """The pattern indices (bit p = particle p + 1, 1 = stiff) the problem's constraints allow,
    in increasing order."""
    c = problem.constraints
    if c is None or c.empty:
        return np.arange(1 << problem.n, dtype=np.int64)
    return np.concatenate(list(c.feasible_indices()))


def value_patterns(problem, indices: np.ndarray) -> FrictionRows:
    """Each pattern of ``indices`` relaxed and valued by the problem, one after another."""
    t0 = time.perf_counter()
    genomes = genomes_of(indices, problem.n)
    values, ok = problem.evaluator(genomes)
    reason = reason_codes(problem, genomes, ok)
    return FrictionRows(np.where(ok[:, None], values, np.nan), reason, time.perf_counter() - t0)


def value_all(problem, indices: np.ndarray, done: FrictionRows | None = None,
              keep: Callable[[int, FrictionRows], None] | None = None,
              progress: Callable[[int, int], None] | None = None, chunk: int | None = None) -> FrictionRows:
    """Every pattern of ``indices`` valued, chunk by chunk (``CHUNK`` patterns by default):
    ``done`` the rows a resumed run made before (the first of ``indices``), ``keep(start, rows)``
    called with each new chunk."""
    chunk = CHUNK if chunk is None else chunk
    parts = [] if done is None else [done]
    start = 0 if done is None else done.reason.size
    total = indices.size
    if progress is not None:
        progress(start, total)
    for lo in range(start, total, chunk):
        rows = value_patterns(problem, indices[lo:lo + chunk])
        if keep is not None:
            keep(lo, rows)
        parts.append(rows)
        if progress is not None:
            progress(min(total, lo + chunk), total)
    return FrictionRows.join(parts, problem.k)


def certify(problem, indices: np.ndarray, rows: FrictionRows, column: int) -> Certificate:
    """The best valued pattern of objective ``column`` among all of ``indices``, with the patterns
    tied to it (within TIE_TOL, relative) and, where the problem's ramps are quasi-static, the
    best valued again by md's ramps (FrictionProblem.md_check)."""
    name = problem.names[column]
    v = rows.values[:, column]
    ok = rows.valued & np.isfinite(v)
    if not ok.any():
        raise ValueError(f"objective {name}: no pattern was valued")
    sign = 1.0 if problem.maximize[column] else -1.0
    best_row = int(np.flatnonzero(ok)[np.argmax(sign * v[ok])])
    best = float(v[best_row])
    ties = int(np.sum(ok & (np.abs(v - best) <= TIE_TOL * max(1.0, abs(best)))))
    genome = genomes_of(indices[best_row:best_row + 1], problem.n)[0]
    md = problem.md_check(genome) if hasattr(problem, "md_check") else None
    md_difference = None   # where md did not value it again (an md search, or md's ramp unusable)
    if md is not None and md.get(name) is not None:
        md_difference = abs(float(md[name]) - best)
    how = (f"every one of {indices.size:,} patterns relaxed along its own path, the best of the "
           f"{int(ok.sum()):,} valued (excluded: " + ", ".join(f"{n:,} {why}" for why, n in rows.excluded().items())
           + ")")
    if md is not None:
        how += "; the best valued again by md's ramps"
    top = np.flatnonzero(ok)[np.argsort(-sign * v[ok], kind="stable")[:5]]
    return Certificate(name, best, genome_to_str(genome), None, ties, int(md is not None), md_difference, how,
                       [(genome_to_str(genomes_of(indices[r:r + 1], problem.n)[0]), float(v[r])) for r in top])
