"""``granforce enumerate`` on a friction scene: every allowed pattern relaxed along its own path
as the searches relax it (granforce.design.friction.enumeration), its best certified by being the
best of them all, kept chunk by chunk so that a killed run resumes.

The same plan as the frictionless enumeration's (granforce.pipeline.enumeration): decided and
refused before any file is made, ``solve`` then ``finish``.
"""
from __future__ import annotations

import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from granforce.design.friction import enumeration as ef
from granforce.design.exhaustive import genomes_of
from granforce.errors import UserError
from granforce.genome import genome_to_str
from granforce.io.enumerate_progress import EnumerationProgress
from granforce.pipeline.durations import human_duration

# relaxations timed for the estimate; the first of a process also compiles the kernels, so the
# estimate is the median of those after it
ESTIMATE_SAMPLE = 3


@dataclass(eq=False)
class FrictionEnumerationPlan:
    cfg: object
    config_text: str
    out: Optional[Path]
    problem: object                  # FrictionProblem or ComposedFrictionProblem
    indices: np.ndarray              # the allowed patterns, in order
    started: float
    store: Optional[EnumerationProgress] = None
    done: Optional[ef.FrictionRows] = None     # the rows of a resumed run and of the estimate
    stored: int = 0                            # of them, those already in the store
    notes: list = field(default_factory=list)

    solves = True

    def solve(self, progress: Callable[[int, int], None] | None = None, scheduler: Optional[str] = None):
        from granforce.pipeline.enumeration import EnumerationInterrupted

        refuse_scheduler(scheduler)
        kept = [self.stored]   # what an interruption leaves in the store

        def keep(start, rows):
            if self.out is not None:
                if self.store is None:
                    self.store = EnumerationProgress.start(self.out, self.config_text, ef.CHUNK)
                if self.stored < start:   # the estimate's rows, made before the store was opened
                    self.store.keep_arrays(0, self.stored, self.done.part(self.stored, start).arrays())
                self.store.keep_arrays(0, start, rows.arrays())
                self.stored = kept[0] = start + rows.reason.size

        try:
            return ef.value_all(self.problem, self.indices, self.done, keep, progress)
        except KeyboardInterrupt:
            raise EnumerationInterrupted(kept[0], self.indices.size, self.store) from None

    def finish(self, rows: ef.FrictionRows, plot: Optional[Path] = None):
        from granforce.io.enumerate_friction_h5 import write_friction_enumeration
        from granforce.pipeline.enumeration import EnumerationSummary
        from granforce.pipeline.evolve import pareto_2d, settings_json

        prob = self.problem
        solved = [c for c, s in enumerate(prob.specs) if s.solved]
        if not rows.valued.any():
            if self.store:
                self.store.remove()   # complete, and nothing in it to certify: a rerun starts afresh
            excluded = ", ".join(f"{n:,} {why}" for why, n in rows.excluded().items())
            raise UserError(f"no pattern of the {self.indices.size:,} has a value ({excluded}); check the solver "
                            "settings (solver.tol, solver.max_steps) and scene.load")
        certificates = [ef.certify(prob, self.indices, rows, c) for c in solved]
        genomes = genomes_of(self.indices, prob.n)
        front = None
        if prob.k == 2:
            fr = pareto_2d(prob.specs, genomes[rows.valued], rows.values[rows.valued], prob.n)
            front = [{"genome": genome_to_str(g),
                      "objectives": {nm: (int(v) if not s.solved else float(v))
                                     for nm, v, s in zip(fr["names"], o, prob.specs)}}
                     for g, o in zip(fr["genomes"], fr["objectives"])]
        if self.out is not None:
            write_friction_enumeration(self.out, self.indices, genomes, rows, prob.names, certificates, front,
                                       self.config_text, settings_json(prob.settings))
            if self.store:
                self.store.remove()
        if plot is not None:
            from granforce.plots.packing import values_histogram

            values_histogram(plot, [rows.values[:, c] for c in solved], [prob.names[c] for c in solved],
                             certificates, f"all {self.indices.size:,} patterns, each relaxed along its path")
        return EnumerationSummary(
            int(self.indices.size), int(self.indices.size), rows.seconds, int(rows.valued.sum()), None, None,
            certificates, ["max" if prob.maximize[c] else "min" for c in solved], list(prob.names), 1, front,
            excluded=rows.excluded())


def refuse_scheduler(scheduler: Optional[str]) -> None:
    if scheduler is not None:
        raise UserError(f"--scheduler {scheduler}: a friction scene's patterns are relaxed here, one after another "
                        "(the Dask executor runs the frictionless solves)")


def plan_friction_enumeration(cfg, config_text: str, source: str, out: Optional[Path], forces: Optional[Path],
                              resume: bool, overwrite: bool, max_minutes: float) -> FrictionEnumerationPlan:
    """Refuse what a friction scene's enumeration cannot do, and one that would take longer
    than ``max_minutes`` (timed on its first patterns, which are kept), before any file is made."""
    from granforce.config import problem_from_config

    started = time.perf_counter()
    if forces is not None:
        raise UserError(f"--forces {forces}: an enumeration table holds frictionless solves; a friction scene's "
                        "values come from each pattern's own relaxation")
    prob = problem_from_config(cfg, what="enumerate")
    if not any(s.solved for s in prob.specs):
        raise UserError(f"{source}: enumerate needs a force or slope objective in 'objectives'")
    indices = ef.allowed_patterns(prob)
    plan = FrictionEnumerationPlan(cfg, config_text, out, prob, indices, started)
    plan.store = EnumerationProgress.prepare(out, config_text, source, resume, overwrite)
    if plan.store is not None:
        kept = plan.store.solved_arrays(0)
        plan.done = None if kept is None else ef.FrictionRows.from_arrays(kept)
        plan.stored = 0 if kept is None else plan.done.reason.size
    _estimate(plan, source, max_minutes)
    total = 1 << prob.n
    plan.notes.append(f"{indices.size:,} of {total:,} patterns satisfy the constraints, each relaxed along its path"
                      if indices.size < total else f"{total:,} patterns, each relaxed along its path")
    if resume and plan.done is not None:
        plan.notes.append(f"resuming: {plan.done.reason.size / indices.size:.0%} of the relaxations were done before")
    return plan


def _estimate(plan: FrictionEnumerationPlan, source: str, max_minutes: float) -> None:
    """Time the next few patterns (kept as solved rows) and refuse the rest if too long."""
    start = 0 if plan.done is None else plan.done.reason.size
    left = plan.indices.size - start
    if left <= 0:
        return
    sample = plan.indices[start:start + min(ESTIMATE_SAMPLE, left)]
    parts, seconds = [], []
    for idx in sample:
        rows = ef.value_patterns(plan.problem, np.array([idx], np.int64))
        parts.append(rows)
        seconds.append(rows.seconds)
    per = statistics.median(seconds[1:]) if len(seconds) > 1 else seconds[0]
    est = per * (left - sample.size)
    if est > max_minutes * 60:
        raise UserError(f"{source}: 2^{plan.problem.n} patterns, each relaxed along its path, would take about "
                        f"{human_duration(est)} on one core ({per:.2g} s a pattern; limit --max-minutes "
                        f"{max_minutes:g})")
    plan.done = ef.FrictionRows.join(([plan.done] if plan.done is not None else []) + parts, plan.problem.k)
