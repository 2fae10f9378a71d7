"""Static gates of soft/stiff patterns on the paper's scene (docs/gates.md, "Gates on the paper's
scene, certified"): the inputs are presses (downward point loads) on input particles, the output
a bottom disk's force on the floor, and a design is a 0/1 pattern (1 = stiff) solved by the
paper solver (granforce.dem.solve) in every input case.

Each input case is a load case of the scene: the top wall under scene.load, and a point load of
``inputs.off`` or ``inputs.on`` (in k_soft D^2, downward) on each input particle. The solver
gives each floor force over the case's F_i (top load plus the presses); the gate's outputs are
those forces times F_i, in k_soft D^2, so that the cases compare. A pattern is infeasible where
any case is not usable (not converged on a stable state, or past the contact law's range), as a
pattern is for the paper's objectives.

AFPO searches the patterns with its usual bit mutation (granforce.search.afpo); the pattern
gradient design ranks flips by the margin's first-order model over the four cases
(granforce.design.gate_gradient). The continuous gradient design's value_and_gradient is not
served: a bit has no derivative.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from granforce.dem.scene import Scene
from granforce.dem.solve import SolverSettings, solve
from granforce.design.gate_inputs import GateInputs
from granforce.design.gate_measures import gate_value, truth_table
from granforce.design.problems.plain import PlainProblem
from granforce.errors import UserError

GRADIENT_REFUSAL = ("a soft/stiff gate's genes are bits, which have no derivative: its gradient design flips them "
                    "(granforce.design.gate_gradient)")


def case_scenes(base: Scene, inputs: GateInputs) -> dict:
    """{case: the paper's scene with that case's presses}, every case of ``inputs``."""
    if inputs.encoding != "press":
        raise ValueError("a soft/stiff gate's inputs are presses (inputs.encoding: press)")
    out = {}
    for case in inputs.cases:
        points = np.array(base.points, dtype=float)
        for bit, p in zip(case, inputs.particles):
            points[p] = (0.0, -(inputs.on if bit == "1" else inputs.off))
        out[case] = base.with_loads(base.load, points)
    return out


def bottom_position(scene: Scene, particle: int) -> int:
    """The column of ``particle`` (0-based) in the solver's floor forces (its bottom row)."""
    bottom = np.arange(scene.n_bottom) if scene.bottom is None else np.asarray(scene.bottom)
    where = np.flatnonzero(bottom == particle)
    if where.size == 0:
        raise UserError(f"particle {particle + 1} is not in the bottom row (particles {(bottom + 1).tolist()})")
    return int(where[0])


@dataclass(frozen=True)
class BitSpace:
    """What the gate searches read of a design space (granforce.design.genes.GeneSpace's names):
    one bit a particle, stiffness 1 (soft) or k_ratio (stiff), no expansion."""

    scene: Scene

    @property
    def n(self) -> int:
        return self.scene.n

    @property
    def size(self) -> int:
        return self.scene.n

    @property
    def stiffness_genes(self) -> np.ndarray:
        return np.arange(self.scene.n)

    @property
    def expansion_genes(self) -> np.ndarray:
        return np.zeros(0, dtype=np.int64)

    @property
    def lower(self) -> np.ndarray:
        return np.zeros(self.scene.n)

    @property
    def upper(self) -> np.ndarray:
        return np.ones(self.scene.n)

    @property
    def k_lo(self) -> np.ndarray:
        return np.ones(self.scene.n)

    @property
    def k_hi(self) -> np.ndarray:
        return np.full(self.scene.n, float(self.scene.k_ratio))

    @property
    def e_lo(self) -> np.ndarray:
        return np.zeros(self.scene.n)

    e_hi = e_lo

    def decode(self, genes):
        bits = np.asarray(genes).astype(np.uint8)
        return self.scene.stiffness(bits[None, :])[0].astype(float), np.zeros(self.scene.n)

    def encode(self, k, e):
        """What simulate --stiffness asks: refused, a pattern is simulated by genome (below)."""
        raise UserError("simulate of a soft/stiff gate takes a genome: python -m granforce.pipeline.gates_certify "
                        "CONFIG --genome BITS (docs/gates.md)")

    def bits_of(self, k):
        """The pattern of per-particle stiffnesses, each 1 or k_ratio."""
        k = np.asarray(k, dtype=float)
        ratio = float(self.scene.k_ratio)
        bad = np.flatnonzero(~(np.isclose(k, 1.0, rtol=0, atol=1e-12) | np.isclose(k, ratio, rtol=0, atol=1e-12)))
        if bad.size:
            raise UserError(f"--stiffness: particle {bad[0] + 1}'s {k[bad[0]]:g} must be 1 (soft) or {ratio:g} (stiff) "
                            "(design.stiffness: binary)")
        return (k > 1.0 + 1e-9).astype(np.uint8)

    def sample(self, rng, count: int) -> np.ndarray:
        return rng.integers(0, 2, size=(int(count), self.scene.n), dtype=np.uint8)


