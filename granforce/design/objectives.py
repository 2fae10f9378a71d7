"""Objectives are data: what a quantity measures (a wall force, a particle's load, a count of
soft or stiff particles, a flip count, the power that holds a pattern) and which way it is
optimised. Pure numpy."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

KINDS = ("force", "contact", "count", "flips", "power")

# the contact report's column with each state's least holding power (granforce.design.heat)
POWER_COLUMN = "holding_power_W"


@dataclass(frozen=True)
class ObjectiveSpec:
    name: str
    kind: str                        # "force" | "contact" | "count" | "flips" | "power"
    particles: tuple[int, ...] = ()  # 0-based particles: force (on ``wall``), contact, count (the active ones)
    start: np.ndarray | None = None  # start genome (flips)
    maximize: bool = True
    wall: str = "bottom"             # force: which wall
    measure: str = "max"             # contact: "max" (largest single contact) or "sum"
    of: str = "soft"                 # count: "soft" or "stiff"
    case: int = 0                    # force, contact, power: index of the load case
    thermal: object = None           # power: granforce.thermal.params.ThermalParams
    loads: tuple | None = None       # slope: the F_i range (lo, hi) of the fit along the ramp
    over: str = "mean"               # slope: over an ensemble's draws, "mean" or "worst"

    @property
    def solved(self) -> bool:
        """Its value needs a solved state (force, contact, power, slope); counts and flips are the pattern's."""
        return self.kind in ("force", "contact", "power", "slope")

    @property
    def integer(self) -> bool:
        return self.kind in ("count", "flips")

    @property
    def needs_loads(self) -> bool:
        """Its value needs the contact report (:func:`granforce.dem.geometry.network.particle_loads`),
        not only the solver's bottom-wall forces (a power needs its contacts too)."""
        return self.kind in ("contact", "power") or (self.kind == "force" and self.wall != "bottom")


def paper_objectives(n_bottom: int = 5) -> list[ObjectiveSpec]:
    """O0 (middle), O1 (odd particles) and O2 (even particles) of the paper's bottom row."""
    mid = n_bottom // 2
    odd = tuple(range(0, n_bottom, 2))
    even = tuple(range(1, n_bottom, 2))
    specs = [ObjectiveSpec("O0", "force", (mid,)), ObjectiveSpec("O1", "force", odd)]
    if even:
        specs.append(ObjectiveSpec("O2", "force", even))
    return specs


def geometric_mean(values: np.ndarray) -> np.ndarray:
    """Row-wise geometric mean of forces (a particle that lost its contact gives 0)."""
    sel = np.clip(values, 0.0, None)
    return np.prod(sel, axis=1) ** (1.0 / sel.shape[1])


def pattern_value(spec: ObjectiveSpec, genomes: np.ndarray) -> np.ndarray:
    """A count or flips quantity of each genome (no solve needed)."""
    g = np.atleast_2d(genomes)
    if spec.kind == "flips":
        return np.count_nonzero(g != spec.start[None, :], axis=1).astype(float)
    bit = 1 if spec.of == "stiff" else 0
    return np.count_nonzero(g[:, list(spec.particles)] == bit, axis=1).astype(float)


def quantity_value(spec: ObjectiveSpec, genomes: np.ndarray, forces: np.ndarray, loads=None) -> np.ndarray:
    """One quantity of each genome. ``forces``: the case's bottom-wall forces / F_i (the
    solver's); ``loads``: its :class:`granforce.dem.geometry.network.Loads`, needed where
    ``spec.needs_loads``."""
    if not spec.solved:
        return pattern_value(spec, genomes)
    if spec.needs_loads and loads is None:
        raise ValueError(f"objective {spec.name} needs the contact report of the solved states")
    if spec.kind == "power":
        return loads.extra[POWER_COLUMN]
    if spec.kind == "force":
        if spec.wall == "bottom":
            return geometric_mean(np.atleast_2d(forces)[:, list(spec.particles)])
        return geometric_mean(loads.wall(spec.wall)[:, list(spec.particles)])
    per = loads.contact_max if spec.measure == "max" else loads.contact_sum
    return per[:, list(spec.particles)].max(axis=1)


def evaluate(specs: Sequence[ObjectiveSpec], genomes: np.ndarray, forces, loads=None) -> np.ndarray:
    """(g, k) objective values. ``forces`` is one (g, n_bottom) array of F_o,p / F_i, or a
    list of them, one per load case; ``loads`` a list of the cases' contact reports (or None
    where no objective needs one)."""
    g = np.atleast_2d(genomes)
    cases = [forces] if isinstance(forces, np.ndarray) else list(forces)
    loads = [None] * len(cases) if loads is None else list(loads)
    out = np.empty((g.shape[0], len(specs)))
    for c, spec in enumerate(specs):
        out[:, c] = quantity_value(spec, g, cases[spec.case] if spec.solved else None,
                                   loads[spec.case] if spec.solved else None)
    return out


def force_objectives(specs: Sequence[ObjectiveSpec]) -> list[int]:
    return [i for i, s in enumerate(specs) if s.kind == "force"]


def solved_objectives(specs: Sequence[ObjectiveSpec]) -> list[int]:
    """Objectives whose values need a solve (force, contact): the ones enumerate certifies."""
    return [i for i, s in enumerate(specs) if s.solved]
