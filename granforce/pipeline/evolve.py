"""Drive an AFPO run or a random search from a config: solve through the simulate kernel,
write the run file generation by generation, and summarise the result.

The Python API of ``granforce evolve`` / ``granforce random-search`` (see docs/afpo.md).
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Optional

import numpy as np

from granforce.design.problems.plain import REARRANGED, reason_codes
from granforce.errors import UserError
from granforce.search.afpo import Afpo, GenomeCache, InitialNotConverged, Population, best_index
from granforce.search.pareto import front_2d, hypervolume_2d, non_dominated
from granforce.genome import genome_to_str

if TYPE_CHECKING:
    from granforce.design.problems.patterns import PatternProblem
    from granforce.search.problem import Problem

# Hypervolume reference point of the flips fronts: one flip more than the genome length, force 0
# (issue 5: 24 flips for the paper's 23 particles).
HV_REF_FORCE = 0.0


@dataclass(frozen=True)
class Progress:
    seed: int
    generation: int     # the generation just finished (0 = the initial population)
    generations: int    # total generations of the run
    best: float         # best value of the primary objective in the population
    mean: float         # population mean of the primary objective
    evaluations: int    # cumulative solves
    seconds: float      # wall time of this call so far
    solves_now: int     # solves done in this call (for solves per second)


@dataclass(frozen=True)
class FrontPoint:
    genome: str
    flips: int
    value: float

    def to_json(self) -> dict:
        return {"genome": self.genome, "flips": self.flips, "value": self.value}


@dataclass
class EvolveSummary:
    path: Optional[Path]
    seed: int
    population: int
    generations: int
    objective_names: list
    best: dict                          # {"genome": str, "objectives": {name: value}}
    first_generation_of_best: int
    evaluations: int
    cache_hits: int
    not_converged: int
    excluded: int
    rearranged: Optional[int] = None        # a friction scene's patterns excluded for a rearrangement in a slope's range
    resumed_from_generation: Optional[int] = None
    evaluations_after_resume: Optional[int] = None
    start: Optional[str] = None
    force_objective: Optional[str] = None
    flips_objective: Optional[str] = None
    front_archive: Optional[list] = None
    front_final: Optional[list] = None
    hypervolume_archive: Optional[float] = None
    hypervolume_final: Optional[float] = None
    pareto: Optional[dict] = None           # two objectives without a flips one: the fronts
    reference: Optional[list] = None        # their hypervolume reference point
    seconds: float = 0.0
    evaluations_to_best: Optional[int] = None   # the evaluations made when the final best was first held
    extra: Optional[dict] = None                # what another algorithm adds (granforce.pipeline.gradient_run)

    def _entry(self, p: FrontPoint) -> dict:
        return dict(p.to_json(), objectives={self.flips_objective: p.flips, self.force_objective: p.value})

    def to_json(self) -> dict:
        out = {
            "seed": self.seed,
            "file": None if self.path is None else str(self.path),
            "population": self.population,
            "generations": self.generations,
            "best": self.best,
            "first_generation_of_best": self.first_generation_of_best,
            "evaluations": self.evaluations,
            "evaluations_to_best": self.evaluations_to_best,
            "cache_hits": self.cache_hits,
            "not_converged": self.not_converged,
            "excluded": self.excluded,
        }
        if self.rearranged is not None:
            out["rearranged"] = self.rearranged
        if self.resumed_from_generation is not None:
            out["resumed_from_generation"] = self.resumed_from_generation
            out["evaluations_after_resume"] = self.evaluations_after_resume
        if self.start is not None:
            out["from"] = self.start
            out["front"] = [self._entry(p) for p in self.front_archive]
            out["front_final"] = [self._entry(p) for p in self.front_final]
            out["hypervolume"] = self.hypervolume_archive
            out["hypervolume_final"] = self.hypervolume_final
        elif self.pareto is not None:
            out["front"] = self.pareto["pareto_archive"]
            out["front_final"] = self.pareto["pareto_final"]
            out["hypervolume"] = self.hypervolume_archive
            out["hypervolume_final"] = self.hypervolume_final
            out["hypervolume_reference"] = self.reference
        out.update(self.extra or {})
        out["seconds"] = self.seconds
        return out


@dataclass
class RandomSearchSummary:
    path: Optional[Path]
    seed: int
    n: int
    objective_names: list
    best: dict
    mean: dict
    std: dict
    evaluations: int
    cache_hits: int
    not_converged: int
    seconds: float = 0.0
    values: np.ndarray = field(default=None, repr=False)   # (n, k), NaN where not converged
    rearranged: Optional[int] = None   # as EvolveSummary's

    def to_json(self) -> dict:
        out = {"seed": self.seed, "file": None if self.path is None else str(self.path), "n": self.n,
               "best": self.best, "mean": self.mean, "std": self.std, "evaluations": self.evaluations,
               "cache_hits": self.cache_hits, "not_converged": self.not_converged}
        if self.rearranged is not None:
            out["rearranged"] = self.rearranged
        out["seconds"] = self.seconds
        return out


def validate_config(cfg, what: str = "evolve", source: str = "the config") -> None:
    """granforce.config.validate_config, named here too because the commands import it from here."""
    from granforce.config import validate_config as refuse_unrunnable

    refuse_unrunnable(cfg, what, source)


def search_problem(cfg, threads: int | None, what: str, forces=None):
    """The search's problem (granforce.config.problem_from_config); ``forces``: an enumerate file
    of the same scene and solver whose table answers the evaluations instead of the solver
    (granforce.io.enumerate_h5.read_table)."""
    from granforce.config import problem_from_config

    if forces is None:
        return problem_from_config(cfg, threads, what)
    validate_config(cfg, what)
    if cfg.scene.is_vibration:
        from granforce.io.enumerate_h5 import check_table

        check_table(forces, cfg)   # refuses it: a table holds soft/stiff patterns
        return problem_from_config(cfg, threads, what)
    if cfg.scene.friction is not None:
        raise UserError("--forces: an enumeration table holds frictionless solves; a friction scene's values "
                        "come from its ramp")
    from granforce.io.enumerate_h5 import read_table

    prob = problem_from_config(cfg, threads, what)
    prob.read_from(read_table(forces, cfg, prob.constraints))
    return prob


# peak bytes of one generation's Pareto tournaments, per pair of its pool (parents and
# children): the dominance matrix and the int64 pairs it yields (measured 13.2-13.6 for
# pools of 500-4,000 with tracemalloc), and of the archive, per genome evaluated (450 measured)
TOURNAMENT_BYTES = 14
ARCHIVE_BYTES = 600


@dataclass
class RunEstimate:
    bytes: float     # the peak memory of one run
    seconds: float   # its wall time, at most (every child a new genome)
    pool: int        # the tournaments' pool: parents and children


def estimate_run(cfg, population: int, generations: int, threads: int | None = None, forces=None,
                 sample: int = 64) -> RunEstimate:
    """Memory and time of one AFPO run of ``population`` over ``generations``, before it
    starts: memory from the sizes above, time from the evaluator timed on a sample (not
    with ``forces``, whose look-ups cost nothing beside the rest) and the tournaments timed
    on a pool of up to 400 and scaled by the cube of the size (the measured growth). The
    memory needs nothing run, so a population far too large is refused at once."""
    from granforce.search.afpo import reduce_population

    P, G = int(population), int(generations)
    pool = 2 * P
    est = RunEstimate(float(TOURNAMENT_BYTES) * pool * pool + float(ARCHIVE_BYTES) * P * G, 0.0, pool)
    if est.bytes > available_memory():
        return est
    rng = np.random.default_rng(0)   # not the run's generator: the run is not changed
    per_genome = 0.0
    if forces is None:
        prob = search_problem(cfg, threads, "evolve")
        genomes = prob.afpo(2, rng, cfg.afpo.mutation_rate)._random(min(P, getattr(prob, "estimate_sample", sample)))
        prob.evaluator(genomes[:2])   # compiles the kernels, which the run then reuses
        t = time.perf_counter()
        prob.evaluator(genomes)
        per_genome = (time.perf_counter() - t) / len(genomes)
    m = min(pool, 400)
    costs = np.column_stack([rng.integers(0, 50, m).astype(float), rng.random((m, 2))])
    t = time.perf_counter()
    reduce_population(costs, np.arange(m), m // 2, rng)
    tournament = (time.perf_counter() - t) * (pool / m) ** 3
    est.seconds = G * P * per_genome + (G - 1) * tournament
    return est


def available_memory() -> float:
    """Bytes of memory free for a new run (MemAvailable), or all of it where that is unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def _stats(obj: np.ndarray, maximize) -> tuple[np.ndarray, np.ndarray]:
    best = np.where(np.asarray(maximize), np.max(obj, axis=0), np.min(obj, axis=0))
    return best, obj.mean(axis=0)


