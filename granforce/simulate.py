"""Library layer of ``granforce simulate``: solve genomes, evaluate objectives, load sweeps."""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from granforce.dem.contacts import ContactNetwork, contact_network, rattlers
from granforce.dem.scene import Scene
from granforce.dem.solve import SolverSettings, SolveResult, solve
from granforce.dem.status import SADDLE
from granforce.evo.objectives import ObjectiveSpec, evaluate, paper_objectives
from granforce.genome import genome_to_str


@dataclass(frozen=True, eq=False)
class Simulation:
    scene: Scene
    settings: SolverSettings
    specs: list
    result: SolveResult
    objectives: np.ndarray          # (g, k); NaN where the solve did not converge
    network: ContactNetwork | None  # single genome only
    rattlers: np.ndarray            # single genome only (0-based)

    @property
    def genome_strings(self) -> list[str]:
        return [genome_to_str(g) for g in self.result.genomes]


def simulate_genomes(scene: Scene, genomes, settings: SolverSettings | None = None,
                     specs: Sequence[ObjectiveSpec] | None = None, with_network: bool = False,
                     executor=None, progress=None) -> Simulation:
    """``progress(done, total)`` is called as chunks of genomes finish (granforce.executor)."""
    from granforce.dem.solve import as_genome_matrix
    from granforce.executor import LocalExecutor

    settings = settings or SolverSettings()
    specs = list(specs) if specs is not None else paper_objectives(scene.n_bottom)
    result = (executor or LocalExecutor()).solve(scene, as_genome_matrix(genomes, scene.n), settings, progress)
    obj = evaluate(specs, result.genomes, result.forces)
    obj[~result.converged] = np.nan
    network = None
    ratt = np.zeros(0, dtype=np.int64)
    if with_network and len(result) == 1:
        k = scene.stiffness(result.genomes[0])
        network = contact_network(result.q[0], k, scene.radius, scene.active, scene.width)
        ratt = rattlers(network, scene.active)
    return Simulation(scene, settings, specs, result, obj, network, ratt)


@dataclass(frozen=True, eq=False)
class LoadSweep:
    genome: str
    loads: np.ndarray            # (s,) F_i / (k_soft D^2)
    forces: np.ndarray           # (s, n_bottom) F_o,p / F_i
    converged: np.ndarray
    residual: np.ndarray
    network_changed: np.ndarray  # (s,) the set of force-carrying contacts differs from the step before
    n_contacts: np.ndarray
    buckled: np.ndarray          # (s,) the previous state had become a saddle and was nudged off it


def _contact_keys(net: ContactNetwork) -> set:
    return set(zip(net.i.tolist(), net.j.tolist()))


def sweep_load(scene: Scene, genome: str, loads: np.ndarray, settings: SolverSettings | None = None) -> LoadSweep:
    """Quasi-static loading: each load step starts from the previous equilibrium. The first
    step is the protocol-faithful solve from the touching lattice."""
    settings = settings or SolverSettings()
    steps = len(loads)
    nb = scene.n_bottom
    forces = np.full((steps, nb), np.nan)
    conv = np.zeros(steps, bool)
    res = np.full(steps, np.nan)
    changed = np.zeros(steps, bool)
    ncont = np.zeros(steps, np.int64)
    keys_before = None
    buckled = np.zeros(steps, bool)
    rng = np.random.default_rng(0)
    current = scene.with_load(loads[0])
    quasi = replace(settings, method="fire" if settings.method == "md" else settings.method, probe=False)
    k = scene.stiffness(np.frombuffer(genome.encode(), np.uint8) - 48)
    for s, load in enumerate(loads):
        step_scene = replace(current, load=float(load))
        r = solve(step_scene, genome, settings if s == 0 else quasi)
        if r.status[0] == SADDLE:
            # the previous equilibrium has buckled into a saddle; an exactly symmetric packing
            # would sit on it forever, a real one falls to one side: nudge it (seeded) and relax
            nudged = current.q0 + 1e-6 * rng.standard_normal(current.q0.size)
            r = solve(replace(step_scene, q0=nudged), genome, quasi)
            buckled[s] = True
        conv[s] = r.converged[0]
        res[s] = r.residual[0]
        if not conv[s]:
            continue
        forces[s] = r.forces[0]
        net = contact_network(r.q[0], k, scene.radius, scene.active, scene.width)
        keys = _contact_keys(net)
        ncont[s] = len(keys)
        changed[s] = keys_before is not None and keys != keys_before
        keys_before = keys
        current = replace(step_scene, q0=r.q[0].copy())
    return LoadSweep(genome, np.asarray(loads, float), forces, conv, res, changed, ncont, buckled)
