"""Drive a gradient design (granforce.design.gradient) from a config: the Python API of
``granforce evolve --algorithm gradient``. It writes the run file afpo writes (docs/afpo.md), one
generation a step: the population is two rows, the current pattern and the best so far; the
archive is every pattern solved, its ``id`` the run's evaluation count at that solve. Beside
them ``gradient/q`` keeps each step's current state, so that a resumed run rebuilds its
first-order model from the same bits instead of solving again."""
from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, Optional

import h5py
import numpy as np

from granforce.errors import UserError
from granforce.design.gradient import GreedyAdjoint, evaluations_to_best
from granforce.pipeline.evolve import EvolveSummary, Progress, settings_json, describe, write_resolved_best

ALGORITHMS = ("afpo", "gradient")


def check_algorithm(name: str) -> str:
    if name not in ALGORITHMS:
        raise UserError(f"--algorithm {name!r}: expected one of {', '.join(ALGORITHMS)}")
    return name


def gradient_problem(cfg, threads=None, source: str = "the config"):
    """The search problem, refused where the adjoint has nothing to differentiate."""
    if cfg.scene.is_vibration:
        raise UserError(f"{source}: --algorithm gradient differentiates a static scene's forces, not a vibration "
                        "design's gains; use --algorithm afpo")
    if cfg.protocol is not None and cfg.scene.friction is not None:
        # a switch in place slips: from C* at mu = 0.3 and 1.0 every switch tried ended with 1-9
        # contacts at the Coulomb limit, where the derivative is one-sided (docs/switching.md)
        raise UserError(f"{source}: key 'protocol': --algorithm gradient in place differentiates the frictionless "
                        "switch's end state; a frictional switch's end has contacts sliding at the Coulomb limit, "
                        "where a derivative is one-sided: use --algorithm afpo")
    if cfg.scene.friction is not None and not cfg.scene.is_composed:
        # measured: the Instron ramp's last state has 21-26 contacts at the Coulomb limit on 8 of 8
        # random patterns at mu = 0.3 (7-11 at mu = 1.0), where the sticking tangent is one-sided
        raise UserError(f"{source}: --algorithm gradient with friction designs through the sticking tangent of a "
                        "composed scene's relaxation; the paper scene's ramp slides contacts at its last state (21-26 "
                        "of them at mu = 0.3), where a derivative is one-sided: use --algorithm afpo")
    from granforce.config import problem_from_config

    prob = problem_from_config(cfg, threads, "evolve")
    slopes = [s.name for s in prob.specs if s.kind == "slope"]
    if slopes:
        # a fit over the path: its derivative would need the adjoint of every load step
        raise UserError(f"{source}: --algorithm gradient differentiates a force of the relaxation's last state; "
                        f"{slopes[0]} is a slope along the ramp: give a force objective on the bottom wall, or use "
                        "--algorithm afpo")
    if prob.k != 1 or prob.specs[0].kind not in ("force", "contact"):
        names = ", ".join(f"{s.name} ({s.kind})" for s in prob.specs)
        raise UserError(f"{source}: --algorithm gradient designs one force or contact objective, the config has "
                        f"{names}; put counts and flips under constraints.bounds, or use --algorithm afpo")
    if cfg.scene.is_composed and (prob.specs[0].kind != "force" or prob.specs[0].wall != "bottom"):
        # granforce.design.sensitivity.composed differentiates floor forces
        raise UserError(f"{source}: --algorithm gradient on {cfg.scene.composed_label} designs a force on the bottom "
                        f"wall; {prob.specs[0].name} is a {prob.specs[0].kind}: use --algorithm afpo")
    return prob


def start_pattern(text: str, n: int, constraints) -> Optional[np.ndarray]:
    """gradient.start as a pattern (None: random from the seed)."""
    from granforce.genome import parse_genome

    if text == "random":
        return None
    if text in ("soft", "stiff"):
        g = np.full(n, 1 if text == "stiff" else 0, np.uint8)
    else:
        g = parse_genome(text, n, what="gradient.start")
    if constraints is not None and not constraints.empty and not constraints.satisfied(g)[0]:
        raise UserError(f"gradient.start {text!r}: breaks the config's constraints")
    return g


def budget_of(cfg, evaluations: Optional[int]) -> int:
    b = evaluations or cfg.gradient.evaluations or cfg.afpo.population * cfg.afpo.generations
    if b < 2:
        raise UserError(f"--evaluations {b}: a design needs at least 2 (a solve and its adjoint)")
    return int(b)