def _better(a: np.ndarray, b: np.ndarray, maximize) -> np.ndarray:
    return np.where(np.asarray(maximize), np.maximum(a, b), np.minimum(a, b))


def _front(prob: PatternProblem, genomes: np.ndarray, objectives: np.ndarray, name: str) -> dict:
    flips = objectives[:, prob.flips]
    value = objectives[:, prob.primary]
    idx = front_2d(flips, value)
    start = prob.specs[prob.flips].start
    return {
        "genomes": genomes[idx], "flips": flips[idx].astype(np.int64), "value": value[idx],
        "force_objective": prob.names[prob.primary], "flips_objective": prob.names[prob.flips],
        "start": genome_to_str(start),
        "hypervolume": hypervolume_2d(flips, value, prob.n + 1, HV_REF_FORCE),
    }


def hv_reference(spec, n: int) -> float:
    """The hypervolume reference value of one objective of a two-objective front (docs/afpo.md):
    one past the worst possible count or flips (n + 1, or -1 for a maximised one), 0 for a
    maximised force-like objective and F_i (1.0) for a minimised one; a holding power's is every
    heater at its maximum."""
    if spec.kind == "power":
        return float(n * spec.thermal.heater_max_W)
    if spec.integer:
        return -1.0 if spec.maximize else float(n + 1)
    return 0.0 if spec.maximize else 1.0


