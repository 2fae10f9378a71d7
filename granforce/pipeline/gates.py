"""Static gates from a config (docs/gates.md): ``simulate`` of one design over its input cases,
and ``evolve`` of one objective (or all of them, by AFPO) over the config's genes, by AFPO or the
gradient design, one run file a seed (granforce.io.gates_h5)."""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from granforce.errors import UserError

ALGORITHMS = ("afpo", "gradient")


def parse_values(text: str, n: int, what: str) -> np.ndarray:
    """'v1 v2 ... vn' (spaces or commas) as n finite numbers."""
    parts = text.replace(",", " ").split()
    try:
        values = np.array([float(p) for p in parts])
    except ValueError:
        raise UserError(f"{what} {text!r}: expected {n} numbers") from None
    if values.size != n:
        raise UserError(f"{what}: expected {n} numbers (one per particle), got {values.size}")
    if not np.all(np.isfinite(values)):
        raise UserError(f"{what} {text!r}: expected {n} finite numbers")
    return values


def design_genes(problem, stiffness: Optional[str], expansion: Optional[str]) -> np.ndarray:
    """The gene row of a design given per particle: each value within its gene's bounds, and a
    fixed value as the config fixes it (a value that is not a gene may be left out)."""
    space = problem.space
    n = space.n
    given = {}
    for what, text, lo, hi in (("--stiffness", stiffness, space.k_lo, space.k_hi),
                               ("--expansion", expansion, space.e_lo, space.e_hi)):
        if text is None:
            if np.any(hi > lo):
                raise UserError(f"{what}: the config's design has {what[2:]} genes; give {n} values")
            given[what] = lo.copy()
            continue
        values = parse_values(text, n, what)
        out = np.flatnonzero((values < lo - 1e-12) | (values > hi + 1e-12))
        if out.size:
            i = int(out[0])
            bound = f"fixed at {lo[i]:g}" if lo[i] == hi[i] else f"within [{lo[i]:g}, {hi[i]:g}]"
            raise UserError(f"{what}: particle {i + 1}'s {values[i]:g} must be {bound} (the config's design)")
        given[what] = values
    return space.encode(given["--stiffness"], given["--expansion"])


@dataclass(frozen=True)
class GateSimulation:
    problem: object
    genes: np.ndarray
    outcomes: list

    def values(self) -> dict:
        outputs = np.array([c.output for c in self.outcomes])
        feasible = all(c.state.converged for c in self.outcomes)
        values = self.problem.values_of(outputs)
        return {s.name: (float(v) if feasible else None) for s, v in zip(self.problem.specs, values)}

    def to_json(self) -> dict:
        k, e = self.problem.space.decode(self.genes)
        return {"scene": scene_label(self.problem.scene), "units": "k_soft D",
                "stiffness": k.tolist(), "expansion": e.tolist(), "objectives": self.values(),
                "perfect": perfect_gate(self.problem, self.outcomes),
                "cases": {c.case: {"output": c.output, "converged": c.state.converged, "status": c.state.reason,
                                   "residual": c.state.residual, "rattlers": int(c.state.rattlers.sum()),
                                   "zero_modes": c.state.zero_modes, "overlap_max": c.state.overlap_max}
                          for c in self.outcomes}}


def scene_label(scene) -> str:
    top = "a fixed top wall" if scene.height is not None else "a loaded top wall"
    return (f"{scene.n} disks, {scene.laws.normal} contacts ({scene.laws.pair_rule}), "
            f"{'side walls' if scene.boundary.x == 'walls' else 'a periodic x'}, {top}")


def perfect_gate(problem, outcomes) -> list:
    """The gates (names) for which every off-case output is zero within the solve's resolution
    (at most its force tolerance, TOL x the force scale: an output of 1e-15 is a contact
    touching at round-off) and every on-case output is not: Welch's ratio then measures only
    round-off or its floor."""
    from granforce.dem.composed.static import TOL
    from granforce.design.gate_measures import truth_table

    out = np.abs([c.output for c in outcomes])
    zero = np.array([TOL * c.state.force_scale for c in outcomes])
    perfect = []
    for spec in problem.specs:
        on = truth_table(spec.truth, problem.cases) == 1
        if np.all(out[~on] <= zero[~on]) and np.all(out[on] > zero[on]):
            perfect.append(spec.name)
    return perfect


