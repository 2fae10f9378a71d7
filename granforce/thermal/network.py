"""The thermal network of one packing: a node per particle, a conductance per contact.

It is built from plain arrays (which particles touch, and how wide each contact is), so that
the thermal model knows nothing of how a packing was solved (granforce.design.heat does the
translation from a solved state).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.thermal.params import ThermalParams


@dataclass(frozen=True, eq=False)
class ThermalNetwork:
    """``loss[p]``: W/K from particle p to ambient (the surroundings plus the walls it
    touches); ``pairs`` (m, 2) 0-based particles in contact, ``conductance`` (m,) W/K."""

    loss: np.ndarray
    pairs: np.ndarray
    conductance: np.ndarray

    @property
    def n(self) -> int:
        return int(self.loss.size)

    def matrix(self) -> np.ndarray:
        """K (n, n), symmetric and diagonally dominant: P = K (T - T_ambient) in the steady state."""
        k = np.diag(self.loss.astype(float))
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        np.add.at(k, (i, i), self.conductance)
        np.add.at(k, (j, j), self.conductance)
        np.add.at(k, (i, j), -self.conductance)
        np.add.at(k, (j, i), -self.conductance)
        return k

    def flows(self, rise: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(net heat into each node from its contacts, heat each node loses to ambient), W,
        for temperature rises ``rise`` (n,) or (n, t) above ambient."""
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        g = self.conductance.reshape((-1,) + (1,) * (rise.ndim - 1))
        across = g * (rise[j] - rise[i])   # from j to i
        into = np.zeros_like(rise, dtype=float)
        np.add.at(into, i, across)
        np.add.at(into, j, -across)
        return into, self.loss.reshape((-1,) + (1,) * (rise.ndim - 1)) * rise

    def neighbours(self, p: int) -> list[int]:
        i, j = self.pairs[:, 0], self.pairs[:, 1]
        return sorted(set(j[i == p].tolist()) | set(i[j == p].tolist()))


def network_from_contacts(params: ThermalParams, n: int, pairs, pair_half_width_mm, wall_particles=(),
                          wall_half_width_mm=()) -> ThermalNetwork:
    """The network of n particles with contacts ``pairs`` (m, 2) of half-widths (mm) and wall
    contacts of ``wall_particles`` (each listed once per wall it touches)."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    pair_g = np.asarray(params.contact_conductance(np.asarray(pair_half_width_mm, float)), float).reshape(-1)
    loss = np.full(n, params.loss)
    walls = np.asarray(wall_particles, dtype=np.int64).reshape(-1)
    if walls.size:
        np.add.at(loss, walls, np.asarray(params.wall_conductance(np.asarray(wall_half_width_mm, float)),
                                          float).reshape(-1))
    if pairs.size and (pairs.min() < 0 or pairs.max() >= n or np.any(pairs[:, 0] == pairs[:, 1])):
        raise ValueError(f"contact pairs must join two different particles 0..{n - 1}")
    return ThermalNetwork(loss, pairs, pair_g)


def isolated(params: ThermalParams, n: int) -> ThermalNetwork:
    """n particles that touch nothing (a log of single particles, the calibration)."""
    return network_from_contacts(params, n, np.zeros((0, 2), np.int64), np.zeros(0))