def pareto_2d(specs, genomes: np.ndarray, objectives: np.ndarray, n: int) -> dict:
    """The non-dominated points of two objectives (each in its own sense), one per distinct
    point, in order of the first objective's cost, and the hypervolume they dominate up to
    ``hv_reference``."""
    sign = np.array([-1.0 if s.maximize else 1.0 for s in specs])
    cost = objectives[:, :2] * sign
    idx = front_2d(cost[:, 0], -cost[:, 1])
    ref = np.array([hv_reference(s, n) for s in specs]) * sign
    return {"genomes": genomes[idx], "objectives": objectives[idx, :2], "names": [s.name for s in specs],
            "maximize": [bool(s.maximize) for s in specs], "reference": [hv_reference(s, n) for s in specs],
            "hypervolume": hypervolume_2d(cost[:, 0], -cost[:, 1], ref[0], -ref[1])}


def describe(prob, genome) -> dict:
    """A design as JSON: the genome string, or what the problem's own representation says."""
    return prob.describe(genome) if hasattr(prob, "describe") else {"genome": genome_to_str(genome)}


def design_text(best: dict) -> str:
    """One line for a table: the genome, or a vibration design's stiffnesses and inputs."""
    if "genome" in best:
        return best["genome"]
    from granforce.vibration.design import design_label

    return design_label(best)


def pareto_points(fr: dict, specs, prob=None) -> list:
    return [{**(describe(prob, g) if prob is not None else {"genome": genome_to_str(g)}),
             "objectives": {s.name: (int(round(v)) if s.integer else float(v)) for s, v in zip(specs, row)}}
            for g, row in zip(fr["genomes"], fr["objectives"])]


def _points(fr: dict) -> list:
    return [FrontPoint(genome_to_str(g), int(f), float(v)) for g, f, v in zip(fr["genomes"], fr["flips"], fr["value"])]


