"""The search problem of static logic gates (granforce.search.problem.Problem; built from a
config by granforce.config.build): a composed scene (granforce.dem.composed), continuous genes
(granforce.design.genes), the input cases (granforce.design.gate_inputs) and gate objectives
(granforce.design.gate_measures) on one output force.

A design is a row of genes. It is evaluated by solving every input case from the scene's start
(the paper's protocol: each case freshly assembled); a case that does not converge, or converges
on a saddle, makes the design infeasible, as a saddle does a pattern.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from granforce.dem.composed.adjoint import contact_sensitivity
from granforce.dem.composed.scene import ComposedScene
from granforce.dem.composed.static import ComposedState, static_state
from granforce.design.gate_inputs import GateInputs
from granforce.design.gate_measures import gate_gradient, gate_value, truth_table
from granforce.design.genes import GeneSpace
from granforce.design.problems.plain import PlainProblem


@dataclass(frozen=True)
class StaticGateSpec:
    name: str
    truth: object            # a gate's name or a {case: 0|1} table
    measure: str             # welch | margin
    output: tuple            # (particle, body): body a particle, or a wall's code -1 - w (0-based)
    kind: str = "gate"
    integer: bool = False
    solved: bool = True

    @property
    def maximize(self) -> bool:
        return True


@dataclass(frozen=True, eq=False)
class CaseOutcome:
    case: str
    output: float            # the output contact's force, the scene's force units
    state: ComposedState


@dataclass
class StaticGateProblem(PlainProblem):
    scene: ComposedScene
    space: GeneSpace
    inputs: GateInputs
    specs: list                   # StaticGateSpec, one output contact for all
    names: list = field(default_factory=list)
    maximize: list = field(default_factory=list)
    primary: int = 0
    flips: None = None
    value_bounds: list = field(default_factory=list)
    # the composed solver's tol, max_fire and max_newton (granforce.dem.composed.static)
    solve_options: dict = field(default_factory=dict)
    GENOME_KIND = "static gate design"

    def __post_init__(self):
        outputs = {s.output for s in self.specs}
        if len(outputs) != 1:
            raise ValueError("the gate objectives of one search share one output")
        self.output = next(iter(outputs))
        self.names = [s.name for s in self.specs]
        self.maximize = [True] * len(self.specs)
        self.cases = self.inputs.cases
        self._targets = [truth_table(s.truth, self.cases) for s in self.specs]
        self._base_radius = self.scene.radius.copy()
        self.solves = 0

    # ---- what a search asks of a problem (granforce.search.problem.Problem) ------------------
    @property
    def n(self) -> int:
        return self.space.size

    @property
    def k(self) -> int:
        return len(self.specs)

    @property
    def constraints(self) -> GeneSpace:
        return self.space

    @property
    def settings(self):
        from types import SimpleNamespace

        return SimpleNamespace(solver="composed static (FIRE, Newton, Hessian test)", law=self.scene.laws.normal,
                               boundary=f"{self.scene.boundary.x}, {self.scene.boundary.top} top")

    def describe(self, genes) -> dict:
        k, e = self.space.decode(np.asarray(genes, dtype=float))
        return {"stiffness": [float(v) for v in k], "expansion": [float(v) for v in e]}

    def gene_owners(self) -> list:
        """(gene kind "stiffness" or "expansion", particle) of every gene, in the genes' order."""
        return ([("stiffness", int(i)) for i in self.space.stiffness_genes]
                + [("expansion", int(i)) for i in self.space.expansion_genes])

    def live_genes(self) -> np.ndarray:
        """The genes some input case reads: an input's encoded gene is overridden in every case."""
        dead = {(what, int(i)) for what in ("stiffness", "expansion") for i in self.inputs.overrides(what)}
        return np.array([g for g, owner in enumerate(self.gene_owners()) if owner not in dead], dtype=np.int64)

    def mirror_gene_pairs(self) -> list:
        """(g, h) of live genes of one kind on mirror-image particles (x about the packing's
        middle, the same y), g < h."""
        scene = self.scene
        x, y = scene.positions[0::2], scene.positions[1::2]
        axis = x[scene.active].min() + x[scene.active].max()
        owners = self.gene_owners()
        index = {owners[g]: int(g) for g in self.live_genes()}
        pairs = set()
        for (what, i), g in index.items():
            gap = np.abs(x - (axis - x[i])) + np.abs(y - y[i])
            j = int(np.argmin(np.where(scene.active, gap, np.inf)))
            if gap[j] < 1e-9 * max(1.0, axis) and j != i and (what, j) in index:
                pairs.add(tuple(sorted((g, index[(what, j)]))))
        return sorted(pairs)

    def size_design(self) -> bool:
        """Every live gene an expansion (granforce.design.continuous.gene_scan's starts serve it)."""
        owners = self.gene_owners()
        live = self.live_genes()
        return live.size > 0 and all(owners[g][0] == "expansion" for g in live)

    # ---- evaluation --------------------------------------------------------------------------
    def case_scene_and_k(self, case: str, k: np.ndarray, e: np.ndarray):
        kc, ec, points = self.inputs.apply(case, k, e, self.scene.points)
        scene = replace(self.scene, radius=self._base_radius * (1.0 + ec), points=points)
        return scene, kc

    def outcomes(self, genes) -> list[CaseOutcome]:
        """Every input case of one design, solved."""
        k, e = self.space.decode(np.asarray(genes, dtype=float))
        out = []
        a, b = self.output
        for case in self.cases:
            scene, kc = self.case_scene_and_k(case, k, e)
            state = static_state(scene, kc, **self.solve_options)
            self.solves += 1
            force = float(state.wall_forces(-1 - b)[a]) if b < 0 else _pair_force(state, a, b)
            out.append(CaseOutcome(case, force, state))
        return out

    def values_of(self, outputs: np.ndarray) -> np.ndarray:
        return np.array([gate_value(s.measure, t, outputs) for s, t in zip(self.specs, self._targets)])

    def evaluator(self, genomes: np.ndarray, progress=None):
        """(values (m, k), feasible (m,)); ``progress(done, m)`` every 64 designs."""
        from granforce.search.stop import checkpoint

        genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
        obj = np.full((genomes.shape[0], self.k), np.nan)
        ok = np.zeros(genomes.shape[0], dtype=bool)
        for r, g in enumerate(genomes):
            cases = self.outcomes(g)
            ok[r] = all(c.state.converged for c in cases)
            if ok[r]:
                obj[r] = self.values_of(np.array([c.output for c in cases]))
            if progress is not None and (r + 1) % 64 == 0:
                checkpoint()
                progress(r + 1, genomes.shape[0])
        return obj, ok

    def value_and_gradient(self, genes, objective: int = 0):
        """(value, d value / d genes, feasible) of one objective at one design, by the adjoint."""
        genes = np.asarray(genes, dtype=float)
        k, e = self.space.decode(genes)
        a, b = self.output
        outputs = np.empty(len(self.cases))
        d_out = np.zeros((len(self.cases), self.space.size))
        ns = self.space.stiffness_genes.size
        for c, case in enumerate(self.cases):
            scene, kc = self.case_scene_and_k(case, k, e)
            state = static_state(scene, kc, **self.solve_options)
            self.solves += 1
            if not state.converged:
                return np.nan, np.zeros(self.space.size), False
            outputs[c], dk, dr = contact_sensitivity(scene, state, kc, a, b)
            # a gene the case overrides (an input's encoded value) has no effect on it
            dk[self.inputs.overrides("stiffness")] = 0.0
            dr[self.inputs.overrides("expansion")] = 0.0
            d_out[c, :ns] = dk[self.space.stiffness_genes]
            d_out[c, ns:] = dr[self.space.expansion_genes] * self._base_radius[self.space.expansion_genes]
        spec, targets = self.specs[objective], self._targets[objective]
        return (float(gate_value(spec.measure, targets, outputs)), gate_gradient(spec.measure, targets, outputs, d_out),
                True)

    def best_record(self, genome, ident: int, first: int, objectives) -> dict:
        cases = self.outcomes(np.asarray(genome, dtype=float))
        d = self.describe(genome)
        return {"genome": " ".join(f"{v:.6g}" for v in np.asarray(genome, float)), "id": int(ident),
                "first_generation": int(first), "objectives": objectives, "stiffness": d["stiffness"],
                "expansion": d["expansion"], "outputs": np.array([c.output for c in cases])}


def _pair_force(state: ComposedState, a: int, b: int) -> float:
    hit = ((state.contact_i == a) & (state.contact_j == b)) | ((state.contact_i == b) & (state.contact_j == a))
    return float(state.contact_force[hit].sum())