def design(cfg, config_text: str, seed: int, out_path=None, evaluations: Optional[int] = None,
           resume: bool = False, overwrite: bool = False, progress: Callable[[Progress], None] | None = None,
           threads: Optional[int] = None) -> EvolveSummary:
    """Run a gradient design to its budget of evaluations; with ``out_path`` the run file is
    written step by step, and ``resume`` continues it (a larger ``evaluations`` extends it)."""
    from granforce.io.run_h5 import RunFile

    prob = gradient_problem(cfg, threads)
    rng = np.random.default_rng(seed)
    budget = budget_of(cfg, evaluations)
    algo = GreedyAdjoint(prob, rng, budget, cfg.gradient.candidates, cfg.gradient.kick)
    start = start_pattern(cfg.gradient.start, prob.n, algo.constraints)   # refused before any file
    writer = None
    resumed_from = None
    if resume and out_path is None:
        raise UserError("--resume needs the run file (--out)")
    best_curve: list = []
    archive_written = 0
    if out_path is not None:
        if resume:
            check_gradient_file(out_path, evaluations)
            writer = RunFile.open_resume(out_path, "evolve", config_text, seed, None, None)
            try:
                state = writer.resume_state()
                budget = int(evaluations or writer.h5.attrs["evaluations_budget"])
                algo.budget = budget
                writer.h5.attrs["evaluations_budget"] = budget
                _restore(algo, writer.h5, state)
            except BaseException:
                writer.close("interrupted")
                raise
            archive_written = len(algo.archive)
            resumed_from = state.generations_complete - 1
            best_curve = list(state.curves["best_curve"][:, prob.primary]) if state.last is not None else []
        else:
            writer = RunFile.create(out_path, "evolve", config_text, seed, 2, budget, prob.n, prob.names,
                                    prob.maximize, overwrite=overwrite, solver=settings_json(prob.settings),
                                    genome_kind=prob.GENOME_KIND, algorithm="gradient", evaluations_budget=budget,
                                    candidates=algo.candidates, kick=algo.kick_bits)
            _create_gradient_datasets(writer.h5, prob.scenes[algo.spec.case].n_dof)
    evals_at_start = algo.evaluations
    t0 = time.perf_counter()
    status = "interrupted"
    try:
        while not algo.done:
            if algo.generation < 0:
                algo.initial(start)
            else:
                before = algo.evaluations
                algo.step()
                if algo.evaluations == before:   # nothing left that the budget allows
                    break
            best_curve.append(float(algo.best_obj[prob.primary]))
            if writer is not None:
                _write_step(writer, algo, archive_written)
                archive_written = len(algo.archive)
            if progress is not None:
                progress(Progress(seed, algo.evaluations - 1, budget, float(algo.best_obj[prob.primary]),
                                  float(algo.current_obj[prob.primary]), algo.evaluations,
                                  time.perf_counter() - t0, algo.evaluations - evals_at_start))
        summary = _finish(prob, algo, writer, seed, out_path, np.asarray(best_curve))
        status = "complete"
    finally:
        if writer is not None:
            writer.close(status)
    if resume:
        summary.resumed_from_generation = resumed_from
        summary.evaluations_after_resume = algo.evaluations - evals_at_start
    summary.seconds = time.perf_counter() - t0
    return summary


def check_gradient_file(path, evaluations: Optional[int] = None) -> None:
    """Refuse to resume an afpo run file as a gradient design (the other way: granforce.cli.evolve),
    or to a budget below the evaluations it has made."""
    try:
        with h5py.File(path, "r", locking=False) as h5:
            algorithm = str(h5.attrs.get("algorithm", "afpo"))
            g = int(h5.attrs.get("generations_complete", 0))
            done = int(h5["curves/evaluations"][g - 1]) if g > 0 and "curves/evaluations" in h5 else 0
    except OSError:
        return   # check_resumable words the error
    if algorithm != "gradient":
        raise UserError(f"{path}: is an {algorithm} run file; resume it with --algorithm {algorithm}")
    if evaluations is not None and evaluations < done:
        raise UserError(f"{path}: already holds {done} evaluations, more than --evaluations {evaluations}")


def _write_step(writer, algo: GreedyAdjoint, since: int) -> None:
    from granforce.io.run_h5 import GenerationRecord, append_rows

    g = algo.generation
    pop_g = np.stack([algo.current, algo.best]).astype(np.uint8)
    pop_o = np.stack([algo.current_obj, algo.best_obj])
    ids = np.array([_id(algo, algo.current), _id(algo, algo.best)], np.int64)
    q = (algo.physics.stored(algo.current_q) if algo.current_q is not None
         else np.full(writer.h5["gradient/q"].shape[1], np.nan))
    # the extra rows go in before the commit point that append_generation raises
    append_rows(writer.h5["gradient/q"], g, np.asarray(q)[None, :])
    append_rows(writer.h5["gradient/adjoints"], g, np.array([algo.adjoints]))
    writer.append_generation(GenerationRecord(
        g, pop_g, pop_o, np.array([algo.stalls, 0], np.int64), ids, np.full(2, -1, np.int64), algo.best_obj,
        algo.best_obj, algo.current_obj, algo.evaluations, algo.cache_hits, algo.not_converged, 0,
        algo.rng.bit_generator.state, algo.evaluations, algo.archive.arrays(since)))


