"""Drive an exhaustive enumeration from a config: refuse what it cannot certify, estimate it,
solve every pattern (keeping each solved chunk, so that an interrupted run resumes), certify
the optima and the exact front, write the file and summarise.

The Python API of ``granforce enumerate``: ``plan_enumeration`` decides (and refuses) before any
solve, ``EnumerationPlan.solve`` solves, ``EnumerationPlan.finish`` certifies and writes.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numba

from granforce.config import bound_specs, case_scenes, check_satisfiable, objective_specs, solver_settings
from granforce.dem.solve import SolverSettings
from granforce.design import exhaustive
from granforce.design.exhaustive import (Enumeration, certify_optimum, enumerate_cases, estimate_seconds,
                                         exact_front, pareto_front, solved_cases, solving_order, within_bounds)
from granforce.design.executor import make_executor
from granforce.errors import UserError
from granforce.genome import genome_to_str
from granforce.io.enumerate_h5 import read_table, table_summary, write_enumeration
from granforce.io.enumerate_progress import EnumerationProgress
from granforce.pipeline.durations import human_duration

# past this, the 2^n table would not fit in memory
MAX_PARTICLES = 30


class EnumerationInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped the solves after ``done`` of ``total``; ``kept`` holds the complete chunks
    (None: no chunk was kept)."""

    def __init__(self, done: int, total: int, kept: Optional[EnumerationProgress]):
        super().__init__()
        self.done, self.total, self.kept = done, total, kept


@dataclass
class EnumerationSummary:
    patterns: int                 # the patterns considered: those the constraints and bounds allow
    solved: int                   # solves of this run (0 where the table was read with --forces)
    seconds: float
    converged: int                # of a friction scene: valued (its relaxation converged, and did not rearrange)
    flagged: Optional[int]        # another equilibrium was seen (None on a friction scene: a state is its path's)
    multistable: Optional[int]
    certificates: list            # granforce.design.exhaustive.Certificate, one per solved objective
    senses: list                  # "max" or "min", one per certificate
    objective_names: list
    cases: int                    # load cases (the file holds the first one's table)
    front: Optional[list] = None  # the exact front of two objectives
    start: Optional[str] = None   # a flips front's start
    table: Optional[dict] = None  # a table read with --forces: the patterns, solves and seconds of its run
    excluded: Optional[dict] = None   # a friction scene's patterns without a value, by reason

    def to_json(self) -> dict:
        c0 = self.certificates[0]
        out = {
            "patterns": self.patterns, "solved": self.solved, "seconds": self.seconds,
            "converged": self.converged, "flagged": self.flagged, "multistable": self.multistable,
            "allowed": self.patterns,
            "optimum": {"value": c0.value, "genome": c0.genome, "mirror": c0.mirror},
            "optima": {c.name: {"value": c.value, "genome": c.genome, "mirror": c.mirror, "ties": c.ties,
                                "candidates": c.candidates, "md_max_difference": c.md_max_difference, "how": c.how,
                                "sense": sense}
                       for c, sense in zip(self.certificates, self.senses)},
        }
        if self.excluded is not None:
            out["excluded"] = self.excluded
        if self.table:
            out.update({f"table_{k}": v for k, v in self.table.items()})
        if self.front is not None:
            out["front"] = self.front
            if self.start is not None:
                out["from"] = self.start
        return out


