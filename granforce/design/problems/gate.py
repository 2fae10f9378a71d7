"""The search problem of the vibration scene's gates (granforce.search.problem.Problem; built from
a config by granforce.config.build.gate_problem), in the shape of the paper's patterns
(granforce.design.problems.patterns.PatternProblem).

A genome is a :class:`granforce.vibration.design.DesignSpace` row (stiffness tenths, two inputs).
Each design is evaluated by ``response.method``: the linear response of its static state at
every gate's frequency and output (one compiled call), or the authors' md. A design whose
static state does not converge on a minimum is reported as not converged and excluded."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from granforce.dem import status as st
from granforce.design.problems.plain import PlainProblem
from granforce.vibration.design import DesignSpace, design_label
from granforce.vibration.drives import Drives
from granforce.vibration.evaluate import LinearEvaluator
from granforce.vibration.md import md_gains
from granforce.vibration.scene import VibScene
from granforce.vibration.static import static_state


@dataclass
class GateProblem(PlainProblem):
    scene: VibScene
    specs: list                  # GateSpec
    space: DesignSpace
    method: str
    amplitude: float
    drag: float
    names: list = field(default_factory=list)
    maximize: list = field(default_factory=list)
    primary: int = 0
    flips: None = None
    value_bounds: list = field(default_factory=list)
    # a genome row: N stiffness tenths (10..100), then the two inputs, 0-based (docs/hdf5.md)
    GENOME_KIND = "vibration design"

    def __post_init__(self):
        self.names = [s.name for s in self.specs]
        self.maximize = [False] * len(self.specs)
        self.omegas = np.array(sorted({s.omega for s in self.specs}))
        self.outputs = np.array(sorted({s.output for s in self.specs}), dtype=np.int64)
        self._pick = [(int(np.searchsorted(self.omegas, s.omega)), int(np.searchsorted(self.outputs, s.output)))
                      for s in self.specs]
        self._rows = np.array([i for i, _ in self._pick])
        self._cols = np.array([j for _, j in self._pick])
        self._targets = np.array([s.truth for s in self.specs], dtype=float)
        self._worst = np.array([s.measure == "worst" for s in self.specs])
        self._round = [(c, s.round) for c, s in enumerate(self.specs) if s.round is not None]
        if self.method in ("linear", "verlet"):
            self._linear = LinearEvaluator(self.scene, self.omegas, self.outputs, self.drag,
                                           discrete=self.method == "verlet")

    # ---- what a search asks of a problem (granforce.search.problem.Problem) ------------------
    @property
    def n(self) -> int:
        return self.space.width

    @property
    def k(self) -> int:
        return len(self.specs)

    @property
    def constraints(self) -> DesignSpace:
        return self.space

    @property
    def settings(self):
        """What the run file records as its 'solver' attribute."""
        from types import SimpleNamespace

        return SimpleNamespace(method=self.method, amplitude=self.amplitude, drag=self.drag,
                               source=self.space.source + 1)

    def describe(self, genome) -> dict:
        return self.space.describe(genome)

    # ---- evaluation --------------------------------------------------------------------------
    def gains(self, genome: np.ndarray):
        """(gains (F, O, 4), converged) of one design."""
        n = self.scene.n
        tenths = np.ascontiguousarray(genome[:n], dtype=np.int64)
        drives = np.array([self.space.source, int(genome[n]), int(genome[n + 1])], dtype=np.int64)
        if self.method == "md":
            state = static_state(self.scene, tenths)
            g = md_gains(self.scene, state, tenths, Drives(*drives), self.omegas, self.outputs, self.amplitude,
                         self.drag)
            return g, state.converged
        g, status, _ = self._linear(tenths, drives)
        return g, status == st.CONVERGED

    def values(self, gains: np.ndarray) -> np.ndarray:
        """Every gate error at once (the same numbers as :func:`gate_error` spec by spec)."""
        g = gains[self._rows, self._cols]
        for c, decimals in self._round:
            g[c] = np.round(g[c], decimals)
        err = np.abs(self._targets - g)
        return np.where(self._worst, err.max(axis=1), err.mean(axis=1))

    def evaluator(self, genomes: np.ndarray):
        genomes = np.atleast_2d(genomes)
        obj = np.full((genomes.shape[0], self.k), np.nan)
        conv = np.zeros(genomes.shape[0], dtype=bool)
        for r, g in enumerate(genomes):
            gains, ok = self.gains(g)
            conv[r] = ok and np.isfinite(gains).all()
            if conv[r]:
                obj[r] = self.values(gains)
        return obj, conv

    def best_record(self, genome, ident: int, first: int, objectives) -> dict:
        """The run file's ``best`` group: the design, its gains and its static state."""
        d = self.describe(genome)
        gains, _ = self.gains(np.asarray(genome))
        return {"genome": design_label(d),
                "id": int(ident), "first_generation": int(first), "objectives": objectives,
                "stiffness": d["stiffness"], "inputs": d["inputs"], "gains": gains}

