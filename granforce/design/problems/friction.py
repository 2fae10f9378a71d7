"""The search problem of a friction scene (granforce.search.problem.Problem; built from a config
by granforce.config.build.friction_problem), for objectives measured along the experiment's ramp.

Each pattern is run through the config's ramp (granforce.dem.friction.ramp, by ``scene.ramp_solver``) on every
draw of its ensemble (one scene without ``scene.ensemble``). Where the ramps are quasi-static,
the search's best is valued again by md's ramps, the reference, and both are reported. A
``slope`` objective is d F_o,p / d F_i over its ``loads`` by least squares, the mean over its
particles; over the draws its mean or its worst.
The search excludes a pattern where a draw's ramp did not converge up to the slope's range
(NOT_CONVERGED) or rearranged inside it (REARRANGED: a slope across a rearrangement is not the
experiment's); ``reason_codes`` tells the two apart for the run file and the summaries. Counts
and flips are the pattern's, as everywhere.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from granforce.design.problems.plain import NOT_CONVERGED, REARRANGED, PlainProblem
from granforce.genome import genome_to_str


@dataclass
class FrictionProblem(PlainProblem):
    scenes: list                 # the ensemble's draws (one scene without scene.ensemble)
    friction: object
    loads: np.ndarray            # the ramp's top-wall loads
    ramp_steps: int
    tol: float
    max_steps: int
    specs: list                  # ObjectiveSpec (slope, count, flips)
    constraints: object          # PatternConstraints
    n: int
    names: list = field(default_factory=list)
    maximize: list = field(default_factory=list)
    primary: int = 0
    flips: int | None = None     # the flips objective of a force-against-flips run (the switch's front)
    value_bounds: list = field(default_factory=list)
    table: None = None
    ramp_solver: str = "md"      # scene.ramp_solver: the search's ramps; the best is checked by md's
    # the load cases' paths [(name, loads, point loads per step)] (granforce.config.build.
    # friction_case_paths): a force objective reads its ``case``'s ramp; None: the scene's own ramp
    cases: list | None = None
    GENOME_KIND = "pattern"
    # a ramp costs about a second under load: the up-front estimate times a few, not 64
    estimate_sample = 2

    def __post_init__(self):
        self.reasons = {}        # genome bytes -> why it has no value (NOT_CONVERGED, REARRANGED)
        self.names = [s.name for s in self.specs]
        self.maximize = [s.maximize for s in self.specs]
        solved = [c for c, s in enumerate(self.specs) if s.solved]
        self.primary = solved[0] if solved else 0
        # a force reads the ramp's last state; a slope only the ramp up to its range's top
        forces = any(s.kind == "force" for s in self.specs)
        slopes = [s.loads[1] for s in self.specs if s.kind == "slope"]
        self.top = float(self.loads[-1]) if forces else (max(slopes) if slopes else 0.0)
        flips = [c for c, s in enumerate(self.specs) if s.kind == "flips"]
        if len(self.specs) == 2 and len(flips) == 1 and len(solved) == 1 and self.specs[solved[0]].kind == "force":
            self.flips = flips[0]   # a front of the force against the flips, as the frictionless patterns'

    @property
    def bi_objective(self) -> bool:
        return self.flips is not None

    @property
    def k(self) -> int:
        return len(self.specs)

    @property
    def scene(self):
        return self.scenes[0]

    @property
    def settings(self):
        """What the run file records as its 'solver' attribute."""
        fr = self.friction
        return SimpleNamespace(method="md", ramp_solver=self.ramp_solver, tol=self.tol, max_steps=self.max_steps,
                               ramp_steps=self.ramp_steps,
                               mu=fr.mu, mu_wall=fr.mu_wall, tangential=fr.tangential, kt_ratio=fr.kt_ratio,
                               ensemble=len(self.scenes))

    def _loads_needed(self) -> np.ndarray:
        # the ramp stops after the last load a slope reads: nothing after it enters a value
        return self.loads[self.loads <= self.top + 1e-12]

    def slopes(self, genome: np.ndarray, solver: str | None = None) -> tuple[np.ndarray, int]:
        """(values of every solved objective on every draw (draws, k), 0 where every ramp is
        usable, else why not: NOT_CONVERGED or REARRANGED), by the ramps of ``solver`` (the
        problem's ramp_solver where None)."""
        out, why, _ = self.ramp_values(genome, solver)
        return out, why

    def ramp_values(self, genome: np.ndarray, solver: str | None = None) -> tuple[np.ndarray, int, list]:
        """slopes() and the ramps it read, one a draw (up to the one that ended it). A slope is
        d F_o,p / d F_i over its loads; a force (on the bottom wall) is read off the ramp's last
        state, as a composed scene's is off its relaxation's."""
        from granforce.dem.friction.ramp import frictional_ramp
        from granforce.design.objectives import quantity_value

        if self.cases is not None:
            return self._case_values(genome, solver)
        text = genome_to_str(genome)
        loads = self._loads_needed()
        out = np.full((len(self.scenes), self.k), np.nan)
        ramps = []
        for d, scene in enumerate(self.scenes):
            ramp = frictional_ramp(scene, text, self.friction, loads, self.ramp_steps, self.tol, self.max_steps,
                                   solver=solver or self.ramp_solver)
            ramps.append(ramp)
            for c, spec in enumerate(self.specs):
                if spec.kind == "force":
                    if not ramp.converged.all():
                        return out, NOT_CONVERGED, ramps
                    out[d, c] = quantity_value(spec, np.asarray(genome, np.uint8)[None, :], ramp.forces[-1:])[0]
                    continue
                if spec.kind != "slope":
                    continue
                lo, hi = spec.loads
                inside = (loads >= lo - 1e-12) & (loads <= hi + 1e-12)
                if not ramp.converged[loads <= hi + 1e-12].all():
                    return out, NOT_CONVERGED, ramps
                if ramp.rearranged[inside].any():
                    return out, REARRANGED, ramps
                out[d, c] = np.mean([ramp.slope(p, lo, hi) for p in spec.particles])
        return out, 0, ramps

    def _case_values(self, genome: np.ndarray, solver: str | None) -> tuple[np.ndarray, int, list]:
        """ramp_values with load cases (no slopes, no ensemble: the config refuses both): each
        force off the last state of its case's ramp, as simulate reads it, each case ramped
        once; NOT_CONVERGED where a case an objective reads did not converge."""
        from granforce.dem.friction.ramp import frictional_ramp
        from granforce.design.objectives import quantity_value

        text = genome_to_str(genome)
        out = np.full((1, self.k), np.nan)
        ramps = [None] * len(self.cases)
        for c, spec in enumerate(self.specs):
            if spec.kind != "force":
                continue
            if ramps[spec.case] is None:
                _, loads, points = self.cases[spec.case]
                ramps[spec.case] = frictional_ramp(self.scene, text, self.friction, loads, self.ramp_steps, self.tol,
                                                   self.max_steps, solver=solver or self.ramp_solver, points=points)
            ramp = ramps[spec.case]
            if not ramp.converged.all():
                return out, NOT_CONVERGED, [r for r in ramps if r is not None]
            out[0, c] = quantity_value(spec, np.asarray(genome, np.uint8)[None, :], ramp.forces[-1:])[0]
        return out, 0, [r for r in ramps if r is not None]

    def evaluator(self, genomes: np.ndarray, solver: str | None = None):
        from granforce.design.objectives import quantity_value

        genomes = np.atleast_2d(genomes)
        obj = np.full((genomes.shape[0], self.k), np.nan)
        conv = np.zeros(genomes.shape[0], dtype=bool)
        for r, g in enumerate(genomes):
            per_draw, why = self.slopes(g, solver) if any(s.solved for s in self.specs) else (None, 0)
            conv[r] = why == 0
            if why:
                if solver is None:   # the search's own ramps, not md's check of its best
                    self.reasons[g.tobytes()] = why
                continue
            obj[r] = self.row(g, per_draw)
        return obj, conv

    def row(self, genome: np.ndarray, per_draw: np.ndarray | None) -> np.ndarray:
        """Every objective of a pattern from its solved objectives' values on each draw
        (slopes' (draws, k)): over the draws by each one's ``over``, counts and flips its own."""
        from granforce.design.objectives import quantity_value

        out = np.full(self.k, np.nan)
        for c, spec in enumerate(self.specs):
            if spec.solved:
                v = per_draw[:, c]
                worst = v.min() if spec.maximize else v.max()
                out[c] = worst if spec.over == "worst" else v.mean()
            else:
                out[c] = quantity_value(spec, np.asarray(genome)[None, :], None, None)[0]
        return out

    def md_check(self, genome) -> dict | None:
        """The best of a search whose ramps were quasi-static, valued again by md's ramps (the
        reference, docs/solver.md "Friction"): {name: value} with None where md's ramp was not
        usable (did not converge, or rearranged inside a slope's range); None for an md search."""
        if self.ramp_solver == "md":
            return None
        values, ok = self.evaluator(np.asarray(genome)[None, :], solver="md")
        return {name: (float(values[0, c]) if ok[0] else None) for c, name in enumerate(self.names)}

    def best_record(self, genome, ident: int, first: int, objectives) -> dict:
        return {"genome": genome_to_str(genome), "id": int(ident), "first_generation": int(first),
                "objectives": objectives}

