"""The pattern gradient design of a press gate (docs/gates.md, "Gates on the paper's scene,
certified"): granforce.design.gradient's greedy flips, ranked by a first-order model of the
margin over the four input cases.

A gate's margin is the smallest on-case output less the largest off-case output. Each case's
output (the output disk's floor force, k_soft D^2) has its own adjoint at its own state
(granforce.dem.static.adjoint), so a flip's predicted margin is that of the linearised outputs,
min over the on-cases of (F_c + dF_c/dk . dk) less max over the off-cases: the min and max of
the linearisations, not a linearisation of the min and max, so a flip that lifts an off-case
above another is ranked as it would be. A case whose output disk has left the floor, or whose
Hessian is singular, adds its output unchanged (no first-order term).

An evaluation is one pattern solved in every case, or the adjoints of one solved pattern in
every case (the same unit as an AFPO evaluation and as the gradient design's), so the budgets
compare.
"""
from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from granforce.design.gradient import GreedyAdjoint, Step

IDLE_STEPS = 50     # steps in a row that solve nothing new end a run before its budget
# kicks in a row without a new best before the run starts again from a random pattern: a gate's
# margin has isolated peaks (the paper scene's best XOR is one of two patterns with a positive
# margin, its every neighbour below a common local optimum), which kicks from the best alone
# never leave (docs/gates.md: 0 of 5 seeds at 2,000 evaluations without restarts)
RESTART_KICKS = 10


@dataclass(frozen=True)
class MarginModel:
    values: np.ndarray   # (c,) each case's output, k_soft D^2
    dk: np.ndarray       # (c, n) its derivative in each particle's modulus
    on: np.ndarray       # (c,) bool: the truth table's 1s

    def predict(self, dks: np.ndarray) -> np.ndarray:
        """The predicted margin of each move, ``dks`` (m, n) its change of the moduli."""
        out = self.values[None, :] + dks @ self.dk.T
        return out[:, self.on].min(axis=1) - out[:, ~self.on].max(axis=1)


def margin_model(problem, genome: np.ndarray, states: dict) -> MarginModel | None:
    """The first-order model of ``problem``'s (one gate, granforce.design.problems.pattern_gate)
    margin at ``genome``'s solved states ({case: q})."""
    from granforce.dem.static.adjoint import sensitivity
    from granforce.design.gate_measures import truth_table

    spec = problem.specs[problem.primary]
    if spec.measure != "margin":
        return None
    force = SimpleNamespace(kind="force", wall="bottom", particles=[int(problem.output[0])])
    values, dk = [], []
    for case in problem.cases:
        scene = problem.scenes[case]
        k = scene.stiffness(genome[None, :])[0].astype(float)
        s = sensitivity(scene, k, states[case], force)
        f_in = float(scene.f_in)
        values.append(s.value * f_in)
        dk.append(np.zeros(problem.n) if s.reason else np.nan_to_num(s.dk) * f_in)
    return MarginModel(np.array(values), np.array(dk), np.asarray(truth_table(spec.truth, problem.cases)) == 1)


class GateGreedyAdjoint(GreedyAdjoint):
    """granforce.design.gradient.GreedyAdjoint on a press gate's patterns (module doc)."""

    def __init__(self, problem, rng: np.random.Generator, budget: int, **options):
        super().__init__(problem, rng, budget, **options)
        # moves() reads the moduli a flip gives off a case's scene; every case has the same
        self.spec = SimpleNamespace(case=problem.cases[0])
        self.fruitless = 0   # kicks in a row without a new best

    def _cases(self, genome: np.ndarray):
        prob = self.prob
        results = prob.case_results(genome[None, :])
        outs, ok = prob.outputs_of(results)
        row = np.where(ok[0], np.atleast_2d(prob.values_of(outs))[0], np.nan)
        states = {c: results[c].q[0].copy() for c in prob.cases} if ok[0] else None
        return row, bool(ok[0]), states

    def _solve(self, genome: np.ndarray, step: Step):
        row, ok, states = self._cases(genome)
        self.evaluations += 1
        step.solves += 1
        if not ok:
            self.not_converged += 1
            step.failures += 1
        self.archive.add(genome, row, ok, self.generation, self.evaluations)
        return row, states

    def step(self) -> Step:
        """GreedyAdjoint's step; after RESTART_KICKS kicks in a row without a new best, the next
        pattern is a random one (unsolved, its own adjoint), the archive and the best kept."""
        before = self.best_obj
        step = super().step()
        if self.best_obj is not before and (before is None or self.better(self.best_obj, before)):
            self.fruitless = 0
        elif step.kicked:
            self.fruitless += 1
            if self.fruitless >= RESTART_KICKS and self.left > 2:
                self.fruitless = 0
                self._restart(step)
        return step

    def _restart(self, step: Step) -> None:
        g = self._random()
        if self.archive.get(g) is not None:
            return
        obj, states = self._solve(g, step)
        if states is not None:
            self.current, self.current_obj, self.current_q = g, obj, states
            self.model = self._adjoint(g, states, step)

    def _solve_again(self, genome, step: Step):
        _, _, states = self._cases(genome)
        self.evaluations += 1
        step.solves += 1
        return self.archive.get(genome), states

    def _adjoint(self, genome: np.ndarray, states, step: Step):
        self.evaluations += 1
        self.adjoints += 1
        step.adjoints += 1
        return margin_model(self.prob, genome, states)


class MirrorGateGreedyAdjoint(GateGreedyAdjoint):
    """The same design over a mirror search's orbit genes (granforce.design.problems.mirror_gate):
    the states and adjoints are the whole pattern's, and an orbit's derivative is the sum of its
    disks' (both change together when its gene flips)."""

    def _adjoint(self, genome: np.ndarray, states, step: Step):
        self.evaluations += 1
        self.adjoints += 1
        step.adjoints += 1
        prob = self.prob
        m = margin_model(prob.inner, prob.expand(genome), states)
        return None if m is None else MarginModel(m.values, m.dk @ prob.incidence, m.on)


def gate_gradient_run(problem, budget: int, rng: np.random.Generator):
    """A gradient design of ``budget`` evaluations: (patterns, values, feasible, evaluation count at
    each pattern's solve), in the order solved; a mirror search's patterns are its orbit genes."""
    from granforce.design.problems.mirror_gate import MirrorPatternGate

    run = (MirrorGateGreedyAdjoint if isinstance(problem, MirrorPatternGate) else GateGreedyAdjoint)(problem, rng,
                                                                                                    budget)
    run.initial(None)
    idle = 0
    while not run.done and idle < IDLE_STEPS:
        before = run.evaluations
        run.step()
        # a small scene's every neighbour and kick can be solved already: nothing left to try
        idle = idle + 1 if run.evaluations == before else 0
    genomes, values, ok, _, evaluations = run.archive.arrays()
    return genomes, values, ok, evaluations