def _id(algo, genome) -> int:
    return int(algo.archive.evaluation[algo.archive.index[genome.tobytes()]])


def _create_gradient_datasets(h5, n_dof: int) -> None:
    if "gradient/q" not in h5:
        h5.create_dataset("gradient/q", shape=(0, n_dof), maxshape=(None, n_dof), dtype=np.float64,
                          chunks=(1, n_dof))
    if "gradient/adjoints" not in h5:
        h5.create_dataset("gradient/adjoints", shape=(0,), maxshape=(None,), dtype=np.int64, chunks=(256,))
    # flushed now: a kill before the first step must leave a file that resumes
    h5.flush()


def _restore(algo: GreedyAdjoint, h5, state) -> None:
    algo.archive.load(*state.archive)
    g = state.generations_complete
    # a kill between the file's creation and the flush above leaves them out; no step needs them yet
    _create_gradient_datasets(h5, algo.prob.scenes[algo.spec.case].n_dof)
    for name in ("gradient/q", "gradient/adjoints"):
        if h5[name].shape[0] > g:
            h5[name].resize(g, axis=0)
    if state.last is None:
        return
    last = state.last
    algo.generation = g - 1
    algo.current, algo.best = last["genomes"][0].astype(np.uint8), last["genomes"][1].astype(np.uint8)
    algo.current_obj, algo.best_obj = last["objectives"][0], last["objectives"][1]
    algo.stalls = int(last["ages"][0])
    algo.rng.bit_generator.state = last["rng_state"]
    algo.evaluations = state.curves["evaluations"]
    algo.cache_hits = state.curves["cache_hits"]
    algo.not_converged = state.curves["not_converged"]
    algo.adjoints = int(h5["gradient/adjoints"][g - 1])
    q = h5["gradient/q"][g - 1]
    algo.current_q = None if np.isnan(q).any() else algo.physics.restored(algo.current, q)
    if algo.current_q is not None:
        # paid for when the step was made: rebuilt from the stored state, not counted again
        algo.model = algo.model_at(algo.current, algo.current_q)


def _finish(prob, algo: GreedyAdjoint, writer, seed: int, out_path, best_curve: np.ndarray) -> EvolveSummary:
    if algo.best is None or not prob.feasible(algo.best_obj[None, :])[0]:
        raise UserError(f"seed {seed}: no design within the config's bounds in {algo.evaluations} evaluations; "
                        "loosen constraints.bounds or raise --evaluations")
    value = float(algo.best_obj[prob.primary])
    maximize = bool(prob.maximize[prob.primary])
    hit = np.flatnonzero(best_curve >= value if maximize else best_curve <= value)
    first = int(hit[0]) if hit.size else 0
    ag, ao, aconv, _, aev = algo.archive.arrays()
    ok = aconv & prob.feasible(ao)
    to_best = evaluations_to_best(ao[:, prob.primary], aev, ok, value, maximize)
    summary = EvolveSummary(
        path=None if out_path is None else Path(out_path), seed=seed, population=2, generations=algo.generation + 1,
        objective_names=list(prob.names),
        best={**describe(prob, algo.best), "objectives": {nm: float(algo.best_obj[c]) for c, nm in enumerate(prob.names)}},
        first_generation_of_best=first, evaluations=algo.evaluations, cache_hits=algo.cache_hits,
        not_converged=algo.not_converged, excluded=0)
    summary.evaluations_to_best = to_best
    summary.extra = {"algorithm": "gradient", "budget": algo.budget, "adjoints": algo.adjoints,
                     "solves": algo.evaluations - algo.adjoints}
    if writer is not None:
        writer.set_generations(algo.generation + 1)
        ident = _id(algo, algo.best)
        front = (algo.best[None, :], algo.best_obj[None, :], np.array([ident]))
        if hasattr(prob, "best_record"):   # a friction scene's state is its path's: no frictionless re-solve
            writer.write_final(*front, prob.best_record(algo.best, ident, first, algo.best_obj), None)
        else:
            write_resolved_best(writer, prob, algo.best, ident, first, algo.best_obj, front, None)
    return summary
