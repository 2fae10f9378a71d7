"""The structured start of a size design (docs/gates.md, "Gradient design"): the corners of the
gene box, then line scans from the best of them, before any local run.

A size gene opens and closes contacts. The value of a design is smooth only between such
events and, where the solve starts from the same lattice every time, can jump where the state's
basin changes, so the best designs sit at the box's bounds or at a contact's edge, in windows a
random start rarely lands in. Measured on Welch et al.'s size-encoded NAND (2,000 evaluations,
5 seeds): the best value sits in a window 7% of a gene's range wide, bounded by a jump of 0.12
on one side; L-BFGS-B from random starts reached 0.2502 at best (most seeds stop at 0.1965), and
from these starts every seed reached 0.27242 (their best of 30 seeds: 0.27197).

So every corner is evaluated (where 2^m is at most a quarter of the budget), and from the
``top`` best distinct corners each gene, and each mirror pair of genes together, is scanned
over ``points`` values of its range (the grid shifted at random per seed). The best distinct
scan results are where the local runs begin.
"""
from __future__ import annotations

import itertools
from typing import Callable

import numpy as np

POINTS = 21     # a scan's values: a window of 5% of the range is always hit
TOP = 3         # distinct corners scanned from, and distinct scan results started from
SHARE = 4       # the corners take at most 1 / SHARE of the budget
SAME = 1e-9     # two values within this are one design family (mirror images, say)


def fits(live: np.ndarray, budget: int) -> bool:
    return live.size > 0 and 2 ** int(live.size) <= budget // SHARE


def distinct(scored: list, count: int) -> list:
    """The best ``count`` of (value, u) whose values differ by more than SAME, best first."""
    chosen: list = []
    for value, u in sorted(scored, key=lambda t: -t[0]):
        if not np.isfinite(value) or any(abs(value - v) <= SAME for v, _ in chosen):
            continue
        chosen.append((value, u))
        if len(chosen) == count:
            break
    return chosen


def scan_starts(value: Callable[[np.ndarray], float], base: np.ndarray, live: np.ndarray, pairs: list,
                rng: np.random.Generator, room: Callable[[], int], points: int = POINTS,
                top: int = TOP) -> list:
    """(value, u) of the best distinct scan results, best first. ``value(u)`` evaluates one
    design on the unit cube (-inf where infeasible); ``base`` sets the genes that are not live;
    ``room()`` is the evaluations left."""
    corners = []
    for bits in itertools.product((0.0, 1.0), repeat=live.size):
        if room() <= 0:
            return distinct(corners, top)
        u = base.copy()
        u[live] = bits
        corners.append((value(u), u))
    directions = [[int(g)] for g in live] + [list(p) for p in pairs]
    spacing = 1.0 / (points - 1)
    scanned = list(corners)
    for _, start in distinct(corners, top):
        grid = np.clip(np.linspace(0.0, 1.0, points) + (rng.random() - 0.5) * spacing, 0.0, 1.0)
        for genes in directions:
            for level in grid:
                if room() <= 0:
                    return distinct(scanned, top)
                u = start.copy()
                u[genes] = level
                scanned.append((value(u), u))
    return distinct(scanned, top)