def simulate_gate(cfg, stiffness: Optional[str], expansion: Optional[str]) -> GateSimulation:
    from granforce.config.composed import static_gate_problem

    problem = static_gate_problem(cfg)
    genes = design_genes(problem, stiffness, expansion)
    return GateSimulation(problem, genes, problem.outcomes(genes))


# ---- searches ------------------------------------------------------------------------------

def check_search(cfg, algorithm: str, objective: Optional[str], source) -> None:
    if algorithm not in ALGORITHMS:
        raise UserError(f"--algorithm {algorithm!r}: expected one of {', '.join(ALGORITHMS)}")
    pressed_patterns = cfg.inputs is not None and cfg.inputs.encoding == "press"
    if not cfg.design.continuous and not pressed_patterns:
        raise UserError(f"{source}: a static gate search runs on continuous genes; give the design section "
                        "stiffness or expansion bounds (docs/gates.md)")
    gates = [o.name for o in cfg.objectives]
    if algorithm == "gradient" and objective is None and len(gates) > 1:
        raise UserError(f"--algorithm gradient designs one objective; pick one with --objective (the config has "
                        f"{', '.join(gates)})")


def budget(cfg, evaluations: Optional[int], algorithm: str) -> int:
    if evaluations is not None:
        return int(evaluations)
    if algorithm == "gradient" and cfg.gradient.evaluations is not None:
        return int(cfg.gradient.evaluations)
    return int(cfg.afpo.population * cfg.afpo.generations)


def _afpo_run(problem, cfg, n_budget: int, rng, progress):
    """AFPO (granforce.search.afpo) with the genes' mutation, stopped before the generation that
    would pass the budget. Returns (genes, values, feasible) in evaluation order."""
    from granforce.search.afpo import run_to_budget

    P = int(cfg.afpo.population)
    if n_budget < P:
        raise UserError(f"--evaluations {n_budget}: AFPO's first generation alone is afpo.population = {P} "
                        "designs; give more, or a smaller population")
    algo = problem.afpo(P, rng, float(cfg.afpo.mutation_rate))
    algo.initial()
    binary = np.dtype(algo.cache.dtype) == np.uint8
    run_to_budget(algo, n_budget, 1 << problem.n if binary and problem.n < 62 else None, progress)
    genes, values, feasible, _, _ = algo.cache.arrays()
    return genes, values, feasible


def _gradient_run(problem, n_budget: int, rng, progress, objective_column: int):
    from granforce.design.continuous.gene_gradient import gradient_design

    trace = gradient_design(problem, n_budget, rng, objective_column,
                            progress=(lambda t: progress(t.evaluations, n_budget)) if progress else None)
    values = np.full((trace.evaluations, problem.k), np.nan)
    values[:, objective_column] = trace.values
    return np.array(trace.genes), values, np.array(trace.feasible, bool)


