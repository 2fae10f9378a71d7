"""The solved packing's contacts as a thermal network: the mechanics feeds the heat.

A Hertz contact of overlap d between disks of effective radius R* is sqrt(R* d) wide on
either side of its centre (the contact radius of LAMMPS's ``tangential mindlin``); its
overlap follows from its force, F = k* sqrt(R*) d^1.5 (granforce.dem.forces). Lengths of the
solver are in units of D, so a half-width in mm is a * diameter_mm.

A composed scene (granforce.dem.composed: another law, a fixed top, a periodic x) takes its
contacts from the composed static solver's contact list at the solved state, each with the
overlap d of its positions (whatever law made that overlap), and the same half-width
sqrt(R* d): the disks are the same silicone shells, the law is the model of their force.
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
    from granforce.dem.scene import Scene

    if not isinstance(scene, Scene):
        return composed_contacts(scene, genomes, q)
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


def composed_contacts(scene, genomes, q) -> PackingContacts:
    """Every contact of g solved states of a composed scene (granforce.dem.composed.scene), from
    the composed solver's own contact list at each state (pairs across a periodic x included,
    walls as -1 - w: the same codes as the paper scene's), each half-width sqrt(R* d) of its
    overlap d at the state (R* = R_i at a wall)."""
    from granforce.dem.composed import kernels as kn
    from granforce.dem.composed.static import pair_list

    genomes = np.atleast_2d(genomes)
    q = np.atleast_2d(np.asarray(q, dtype=np.float64))
    offsets, ii, jj, half = [0], [], [], []
    pairs = np.empty((max(8 * scene.n, 16), 2), dtype=np.int64)
    for row in range(genomes.shape[0]):
        k = np.ascontiguousarray(scene.stiffness(genomes[row]), dtype=np.float64)
        qr = np.ascontiguousarray(q[row])
        pairs, n_pairs, _ = pair_list(scene, qr, pairs)
        cap = n_pairs + 4 * scene.n
        bi, bj = np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64)
        bf, bd = np.empty(cap), np.empty(cap)
        c = kn.contact_list(qr, k, k, scene.radius, scene.active, pairs, n_pairs, scene.law_code, scene.rule_code,
                            scene.periodic, scene.width, scene.free_top,
                            scene.height if scene.height is not None else 0.0, bi, bj, bf, bd)
        i, j, d = bi[:c], bj[:c], bd[:c]
        ri = scene.radius[i]
        rj = scene.radius[np.where(j >= 0, j, 0)]
        r_eff = np.where(j >= 0, ri * rj / (ri + rj), ri)
        ii.append(i.copy())
        jj.append(j.copy())
        half.append(np.sqrt(r_eff * d))
        offsets.append(offsets[-1] + c)
    cat = (lambda parts, dtype: np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype))
    return PackingContacts(np.asarray(offsets, dtype=np.int64), cat(ii, np.int64), cat(jj, np.int64),
                           cat(half, np.float64))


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