def evolve(cfg, config_text: str, seed: int, out_path=None, population: int | None = None,
           generations: int | None = None, resume: bool = False, overwrite: bool = False,
           progress: Callable[[Progress], None] | None = None, threads: int | None = None,
           forces=None) -> EvolveSummary:
    """Run AFPO on the config's objectives (see docs/afpo.md). With ``out_path`` the run is
    written to that file generation by generation; ``resume`` continues such a file.
    ``forces``: an enumerate file whose table answers the evaluations (the same values)."""
    prob = search_problem(cfg, threads, "evolve", forces)
    P = int(population or cfg.afpo.population)
    if P < 2:
        raise UserError(f"--population {P}: AFPO needs at least 2")
    if generations is not None and generations < 1:
        raise UserError(f"--generations {generations}: must be at least 1")
    rng = np.random.default_rng(seed)
    algo = prob.afpo(P, rng, cfg.afpo.mutation_rate)
    writer = None
    resumed_from = None
    counters = {"evaluations": 0, "cache_hits": 0, "not_converged": 0, "excluded": 0}
    best_so_far = None
    archive_written = 0
    if resume and out_path is None:
        raise UserError("--resume needs the run file (--out)")
    best_curve: list = []
    if out_path is not None:
        from granforce.io.run_h5 import RunFile

        if resume:
            writer = RunFile.open_resume(out_path, "evolve", config_text, seed, population, generations)
            try:
                state = writer.resume_state()
            except BaseException:
                writer.close("interrupted")
                raise
            P = state.population
            G = int(generations or state.generations)
            writer.set_generations(G)
            algo = prob.afpo(P, rng, cfg.afpo.mutation_rate)
            algo.cache.load(*state.archive)
            if state.archive_reasons is not None and hasattr(prob, "reasons"):
                prob.reasons.update({g.tobytes(): int(c) for g, c in zip(state.archive[0], state.archive_reasons) if c})
            archive_written = len(algo.cache)
            resumed_from = state.generations_complete - 1
            if state.last is not None:
                last = state.last
                algo.restore(Population(last["genomes"].astype(np.uint8), last["objectives"], last["ages"], last["ids"],
                                        last["parents"]), last["next_id"], state.generations_complete - 1)
                rng.bit_generator.state = last["rng_state"]
                counters = {k: state.curves[k] for k in counters}
                best_so_far = state.curves["best_so_far"]
                best_curve = list(state.curves["best_curve"][:, prob.primary])
        else:
            G = int(generations or cfg.afpo.generations)
            writer = RunFile.create(out_path, "evolve", config_text, seed, P, G, prob.n, prob.names, prob.maximize,
                                    overwrite=overwrite, mutation_rate=float(cfg.afpo.mutation_rate),
                                    solver=settings_json(prob.settings), genome_kind=prob.GENOME_KIND,
                                    **_values_from(forces))
    else:
        G = int(generations or cfg.afpo.generations)
    evals_at_start = counters["evaluations"]
    t0 = time.perf_counter()
    status = "interrupted"
    try:
        if algo.generation < 0 and prob.bi_objective:
            # the start genome is a point the user already has (0 flips): it goes into the
            # archive, not into the population, which starts at random as the authors' did
            solves, failures = algo.cache.solves, algo.cache.failures
            algo.cache.evaluate(prob.specs[prob.flips].start[None, :], np.array([-1]), 0, prob.evaluator)
            counters["evaluations"] += algo.cache.solves - solves
            counters["not_converged"] += algo.cache.failures - failures
        while algo.generation < G - 1:
            if algo.generation < 0:
                given = prob.specs[prob.flips].start[None, :] if prob.bi_objective and cfg.afpo.include_start else None
                if given is not None and prob.constraints is not None and not prob.constraints.satisfied(given)[0]:
                    given = None   # a start that breaks a constraint is no member of the search
                stats = _initial(algo, given, cfg, seed)
            else:
                stats = algo.step()
            counters["evaluations"] += stats.solves
            counters["cache_hits"] += stats.hits
            counters["not_converged"] += stats.failures
            counters["excluded"] += stats.excluded
            pop = algo.population
            # with value bounds the curves follow the feasible members (while there are any)
            feasible = prob.feasible(pop.objectives) if prob.value_bounds else None
            shown = pop.objectives[feasible] if feasible is not None and feasible.any() else pop.objectives
            best, mean = _stats(shown, prob.maximize)
            best_so_far = best if best_so_far is None else _better(best_so_far, best, prob.maximize)
            best_curve.append(float(best[prob.primary]))
            if writer is not None:
                from granforce.io.run_h5 import GenerationRecord

                added = algo.cache.arrays(archive_written)
                writer.append_generation(GenerationRecord(
                    algo.generation, pop.genomes, pop.objectives, pop.ages, pop.ids, pop.parents, best, best_so_far,
                    mean, counters["evaluations"], counters["cache_hits"], counters["not_converged"],
                    counters["excluded"], rng.bit_generator.state, algo.next_id, added,
                    reason_codes(prob, added[0], added[2])))
                archive_written = len(algo.cache)
            if progress is not None:
                progress(Progress(seed, algo.generation, G, float(best[prob.primary]), float(mean[prob.primary]),
                                  counters["evaluations"], time.perf_counter() - t0,
                                  counters["evaluations"] - evals_at_start))
        summary = _finish(prob, algo, writer, seed, G, counters, out_path, np.asarray(best_curve))
        status = "complete"
    except UserError:
        if algo.population is None and not resume:
            status = "refused"
        raise
    finally:
        if writer is not None:
            writer.close(status)
            if status == "refused":
                # refused before generation 0 was written: a new file holds nothing to resume, and
                # would only block the run again with the config corrected
                Path(out_path).unlink(missing_ok=True)
    if resume:
        summary.resumed_from_generation = resumed_from
        summary.evaluations_after_resume = counters["evaluations"] - evals_at_start
    summary.seconds = time.perf_counter() - t0
    return summary