@dataclass(eq=False)
class EnumerationPlan:
    """An enumeration decided before any solve: its objectives, scenes and settings, and (when it
    solves) the chunks a resumed run made before."""
    cfg: object
    config_text: str
    out: Optional[Path]
    forces: Optional[Path]        # an earlier enumerate file whose table is read instead of solving
    specs: list
    power_bounds: list            # (spec, lo, hi): a holding power is decided with its pattern's solve
    constraints: object
    scenes: list
    settings: SolverSettings
    started: float
    chunk: int = 0
    store: Optional[EnumerationProgress] = None   # made with the first solved chunk, unless resumed
    done: dict = field(default_factory=dict)      # {case: SolvedRows} of a resumed run
    total: int = 0                                # the solves of the whole enumeration
    already: int = 0                              # of them, made before a resume
    notes: list = field(default_factory=list)     # what the run is, before it starts

    @property
    def solves(self) -> bool:
        return self.forces is None

    @property
    def force_specs(self) -> list:
        return [s for s in self.specs if s.solved]

    def solve(self, progress: Callable[[int, int], None] | None = None,
              scheduler: Optional[str] = None) -> list[Enumeration]:
        """Every load case's table: solved, each chunk kept in the progress folder of ``out``
        (raises EnumerationInterrupted on Ctrl-C), or read from ``forces``."""
        if not self.solves:
            return [read_table(self.forces, self.cfg, self.constraints)]
        count = [self.already]

        def keep(case, start, rows):
            count[0] += rows.count
            if self.out is not None:
                if self.store is None:
                    self.store = EnumerationProgress.start(self.out, self.config_text, self.chunk)
                self.store.keep(case, start, rows)

        executor = make_executor("dask" if scheduler else self.cfg.executor.kind,
                                 scheduler or self.cfg.executor.address)
        try:
            return enumerate_cases(self.scenes, self.specs + [b[0] for b in self.power_bounds], self.settings,
                                   progress, chunk=self.chunk, executor=None if executor.kind == "local" else executor,
                                   constraints=self.constraints, done=self.done, keep=keep)
        except KeyboardInterrupt:
            raise EnumerationInterrupted(count[0], self.total, self.store) from None
        finally:
            executor.close()

    def finish(self, enums: list[Enumeration], plot: Optional[Path] = None) -> EnumerationSummary:
        """Certify the optima and the front of the solved (or read) tables, write ``out`` (and
        drop the kept chunks) and the histogram ``plot``."""
        from granforce.plots.packing import enumeration_histogram

        if self.power_bounds:
            enums = [within_bounds(e, [b for b in self.power_bounds if b[0].case == c]) for c, e in enumerate(enums)]
        enum = enums[0]
        force_specs = self.force_specs
        certificates = [certify_optimum(self.scenes[s.case], enums[s.case], s, self.settings) for s in force_specs]
        front, start = self._front(enums)
        if self.out is not None:
            write_enumeration(self.out, enum, certificates, front, self.cfg, self.config_text, start)
            if self.store:
                self.store.remove()
        if plot is not None:
            enumeration_histogram(plot, enum, force_specs, certificates)
        # a table read with --forces holds every pattern of the run that made it, and that run's
        # solves and time: the summary is of the patterns this run considered
        table = None if self.solves else table_summary(self.forces)
        considered = enum.allowed
        return EnumerationSummary(
            int(considered.sum()), 0 if table else sum(e.solved for e in enums),
            time.perf_counter() - self.started if table else sum(e.seconds for e in enums),
            int((enum.converged & considered).sum()), int((enum.flagged & considered).sum()),
            int((enum.multistable & considered).sum()), certificates,
            ["max" if s.maximize else "min" for s in force_specs], [s.name for s in self.specs], len(enums),
            front, start, table)

    def _front(self, enums) -> tuple[Optional[list], Optional[str]]:
        """The exact front of two objectives, and a flips front's start."""
        specs, force_specs = self.specs, self.force_specs
        flip_specs = [s for s in specs if s.kind == "flips"]
        if len(specs) == 2 and flip_specs and specs[0].kind == "force" and len(force_specs) == 1:
            flips, force = flip_specs[0], force_specs[0]
            front = exact_front(self.scenes[0], enums[0], force, flips.start, self.settings)
            for p in front:
                p["objectives"] = {flips.name: p["flips"], force.name: p["value"]}
            return front, genome_to_str(flips.start)
        if len(specs) == 2:
            return pareto_front(self.scenes, enums, specs, self.settings), None
        return None, None


