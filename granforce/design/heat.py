"""The solved packing's contacts as a thermal network: the mechanics feeds the heat.

A Hertz contact of overlap d between disks of effective radius R* is sqrt(R* d) wide on
either side of its centre (the contact radius of LAMMPS's ``tangential mindlin``); its
overlap follows from its force, F = k* sqrt(R*) d^1.5 (granforce.dem.forces). Lengths of the
solver are in units of D, so a half-width in mm is a * diameter_mm.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.thermal.network import ThermalNetwork
from granforce.thermal.params import ThermalParams



@dataclass(frozen=True, eq=False)
class PackingContacts:
    """Every contact of g solved states, flat: genome g's are rows offsets[g]:offsets[g+1];
    ``j`` is a particle or a wall code (negative); ``half_width`` in units of D."""

    offsets: np.ndarray
    i: np.ndarray
    j: np.ndarray
    half_width: np.ndarray


def packing_contacts(scene, genomes, q) -> PackingContacts:
    from granforce.dem.geometry.network import contact_list, input_force

    genomes = np.atleast_2d(genomes)
    contacts, _ = contact_list(scene, genomes, q)
    k = scene.stiffness(genomes)
    g_of = np.repeat(np.arange(genomes.shape[0]), np.diff(contacts.offsets))
    i, j = contacts.i, contacts.j
    ri = scene.radius[i]
    ki = k[g_of, i]
    pair = j >= 0
    jj = np.where(pair, j, 0)
    rj = scene.radius[jj]
    kj = k[g_of, jj]
    r_eff = np.where(pair, ri * rj / (ri + rj), ri)
    k_eff = np.where(pair, ki * kj / (ki + kj), ki)
    force = contacts.force * input_force(scene)
    overlap = (force / (k_eff * np.sqrt(r_eff))) ** (2.0 / 3.0)
    return PackingContacts(contacts.offsets, i, j, np.sqrt(r_eff * overlap))


def networks(params: ThermalParams, n: int, contacts: PackingContacts):
    """(loss (g, n), pair offsets (g+1,), pairs (m, 2), conductance (m,)) of every state."""
    g = contacts.offsets.size - 1
    mm = params.diameter_mm
    pair = contacts.j >= 0
    g_of = np.repeat(np.arange(g), np.diff(contacts.offsets))
    loss = np.full((g, n), params.loss)
    wall = ~pair
    np.add.at(loss, (g_of[wall], contacts.i[wall]), params.wall_conductance(contacts.half_width[wall] * mm))
    pairs = np.stack([contacts.i[pair], contacts.j[pair]], axis=1)
    offsets = np.concatenate([[0], np.cumsum(np.bincount(g_of[pair], minlength=g))]).astype(np.int64)
    conductance = np.asarray(params.contact_conductance(contacts.half_width[pair] * mm), float).reshape(-1)
    return loss, offsets, pairs, conductance


def network_of(params: ThermalParams, scene, genome, q) -> ThermalNetwork:
    """The thermal network of one solved state."""
    loss, offsets, pairs, g = networks(params, scene.n, packing_contacts(scene, genome, q))
    return ThermalNetwork(loss[0], pairs, g)


def holding_power(params: ThermalParams, scene, genomes, q) -> tuple[np.ndarray, np.ndarray]:
    """(power_W, holdable) of solved states (inf where a pattern cannot be held); vacancies
    and genomes are the scene's."""
    from granforce.thermal.steady import hold_many

    genomes = np.atleast_2d(genomes)
    loss, offsets, pairs, g = networks(params, scene.n, packing_contacts(scene, genomes, q))
    soft = (genomes == 0) & scene.active[None, :]
    return hold_many(params, scene.n, loss, offsets, pairs, g, soft)