def _initial(algo: Afpo, given, cfg, seed: int):
    """Generation 0; where too few random genomes converge to fill it, the config's settings are
    at fault, and the refusal names the keys to change."""
    try:
        return algo.initial(given)
    except InitialNotConverged as exc:
        fix = ("the vibration scene's static state does not converge (scene.compression, scene.lattice)"
               if cfg.scene.is_vibration else
               f"raise solver.max_steps (now {cfg.solver.max_steps:,}) where the solves run out of steps, or "
               "check solver.tol and scene.load")
        raise UserError(f"seed {seed}: only {exc.have} of {exc.created} random genomes converged, too few for "
                        f"generation 0 of {algo.size}; {fix}") from None


def _values_from(forces) -> dict:
    """The run file's record of where its values came from, where not from the solver."""
    return {} if forces is None else {"values_from": f"the table of {forces} (granforce enumerate)"}


def settings_json(settings) -> str:
    import json

    return json.dumps(settings.__dict__)


def _first_generation_of_best(curve: np.ndarray, value: float, maximize: bool) -> int:
    """The first generation whose population held the final best value."""
    hit = np.flatnonzero(curve >= value if maximize else curve <= value)
    return int(hit[0])


def _evaluations_to_best(prob, algo: Afpo, value: float) -> int:
    """Every archive row is one solve, in order, so row r was solved as evaluation r + 1."""
    from granforce.design.gradient import evaluations_to_best

    _, ao, aconv, _, _ = algo.cache.arrays()
    ok = aconv & prob.feasible(ao)
    return evaluations_to_best(ao[:, prob.primary], np.arange(1, len(ao) + 1), ok, value,
                               bool(prob.maximize[prob.primary]))