def plan_enumeration(cfg, config_text: str, source: str, out: Optional[Path] = None, forces: Optional[Path] = None,
                     resume: bool = False, overwrite: bool = False, threads: Optional[int] = None,
                     max_minutes: float = 30.0) -> EnumerationPlan:
    """Refuse an enumeration that cannot be certified or would take longer than ``max_minutes``,
    before any file is made; ``resume``: continue the chunks kept beside ``out``. A friction
    scene's is granforce.pipeline.friction.enumeration's."""
    if cfg.scene.friction is not None:
        from granforce.pipeline.friction.enumeration import plan_friction_enumeration

        return plan_friction_enumeration(cfg, config_text, source, out, forces, resume, overwrite, max_minutes)
    started = time.perf_counter()
    specs = objective_specs(cfg)
    if not any(s.solved for s in specs):
        raise UserError(f"{source}: enumerate needs a force or contact objective in 'objectives'")
    # a holding power is the pattern's own number, decided with its solve; a bound on a force
    # would need its own certification
    power_bounds = [b for b in bound_specs(cfg) if b[0].solved]
    if any(b[0].kind != "power" for b in power_bounds):
        raise UserError(f"{source}: key 'constraints.bounds': enumerate takes bounds on counts, flips and power only "
                        "(a bound on a solved force would need its own certification)")
    constraints = check_satisfiable(cfg, source)
    scenes = case_scenes(cfg, composed=True)
    scene = scenes[0]
    settings = solver_settings(cfg, threads)
    if scene.n > MAX_PARTICLES:
        raise UserError(f"{source}: 2^{scene.n} patterns cannot be enumerated here (the limit is 2^{MAX_PARTICLES}; "
                        f"the forces alone would need {(2 ** scene.n) * scene.n_bottom * 8 / 1e9:,.0f} GB)")
    plan = EnumerationPlan(cfg, config_text, out, forces, specs, power_bounds, constraints, scenes, settings, started)
    if plan.solves:
        _plan_solves(plan, source, resume, overwrite, max_minutes)
    return plan


def _plan_solves(plan: EnumerationPlan, source: str, resume: bool, overwrite: bool, max_minutes: float) -> None:
    scenes, scene = plan.scenes, plan.scenes[0]
    plan.store = EnumerationProgress.prepare(plan.out, plan.config_text, source, resume, overwrite)
    # read here, not bound at import: the chunk size and the mirror test are the module's to change
    plan.chunk = plan.store.chunk if plan.store else exhaustive.CHUNK
    solved = solved_cases(scenes)
    plan.done = {c: plan.store.solved(c) for c in solved} if plan.store else {}
    plan.total = sum(solving_order(scenes[c], plan.constraints)[0].size for c in solved)
    plan.already = sum(d.count for d in plan.done.values() if d is not None)
    left = 1.0 - plan.already / max(1, plan.total)
    cores = plan.settings.threads or numba.config.NUMBA_NUM_THREADS
    # estimate_seconds times one of every mirror pair; an asymmetric scene solves both
    per_pair = 1 if exhaustive.mirror_symmetric(scene) else 2
    try:
        est = estimate_seconds(scene, plan.settings, cores) * len(solved) * per_pair
    except NotImplementedError as exc:
        raise UserError(f"{source}: {exc}") from None
    allowed = plan.constraints.count()
    if allowed < 1 << scene.n:
        est *= allowed / (1 << scene.n)
    est *= left
    if est > max_minutes * 60:
        raise UserError(f"{source}: 2^{scene.n} patterns would take about {human_duration(est)} on {cores} cores "
                        f"(limit --max-minutes {max_minutes:g})")
    plan.notes.append(f"{allowed:,} of {1 << scene.n:,} patterns satisfy the constraints, {len(scenes)} load case(s)"
                      if allowed < 1 << scene.n else f"{allowed:,} patterns, {len(scenes)} load case(s)")
    if plan.store:
        plan.notes.append(f"resuming: {1 - left:.0%} of the solves were done before")
