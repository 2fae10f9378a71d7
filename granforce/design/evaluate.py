"""Library layer of ``granforce simulate``: solve genomes, evaluate objectives, load sweeps."""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from granforce.dem.geometry.contacts import ContactNetwork, contact_network, rattlers
from granforce.dem.geometry.network import contact_list, particle_loads
from granforce.dem.scene import Scene
from granforce.dem.solve import SolverSettings, SolveResult, overlap_max, refuse_crushing_load, solve
from granforce.dem.status import SADDLE
from granforce.design.objectives import POWER_COLUMN, ObjectiveSpec, evaluate, paper_objectives
from granforce.genome import genome_to_str


@dataclass(frozen=True, eq=False)
class Simulation:
    """Every genome solved once per load case. ``result`` and ``scene`` are the first case's
    (the only one without load_cases); ``objectives`` are NaN where any case is no value: not
    converged, or past the contact law's range (``SolveResult.usable``)."""

    scene: Scene
    settings: SolverSettings
    specs: list
    result: SolveResult
    objectives: np.ndarray          # (g, k); NaN where a solve did not converge
    network: ContactNetwork | None  # single genome only, first case
    rattlers: np.ndarray            # single genome only (0-based), first case
    scenes: list = None             # one per load case
    results: list = None            # SolveResult per load case
    loads: list = None              # granforce.dem.geometry.network.Loads per case (None where nothing needed it)
    bound_values: np.ndarray = None  # (g, b) the bounds' quantities
    bounds: list = None             # (spec, lo, hi) per bound
    fixed: dict = None              # constraints.fixed: 0-based particle -> bit (1 = stiff)
    contact_lists: list = None      # granforce.dem.geometry.network.Contacts per case, without normals (None: not asked for)

    @property
    def genome_strings(self) -> list[str]:
        return [genome_to_str(g) for g in self.result.genomes]

    @property
    def converged(self) -> np.ndarray:
        """(g,) a value in every case: converged and within the contact law's range. A state
        whose disks the load crushes past Hertz's range is no value, as a saddle is none, so
        every search (AFPO, random search, the gradient design) leaves it out."""
        return np.logical_and.reduce([r.usable for r in self.results])

    @property
    def past_law(self) -> np.ndarray:
        """(g,) converged in every case, but some case's largest overlap is past the law's range."""
        return (np.logical_and.reduce([r.converged for r in self.results])
                & np.logical_or.reduce([r.past_law for r in self.results]))

    @property
    def overlap_max(self) -> np.ndarray:
        """(g,) the largest overlap over every case, units of D."""
        return np.max([r.overlap_max for r in self.results], axis=0)

    def reason(self, row: int) -> str | None:
        """Why genome ``row`` is no value (the first case that is none, named where there are
        several), None where it is one."""
        for c, r in enumerate(self.results):
            why = r.unusable_reason(row)
            if why is not None:
                return why if len(self.results) == 1 else f"case {c + 1}: {why}"
        return None

    @property
    def constrained(self) -> bool:
        return bool(self.bounds or self.fixed)

    @property
    def feasible(self) -> np.ndarray:
        """Converged in every case, every fixed particle as fixed, and within every bound."""
        ok = self.converged.copy()
        for p, bit in (self.fixed or {}).items():
            ok &= self.result.genomes[:, p] == bit
        for c, (_, lo, hi) in enumerate(self.bounds or []):
            v = self.bound_values[:, c]
            ok &= (v >= lo) & (v <= hi)
        return ok

    def case_loads(self, case: int):
        """The contact report of a case (computed now where the objectives did not need it)."""
        if self.loads[case] is None:
            r = self.results[case]
            self.loads[case] = particle_loads(self.scenes[case], r.genomes, r.q)
        return self.loads[case]

    def contacts(self, case: int = 0):
        """Every contact of a case (i, j, force; no normals), from the pass that gave its loads
        where ``with_contacts`` asked for it."""
        if self.contact_lists is None:
            object.__setattr__(self, "contact_lists", [None] * len(self.results))
        if self.contact_lists[case] is None:
            r = self.results[case]
            self.contact_lists[case], loads = contact_list(self.scenes[case], r.genomes, r.q, normals=False)
            if self.loads[case] is None:
                self.loads[case] = loads
        return self.contact_lists[case]