def _finish(prob: Problem, algo: Afpo, writer, seed: int, G: int, counters: dict, out_path,
            best_curve: np.ndarray) -> EvolveSummary:
    pop = algo.population
    tie = (prob.flips,) if prob.bi_objective else ()
    # a design that breaks a value bound is never reported (feasibility first, docs/afpo.md)
    feasible = prob.feasible(pop.objectives)
    if not feasible.any():
        raise UserError(f"seed {seed}: no design within the config's bounds in the final population; "
                        "loosen constraints.bounds or run more generations")
    rows = np.flatnonzero(feasible)
    b = rows[best_index(pop.objectives[rows], pop.ids[rows], prob.maximize, prob.primary, tie)]
    best_genome = pop.genomes[b]
    best_obj = pop.objectives[b]
    first = _first_generation_of_best(best_curve, float(best_obj[prob.primary]), prob.maximize[prob.primary])
    sign = np.where(np.asarray(prob.maximize[:prob.k]), -1.0, 1.0)
    front_mask = np.zeros(len(pop), bool)
    front_mask[rows] = non_dominated(pop.objectives[rows, :prob.k] * sign, pop.ids[rows])
    fronts = None
    summary = EvolveSummary(
        path=None if out_path is None else Path(out_path), seed=seed, population=algo.size, generations=G,
        objective_names=list(prob.names),
        best={**describe(prob, best_genome),
              "objectives": {name: float(best_obj[c]) for c, name in enumerate(prob.names)}},
        first_generation_of_best=first, **counters,
    )
    _split_exclusions(summary, prob, algo.cache)
    summary.evaluations_to_best = _evaluations_to_best(prob, algo, float(best_obj[prob.primary]))
    md_values = prob.md_check(best_genome) if hasattr(prob, "md_check") else None
    if md_values is not None:
        summary.best["objectives_md"] = md_values
    if prob.bi_objective:
        ag, ao, aconv, _, _ = algo.cache.arrays()
        keep = aconv & prob.feasible(ao)
        if prob.constraints is not None:
            keep &= prob.constraints.satisfied(ag)   # the start genome may break them
        fronts = {"front_archive": _front(prob, ag[keep], ao[keep], "front_archive"),
                  "front_final": _front(prob, pop.genomes[rows], pop.objectives[rows], "front_final")}
        summary.start = fronts["front_archive"]["start"]
        summary.force_objective = prob.names[prob.primary]
        summary.flips_objective = prob.names[prob.flips]
        summary.front_archive = _points(fronts["front_archive"])
        summary.front_final = _points(fronts["front_final"])
        summary.hypervolume_archive = fronts["front_archive"]["hypervolume"]
        summary.hypervolume_final = fronts["front_final"]["hypervolume"]
    elif prob.k == 2:
        ag, ao, aconv, _, _ = algo.cache.arrays()
        keep = aconv & prob.feasible(ao)
        specs = prob.specs[:2]
        fronts = {"pareto_archive": pareto_2d(specs, ag[keep], ao[keep], prob.n),
                  "pareto_final": pareto_2d(specs, pop.genomes[rows], pop.objectives[rows], prob.n)}
        summary.pareto = {name: pareto_points(fr, specs, prob) for name, fr in fronts.items()}
        summary.hypervolume_archive = fronts["pareto_archive"]["hypervolume"]
        summary.hypervolume_final = fronts["pareto_final"]["hypervolume"]
        summary.reference = fronts["pareto_archive"]["reference"]
    if writer is not None and hasattr(prob, "best_record"):
        best = prob.best_record(best_genome, int(pop.ids[b]), first, best_obj)
        if md_values is not None:
            best["objectives_md"] = [np.nan if md_values[name] is None else md_values[name] for name in prob.names]
        writer.write_final(pop.genomes[front_mask], pop.objectives[front_mask], pop.ids[front_mask], best, fronts)
    elif writer is not None:
        write_resolved_best(writer, prob, best_genome, int(pop.ids[b]), first, best_obj,
                            (pop.genomes[front_mask], pop.objectives[front_mask], pop.ids[front_mask]), fronts)
    return summary


def _split_exclusions(summary, prob, cache) -> None:
    """Where the problem says why (a friction scene), the patterns excluded for a rearrangement
    in a slope's range are counted apart from those whose ramp did not converge."""
    if not hasattr(prob, "reasons"):
        return
    genomes, _, converged, _, _ = cache.arrays()
    rearranged = int((reason_codes(prob, genomes, converged) == REARRANGED).sum())
    summary.rearranged = rearranged
    summary.not_converged -= rearranged


def write_resolved_best(writer, prob, genome, ident: int, first: int, objectives, front, fronts) -> None:
    """A run file's end: the best re-solved with its contact network (as ``granforce simulate``
    writes it) beside the final front (genomes, objectives, ids)."""
    from granforce.design.evaluate import simulate_genomes

    sim = simulate_genomes(prob.scenes, genome[None, :], prob.settings, prob.specs, with_network=True)
    best = {"genome": genome_to_str(genome), "id": int(ident), "first_generation": int(first),
            "objectives": objectives, "forces": sim.result.forces[0], "q": sim.result.q[0], "network": sim.network}
    writer.write_final(*front, best, fronts)


