"""The search problem of a composed scene with friction (granforce.search.problem.Problem; built
from a config by granforce.config.build.composed_friction_problem): `evolve` and
`random-search` of any scene that is not the paper's, relaxed by the composed frictional md
(granforce.dem.composed.friction).

Each pattern is relaxed as `simulate` relaxes it (granforce.pipeline.composed.friction): under a
free top along the config's load ramp (scene.load, scene.ramp_steps), in a fixed box once, from
rest at the scene's start. Its objectives are read off that relaxation:

* ``force`` (on the bottom wall): the geometric mean of the floor forces of its particles at the
  final state, in the units simulate reports them in (over F_i under a load, the law's units in a
  box: k_soft D, or k_soft D^2 under Hertz);
* ``slope`` (under a load sweep): d F_o,p / d F_i by least squares over the stages with F_i in
  its range, the mean over its particles (granforce.dem.friction.ramp.Ramp.slope's fit);
* ``count`` and ``flips``: the pattern's own.

A pattern whose relaxation did not converge (up to the last load a value reads) is excluded
(NOT_CONVERGED); one whose state was nudged off a saddle at a stage inside a slope's range,
after its first, is excluded as REARRANGED (a slope across a buckling is not the path's). Every
relaxation is deterministic (its nudges seeded), so a seed gives the same search every time.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from granforce.design.problems.plain import NOT_CONVERGED, REARRANGED, PlainProblem
from granforce.genome import genome_to_str


@dataclass
class ComposedFrictionProblem(PlainProblem):
    scene: object                # granforce.dem.composed.scene.ComposedScene
    friction: object             # granforce.dem.laws.friction.Friction
    loads: np.ndarray | None     # the ramp's loads under a free top; None in a fixed box
    ramp_steps: int
    tol: float
    max_steps: int
    specs: list                  # ObjectiveSpec (force on the bottom wall, slope, count, flips)
    constraints: object          # PatternConstraints
    n: int
    names: list = field(default_factory=list)
    maximize: list = field(default_factory=list)
    primary: int = 0
    flips: int | None = None     # the flips objective of a force-against-flips run (the switch's front)
    value_bounds: list = field(default_factory=list)
    table: None = None
    # the load cases' paths, [(name, loads, point loads per stage)] (granforce.config.composed.case_paths):
    # a force objective reads its ``case``'s relaxation; None: the scene's own ramp
    cases: list | None = None
    GENOME_KIND = "pattern"
    estimate_sample = 2          # a relaxation costs a while: the up-front estimate times a few

    def __post_init__(self):
        self.reasons = {}        # genome bytes -> why it has no value (NOT_CONVERGED, REARRANGED)
        self.names = [s.name for s in self.specs]
        self.maximize = [s.maximize for s in self.specs]
        solved = [c for c, s in enumerate(self.specs) if s.solved]
        self.primary = solved[0] if solved else 0
        flips = [c for c, s in enumerate(self.specs) if s.kind == "flips"]
        if len(self.specs) == 2 and len(flips) == 1 and len(solved) == 1 and self.specs[solved[0]].kind == "force":
            # as the frictionless patterns' (PatternProblem): a front of the force against the
            # flips from the start, which `switch` ranks by TOPSIS
            self.flips = flips[0]
        for s in self.specs:
            if self.cases is not None and s.kind == "slope":
                raise ValueError(f"objective {s.name}: a slope is measured along the scene's own ramp, and with "
                                 "load_cases each case ramps its own")
            if s.kind == "force" and s.wall != "bottom" or s.kind in ("contact", "power"):
                raise ValueError(f"objective {s.name}: a composed scene's patterns take force (on the bottom wall), "
                                 "slope, count and flips objectives")
            if s.kind == "slope" and self.loads is None:
                raise ValueError(f"objective {s.name}: a slope is taken along a load ramp; a fixed box has none")

    @property
    def k(self) -> int:
        return len(self.specs)

    @property
    def bi_objective(self) -> bool:
        return self.flips is not None

    @property
    def scenes(self) -> list:
        return [self.scene]

    @property
    def settings(self):
        """What the run file records as its 'solver' attribute."""
        fr = self.friction
        return SimpleNamespace(method="md", relaxer="composed frictional md", tol=self.tol, max_steps=self.max_steps,
                               ramp_steps=self.ramp_steps, mu=fr.mu, mu_wall=fr.mu_wall, tangential=fr.tangential,
                               kt_ratio=fr.kt_ratio, units=self.units)

    @property
    def units(self) -> str:
        from granforce.dem.composed.friction import units

        return units(self.scene)

    def loads_needed(self) -> np.ndarray | None:
        """The ramp a value reads: to the last load where a force objective reads the final state
        (as simulate reports it), else to the top of the slopes' ranges."""
        if self.loads is None:
            return None
        if any(s.kind == "force" for s in self.specs):
            return self.loads
        tops = [s.loads[1] for s in self.specs if s.kind == "slope"]
        if not tops:
            return self.loads[:0]
        return self.loads[self.loads <= max(tops) + 1e-12]

    def relax(self, genome: np.ndarray):
        """The pattern's relaxation (granforce.dem.composed.friction.relax), as simulate's."""
        from granforce.dem.composed import friction as cf

        return cf.relax(self.scene, self.scene.stiffness(np.asarray(genome)), self.friction, self.loads_needed(),
                        ramp_steps=self.ramp_steps, tol=self.tol, max_steps=self.max_steps)

    def relax_case(self, genome: np.ndarray, case: int):
        """The pattern's relaxation along load case ``case``'s path, as simulate's."""
        from granforce.dem.composed import friction as cf

        _, loads, points = self.cases[case]
        return cf.relax(self.scene, self.scene.stiffness(np.asarray(genome)), self.friction, loads,
                        ramp_steps=self.ramp_steps, tol=self.tol, max_steps=self.max_steps, points=points)

    def values(self, genome: np.ndarray, run=None, runs=None) -> tuple[np.ndarray, int]:
        """(every objective's value (k,), 0 where the relaxation gives them, else why not:
        NOT_CONVERGED or REARRANGED) of one pattern; ``run`` its relaxation where already made, and
        with load cases ``runs`` each case's."""
        from granforce.design.objectives import quantity_value

        g = np.asarray(genome, dtype=np.uint8)
        out = np.full(self.k, np.nan)
        if self.cases is not None:
            return self._case_values(g, runs)
        if any(s.solved for s in self.specs):
            run = self.relax(g) if run is None else run
            stages = run.stages
            loads = np.array([s.load for s in stages])
            for c, spec in enumerate(self.specs):
                if spec.kind == "force":
                    if not run.converged or (self.loads is not None and len(stages) < self.loads.size):
                        return np.full(self.k, np.nan), NOT_CONVERGED
                    out[c] = quantity_value(spec, g[None, :], stages[-1].floor[None, :])[0]
                elif spec.kind == "slope":
                    lo, hi = spec.loads
                    upto = self.loads <= hi + 1e-12
                    if len(stages) < int(upto.sum()) or not all(s.converged for s in stages[:int(upto.sum())]):
                        return np.full(self.k, np.nan), NOT_CONVERGED
                    inside = (loads >= lo - 1e-12) & (loads <= hi + 1e-12)
                    after_first = inside & (loads > lo + 1e-12)
                    if any(s.buckled for s, a in zip(stages, after_first) if a):
                        return np.full(self.k, np.nan), REARRANGED
                    out[c] = np.mean([self.slope(run, p, lo, hi) for p in spec.particles])
        for c, spec in enumerate(self.specs):
            if not spec.solved:
                out[c] = quantity_value(spec, g[None, :], None)[0]
        return out, 0

    def _case_values(self, g: np.ndarray, runs=None) -> tuple[np.ndarray, int]:
        """values() with load cases: each force objective off the final stage of its case's ramp,
        each case relaxed once (NOT_CONVERGED where a case it reads stops short)."""
        from granforce.design.objectives import quantity_value

        runs = list(runs) if runs is not None else [None] * len(self.cases)
        out = np.full(self.k, np.nan)
        for c, spec in enumerate(self.specs):
            if not spec.solved:
                out[c] = quantity_value(spec, g[None, :], None)[0]
                continue
            if runs[spec.case] is None:
                runs[spec.case] = self.relax_case(g, spec.case)
            run = runs[spec.case]
            if not run.converged or len(run.stages) < len(self.cases[spec.case][1]):
                return np.full(self.k, np.nan), NOT_CONVERGED
            out[c] = quantity_value(spec, g[None, :], run.stages[-1].floor[None, :])[0]
        return out, 0

    def slope(self, run, particle: int, lo: float, hi: float) -> float:
        """d F_o,p / d F_i by least squares over the stages with lo <= F_i <= hi (``particle``
        0-based along the bottom row), F_o,p the floor force in the law's units."""
        from granforce.dem.composed.friction import with_load

        keep = [s for s in run.stages if s.converged and lo - 1e-12 <= s.load <= hi + 1e-12]
        if len(keep) < 2:
            return float("nan")
        f_in = np.array([with_load(self.scene, s.load).f_in for s in keep], dtype=float)
        y = np.array([s.floor[particle] for s in keep]) * f_in
        return float(np.polyfit(f_in, y, 1)[0])

    def evaluator(self, genomes: np.ndarray):
        genomes = np.atleast_2d(genomes)
        obj = np.full((genomes.shape[0], self.k), np.nan)
        conv = np.zeros(genomes.shape[0], dtype=bool)
        for r, g in enumerate(genomes):
            values, why = self.values(g)
            conv[r] = why == 0
            if why:
                self.reasons[np.asarray(g, np.uint8).tobytes()] = why
                continue
            obj[r] = values
        return obj, conv

    def best_record(self, genome, ident: int, first: int, objectives) -> dict:
        return {"genome": genome_to_str(genome), "id": int(ident), "first_generation": int(first),
                "objectives": objectives}