def simulate_genomes(scene, genomes, settings: SolverSettings | None = None,
                     specs: Sequence[ObjectiveSpec] | None = None, with_network: bool = False,
                     executor=None, bounds: Sequence | None = None, with_loads: bool = False,
                     progress=None, fixed: dict | None = None, with_contacts: bool = False) -> Simulation:
    """Solve each genome in each load case (``scene``: one Scene or a list, one per case) and
    evaluate the objectives and the bounds' quantities (``bounds``: (spec, lo, hi)); ``fixed``
    (0-based particle -> bit) only decides ``feasible``: a pattern that breaks it is solved too.
    ``progress(done, total)`` is called as chunks of genomes finish (granforce.design.executor).
    The contact report (the loads of granforce.dem.geometry.network) is computed where an objective or
    bound needs it or ``with_loads`` asks; ``with_contacts`` (a file's contact lists) computes
    it with every case's contacts in the same pass."""
    from granforce.dem.solve import as_genome_matrix
    from granforce.design.executor import LocalExecutor

    settings = settings or SolverSettings()
    scenes = list(scene) if isinstance(scene, (list, tuple)) else [scene]
    specs = list(specs) if specs is not None else paper_objectives(scenes[0].n_bottom)
    bounds = list(bounds or [])
    results = []
    for c, sc in enumerate(scenes):
        report = None if progress is None else (
            lambda done, total, c=c: progress(c * total + done, len(scenes) * total))
        r = (executor or LocalExecutor()).solve(sc, as_genome_matrix(genomes, sc.n), settings, report)
        if r.overlap_max is None:   # a batch put together from chunks that dropped it
            r = replace(r, overlap_max=overlap_max(sc, r.q))
        results.append(r)
    result = results[0]
    quantities = specs + [b[0] for b in bounds]
    loads = [None] * len(scenes)
    contacts = [None] * len(scenes)
    for c, (sc, r) in enumerate(zip(scenes, results)):
        if with_contacts:
            contacts[c], loads[c] = contact_list(sc, r.genomes, r.q, normals=False)
        elif with_loads or any(q.needs_loads and q.case == c for q in quantities):
            loads[c] = particle_loads(sc, r.genomes, r.q)
        if loads[c] is not None:
            thermal = next((q.thermal for q in quantities if q.kind == "power" and q.case == c), None)
            if thermal is not None:
                from granforce.design.heat import holding_power

                loads[c].extra[POWER_COLUMN] = holding_power(thermal, sc, r.genomes, r.q)[0]
    forces = [r.forces for r in results]
    obj = evaluate(specs, result.genomes, forces, loads)
    conv = np.logical_and.reduce([r.usable for r in results])
    obj[~conv] = np.nan
    bvals = evaluate([b[0] for b in bounds], result.genomes, forces, loads)
    bvals[~conv] = np.nan
    network = None
    ratt = np.zeros(0, dtype=np.int64)
    from granforce.dem.composed.scene import ComposedScene

    # a composed state lists its own contacts (ComposedState.contact_*); the network reads the paper's q
    if with_network and len(result) == 1 and not isinstance(scenes[0], ComposedScene):
        k = scenes[0].stiffness(result.genomes[0])
        network = contact_network(result.q[0], k, scenes[0].radius, scenes[0].active, scenes[0].width)
        ratt = rattlers(network, scenes[0].active)
    return Simulation(scenes[0], settings, specs, result, obj, network, ratt, scenes, results, loads, bvals, bounds,
                      dict(fixed or {}), contacts)


@dataclass(frozen=True, eq=False)
class SweepResult:
    genome: str
    loads: np.ndarray            # (s,) F_i / (k_soft D^2)
    forces: np.ndarray           # (s, n_bottom) F_o,p / F_i
    converged: np.ndarray
    residual: np.ndarray
    network_changed: np.ndarray  # (s,) the set of force-carrying contacts differs from the step before
    n_contacts: np.ndarray
    buckled: np.ndarray          # (s,) the previous state had become a saddle and was nudged off it
    # (s,) each step's largest overlap, units of D (NaN where a step did not converge); a step
    # past OVERLAP_BOUND keeps its values, as the sweep is a reading of the model and not a search
    overlap_max: np.ndarray = None


def _contact_keys(net: ContactNetwork) -> set:
    return set(zip(net.i.tolist(), net.j.tolist()))


def sweep_load(scene: Scene, genome: str, loads: np.ndarray, settings: SolverSettings | None = None) -> SweepResult:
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
    overlaps = np.full(steps, np.nan)
    # refused before the first step, not at the step that crushes: nothing solved is thrown away
    for load in loads:
        refuse_crushing_load(scene.with_load(float(load)))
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
        overlaps[s] = r.overlap_max[0]
        net = contact_network(r.q[0], k, scene.radius, scene.active, scene.width)
        keys = _contact_keys(net)
        ncont[s] = len(keys)
        changed[s] = keys_before is not None and keys != keys_before
        keys_before = keys
        current = replace(step_scene, q0=r.q[0].copy())
    return SweepResult(genome, np.asarray(loads, float), forces, conv, res, changed, ncont, buckled, overlaps)