def random_search(cfg, config_text: str, seed: int, n: int, out_path=None, overwrite: bool = False,
                  progress: Callable[[Progress], None] | None = None, threads: int | None = None,
                  chunk: int = 500, forces=None) -> RandomSearchSummary:
    """The paper's baseline: ``n`` uniformly random genomes from ``numpy.random.default_rng(seed)``
    (the same draw as AFPO's generation 0 with P = n). Genomes that do not converge are kept in
    the sample with NaN objectives and counted; duplicates are solved once."""
    prob = search_problem(cfg, threads, "random-search", forces)
    if n < 1:
        raise UserError(f"--n {n}: must be at least 1")
    rng = np.random.default_rng(seed)
    if prob.constraints is None or prob.constraints.empty:
        genomes = rng.integers(0, 2, size=(n, prob.n), dtype=np.uint8)
    else:
        genomes = prob.constraints.sample(rng, n)   # uniform over the patterns the constraints allow
    writer = None
    if out_path is not None:
        from granforce.io.run_h5 import RunFile

        writer = RunFile.create(out_path, "random-search", config_text, seed, n, 1, prob.n, prob.names, prob.maximize,
                                overwrite=overwrite, solver=settings_json(prob.settings), genome_kind=prob.GENOME_KIND,
                                **_values_from(forces))
    cache = GenomeCache(prob.n, len(prob.names))
    ids = np.arange(n, dtype=np.int64)
    obj = np.empty((n, len(prob.names)))
    t0 = time.perf_counter()
    status = "interrupted"
    try:
        for lo in range(0, n, chunk):
            hi = min(n, lo + chunk)
            o, conv = cache.evaluate(genomes[lo:hi], ids[lo:hi], 0, prob.evaluator)
            obj[lo:hi] = np.where(conv[:, None], o, np.nan)
            if progress is not None:
                col = obj[:hi, prob.primary]
                col = col[~np.isnan(col)]   # none yet converged: the progress line shows nan, as it should
                pbest = (col.max() if prob.maximize[prob.primary] else col.min()) if col.size else np.nan
                progress(Progress(seed, hi, n, float(pbest), float(col.mean()) if col.size else np.nan, cache.solves,
                                  time.perf_counter() - t0, cache.solves))
        ok = prob.feasible(obj)
        if not ok.any():
            raise UserError("no random genome converged within the config's bounds; check the solver settings, "
                            "constraints.bounds and scene.load (a state past the contact law's range is no value, "
                            "docs/solver.md)")
        good = obj[ok]
        best_row = np.flatnonzero(ok)[best_index(good, ids[ok], prob.maximize, prob.primary)]
        best_v, _ = _stats(good, prob.maximize)
        if writer is not None:
            from granforce.io.run_h5 import GenerationRecord

            archive = cache.arrays()
            writer.append_generation(GenerationRecord(
                0, genomes, obj, np.zeros(n, np.int64), ids, np.full(n, -1, np.int64), best_v, best_v,
                good.mean(axis=0), cache.solves, cache.hits, cache.failures, int((~ok).sum()),
                rng.bit_generator.state, n, archive, reason_codes(prob, archive[0], archive[2])))
        status = "complete"
    finally:
        if writer is not None:
            writer.close(status)
            if status != "complete":
                # the sample is written in one piece at the end, so a stopped search has nothing
                # worth keeping, and a leftover file would only block the rerun
                Path(out_path).unlink(missing_ok=True)
    names = prob.names
    best = {**describe(prob, genomes[best_row]),
            "objectives": {nm: float(obj[best_row, c]) for c, nm in enumerate(names)}}
    md_values = prob.md_check(genomes[best_row]) if hasattr(prob, "md_check") else None
    if md_values is not None:
        best["objectives_md"] = md_values
    summary = RandomSearchSummary(
        path=None if out_path is None else Path(out_path), seed=seed, n=n, objective_names=list(names),
        best=best,
        mean={nm: float(good[:, c].mean()) for c, nm in enumerate(names)},
        std={nm: float(good[:, c].std()) for c, nm in enumerate(names)},
        evaluations=cache.solves, cache_hits=cache.hits, not_converged=cache.failures,
        seconds=time.perf_counter() - t0, values=obj,
    )
    _split_exclusions(summary, prob, cache)
    return summary