def run_seed(cfg, config_text: str, seed: int, algorithm: str, objective: Optional[str], evaluations: Optional[int],
             out: Optional[Path] = None, progress: Optional[Callable[[int, int], None]] = None) -> dict:
    """One seed's search (``algorithm`` afpo, gradient, or random: ``evaluations`` designs drawn
    uniformly within the bounds); its run file (when ``out``) and its summary."""
    from granforce.config.composed import static_gate_problem

    problem = static_gate_problem(cfg, objective)
    # the best is valued on every gate objective of the config (the search may have had one)
    every = problem if objective is None else static_gate_problem(cfg)
    n_budget = budget(cfg, evaluations, algorithm)
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    counts = None
    if algorithm == "afpo":
        genes, values, feasible = _afpo_run(problem, cfg, n_budget, rng, progress)
    elif algorithm == "random":
        genes = problem.space.sample(rng, n_budget)
        values, feasible = problem.evaluator(genes, progress=progress)
    else:
        from granforce.design.problems.pattern_gate import PatternGateProblem

        if isinstance(problem, PatternGateProblem):
            from granforce.design.gate_gradient import gate_gradient_run

            genes, values, feasible, counts = gate_gradient_run(problem, n_budget, rng)
        else:
            genes, values, feasible = _gradient_run(problem, n_budget, rng, progress, 0)
    # the evaluation count at each design's solve (the pattern gradient design also counts its adjoints)
    counts = np.arange(1, len(genes) + 1) if counts is None else np.asarray(counts)
    seconds = time.perf_counter() - start
    primary = np.where(feasible, values[:, 0], -np.inf)
    if not np.isfinite(primary).any():
        raise UserError(f"seed {seed}: none of the {len(genes)} designs solved to a stable state in every input case")
    at = int(np.argmax(primary))
    best_genes = genes[at]
    outcomes = every.outcomes(best_genes)
    k, e = every.space.decode(best_genes)
    sim = GateSimulation(every, best_genes, outcomes)
    best = {"genes": best_genes.tolist(), "stiffness": k.tolist(), "expansion": e.tolist(),
            "objectives": sim.values(), "outputs": {c.case: c.output for c in outcomes},
            "perfect": perfect_gate(every, outcomes)}
    # the first evaluation that reached the final best: the budget it took
    reached = int(counts[np.flatnonzero(primary >= primary[at])[0]])
    running = np.maximum.accumulate(primary)
    steps = np.flatnonzero(np.diff(np.concatenate([[-np.inf], running])) > 0)
    summary = {"seed": int(seed), "algorithm": algorithm, "objective": problem.names[0] if problem.k == 1 else None,
               "evaluations": int(counts[-1]), "evaluations_to_best": reached, "seconds": round(seconds, 2),
               "best": best, "improvements": [[int(counts[i]), float(running[i])] for i in steps],
               "out": None if out is None else str(out)}
    if out is not None:
        from granforce.io.gates_h5 import write_gate_run

        names = [f"k{i + 1}" for i in problem.space.stiffness_genes] + [f"e{i + 1}" for i in problem.space.expansion_genes]
        write_gate_run(out, config_text, seed, algorithm, summary["objective"] or "all", problem.names,
                       problem.space.lower, problem.space.upper, names, genes, values, feasible,
                       {**best, "evaluation": reached, "outputs": [c.output for c in outcomes],
                        "cases": [c.case for c in outcomes]})
    return summary


# ---- a composed scene's soft/stiff patterns ---------------------------------------------------

def simulate_patterns(cfg, rows: np.ndarray) -> dict:
    """The floor forces of soft/stiff patterns on a composed scene (docs/scenes.md): over F_i
    where the scene has a load, else in the law's units (k_soft D, or k_soft D^2 under Hertz); in
    every load case (each over its own F_i), or at every load of a scene.load sweep (one pattern,
    each load from the state before: granforce.pipeline.composed.cases)."""
    from granforce.pipeline.composed.cases import simulate_cases, simulate_composed_sweep

    if cfg.scene.friction is not None:
        from granforce.pipeline.composed.friction import simulate_composed_friction

        return with_newtons(cfg, simulate_composed_friction(cfg, rows))
    if len(cfg.scene.loads()) > 1:
        if len(rows) != 1:
            raise UserError("a load sweep (scene.load with start/stop/count) takes a single --genome")
        return simulate_composed_sweep(cfg, rows[0])
    return with_newtons(cfg, simulate_cases(cfg, rows))


def with_newtons(cfg, payload: dict) -> dict:
    """Where the config sets scene.units on a box (granforce.config.build.refuse_composed_units),
    every ``forces`` of the payload, in the law's units, gets a ``forces_N`` beside it."""
    s = cfg.scene
    if "units" not in s.model_fields_set or s.boundary.top != "fixed":
        return payload

    def newtons(value):
        if isinstance(value, list):
            return [newtons(v) for v in value]
        return None if value is None else float(s.units.law_force_N(value, s.contact))

    def walk(node):
        if isinstance(node, dict):
            for key in list(node):
                walk(node[key])
            if "forces" in node and "forces_N" not in node:
                node["forces_N"] = newtons(node["forces"])
        elif isinstance(node, list):
            for item in node:
                walk(item)

    walk(payload)
    payload["units_N"] = {"k_soft_MPa": s.units.k_soft_MPa, "diameter_mm": s.units.diameter_mm,
                          "k_soft_N_per_m": s.units.k_soft_N_per_m}
    return payload