@dataclass(frozen=True, eq=False)
class PatternCase:
    case: str
    output: float            # the output disk's floor force, k_soft D^2
    state: SimpleNamespace   # converged, force_scale, reason, residual, rattlers, zero_modes, overlap_max


@dataclass
class PatternGateProblem(PlainProblem):
    """A gate's search over soft/stiff patterns (granforce.search.problem.Problem): a design is a
    (23,) uint8 pattern; its values are the gate objectives' measures of the output floor force
    over the input cases."""

    scene: Scene                  # the paper's scene without presses
    inputs: GateInputs
    specs: list                   # granforce.design.problems.static_gate.StaticGateSpec, one output for all
    settings: SolverSettings = field(default_factory=SolverSettings)
    names: list = field(default_factory=list)
    maximize: list = field(default_factory=list)
    primary: int = 0
    flips: None = None
    value_bounds: list = field(default_factory=list)
    constraints: None = None
    GENOME_KIND = "pattern"

    def __post_init__(self):
        outputs = {s.output for s in self.specs}
        if len(outputs) != 1:
            raise ValueError("the gate objectives of one search share one output")
        self.output = next(iter(outputs))
        if self.output[1] != -3:
            raise UserError("a soft/stiff gate's output is a bottom disk's floor force ({particle: N, wall: bottom})")
        self.names = [s.name for s in self.specs]
        self.maximize = [True] * len(self.specs)
        self.cases = self.inputs.cases
        self.scenes = case_scenes(self.scene, self.inputs)
        self.column = bottom_position(self.scene, self.output[0])
        self._targets = [truth_table(s.truth, self.cases) for s in self.specs]
        self.space = BitSpace(self.scene)
        self.solves = 0

    @property
    def n(self) -> int:
        return self.scene.n

    @property
    def k(self) -> int:
        return len(self.specs)

    def describe(self, genes) -> dict:
        from granforce.genome import genome_to_str

        k, _ = self.space.decode(genes)
        return {"genome": genome_to_str(np.asarray(genes, np.uint8)), "stiffness": k.tolist()}

    # ---- evaluation ---------------------------------------------------------------------------
    def case_results(self, genomes: np.ndarray) -> dict:
        """{case: SolveResult} of every case for a (m, n) pattern stack."""
        genomes = np.atleast_2d(np.asarray(genomes)).astype(np.uint8)
        out = {}
        for case in self.cases:
            out[case] = solve(self.scenes[case], genomes, self.settings)
            self.solves += genomes.shape[0]
        return out

    def outputs_of(self, results: dict) -> tuple[np.ndarray, np.ndarray]:
        """(outputs (m, cases) in k_soft D^2, usable (m,)) of ``case_results``."""
        outs = np.column_stack([results[c].forces[:, self.column] * results[c].f_in for c in self.cases])
        ok = np.all(np.column_stack([results[c].usable for c in self.cases]), axis=1)
        return outs, ok

    def values_of(self, outputs: np.ndarray) -> np.ndarray:
        return np.stack([gate_value(s.measure, t, outputs) for s, t in zip(self.specs, self._targets)], axis=-1)

    def evaluator(self, genomes: np.ndarray, progress=None):
        """(values (m, k), usable (m,)): every case solved for the whole batch at once
        (``progress(m, m)`` once it is)."""
        genomes = np.atleast_2d(np.asarray(genomes)).astype(np.uint8)
        outs, ok = self.outputs_of(self.case_results(genomes))
        values = np.atleast_2d(self.values_of(outs))
        values[~ok] = np.nan
        if progress is not None:
            progress(genomes.shape[0], genomes.shape[0])
        return values, ok

    def outcomes(self, genes) -> list[PatternCase]:
        """Every input case of one pattern, solved (what simulate and a run's best report)."""
        bits = np.asarray(genes).astype(np.uint8)[None, :]
        results = self.case_results(bits)
        out = []
        for case in self.cases:
            r = results[case]
            why = r.unusable_reason(0)
            state = SimpleNamespace(converged=bool(r.usable[0]), force_scale=float(r.f_in),
                                    reason=why or r.reason(0), residual=float(r.residual[0]) * float(r.f_in),
                                    rattlers=np.zeros(0, bool), zero_modes=0,
                                    overlap_max=None if r.overlap_max is None else float(r.overlap_max[0]),
                                    doubt=bool(r.doubt[0]), multistable=bool(r.multistable[0]))
            out.append(PatternCase(case, float(r.forces[0, self.column] * r.f_in), state))
        return out

    def value_and_gradient(self, genes, objective: int = 0):
        raise UserError(GRADIENT_REFUSAL)

