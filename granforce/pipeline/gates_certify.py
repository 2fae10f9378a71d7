"""Gates on the paper's own scene, certified (docs/gates.md; ``make gates-certify``): every
soft/stiff pattern solved in the input cases of a press gate (configs/gates_paper.yaml), the best
pattern of AND, OR, XOR, NAND, NOR and XNOR by margin at every bottom disk, certified by md, and
AFPO's runs to those optima with the evaluations each took.

The cases are load cases of the paper scene (granforce.design.problems.pattern_gate): "00" no
press, "10" and "01" a press on one input, "11" on both. They are enumerated by
granforce.design.exhaustive.enumerate_cases in the order 00, 10, 01, 11, so that with mirror-image
inputs case 01 is read off case 10's table (pattern i of 01 is mirror(i) of 10, the floor forces
reversed) and only three cases are solved, mirror pairs once where a case is its own mirror image.
Every solved chunk is kept in ``OUT/enumerate.progress`` (granforce.io.enumerate_progress), so a
killed run continues with --resume; the folder goes once summary.json is written.

Margins are in k_soft D^2: each case's F/F_i times its F_i. A pattern where any case is not
usable has no margin. The best of each gate x output is re-solved by md (from the touching
lattice, tol 1e-12) with every pattern within CERTIFY_MARGIN of it and every pattern that was not
usable in some case; the certified value is md's.

    python -m granforce.pipeline.gates_certify configs/gates_paper.yaml --out runs/gates_certify
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from granforce.design.gate_measures import gate_value, truth_table
from granforce.errors import UserError

GATES = ("AND", "OR", "XOR", "NAND", "NOR", "XNOR")
ENUMERATION_ORDER = ("00", "10", "01", "11")
# the default solver agrees with md to about 1e-10 F_i: a pattern within this (k_soft D^2) of
# the best is re-solved by md, and a tie is within TIE
CERTIFY_MARGIN = 1e-8
TIE = 1e-12
# an AFPO run has reached a certified optimum within this (the default solver against md)
REACHED = 1e-9


def load_problem(config: str | Path, objective: Optional[str] = None):
    from granforce.config import load_config
    from granforce.config.composed import static_gate_problem
    from granforce.design.problems.pattern_gate import PatternGateProblem

    cfg, text = load_config(Path(config))
    if not cfg.is_static_gate:
        raise UserError(f"{config}: no gate objectives and inputs (docs/gates.md)")
    problem = static_gate_problem(cfg, objective)
    if not isinstance(problem, PatternGateProblem):
        raise UserError(f"{config}: certify enumerates soft/stiff patterns; give design.stiffness: binary and "
                        "inputs.encoding: press (docs/gates.md)")
    if len(problem.inputs.particles) != 2:
        raise UserError(f"{config}: the six named gates take two inputs")
    return cfg, text, problem


def gate_problem(problem, gate: str, particle: int):
    """The same scene and inputs with one objective: ``gate`` by margin at bottom ``particle`` (0-based)."""
    from granforce.design.problems.pattern_gate import PatternGateProblem
    from granforce.design.problems.static_gate import StaticGateSpec

    return PatternGateProblem(problem.scene, problem.inputs, [StaticGateSpec(gate, gate, "margin", (particle, -3))],
                              problem.settings)


def enumeration_scenes(problem) -> list:
    return [problem.scenes[c] for c in ENUMERATION_ORDER]


def estimate(problem, threads: int) -> tuple[float, list]:
    """(seconds, solved case names) of the whole enumeration on ``threads`` threads."""
    from granforce.design.exhaustive import estimate_seconds, mirror_symmetric, solved_cases

    scenes = enumeration_scenes(problem)
    solved = solved_cases(scenes)
    total = 0.0
    for c in solved:
        total += estimate_seconds(scenes[c], problem.settings, threads) * (1 if mirror_symmetric(scenes[c]) else 2)
    return total, [ENUMERATION_ORDER[c] for c in solved]


def case_tables(problem, out: Optional[Path] = None, config_text: str = "", resume: bool = False,
                progress: Optional[Callable[[int, int], None]] = None, chunk: Optional[int] = None,
                overwrite: bool = False):
    """({case: granforce.design.exhaustive.Enumeration} of every input case, the mirror-image case
    read off its twin; the progress store or None). With ``out``, each solved chunk is kept in its
    progress folder; ``resume`` continues the chunks kept there, ``overwrite`` throws them away."""
    from granforce.design import exhaustive
    from granforce.io.enumerate_progress import EnumerationProgress, discard, progress_path

    scenes = enumeration_scenes(problem)
    store = None
    done = {}
    if out is not None:
        folder = progress_path(out)
        if resume:
            store = EnumerationProgress.reopen(out, config_text, str(out))
            done = {c: store.solved(c) for c in range(len(scenes))}
        elif folder.exists():
            if not overwrite:
                raise UserError(f"{folder}: holds an interrupted certification; pass --resume to continue it, or "
                                "--overwrite to start over")
            discard(folder)
    chunk = store.chunk if store else (chunk or exhaustive.CHUNK)
    box = [store]

    def keep(case, start, rows):
        if out is None:
            return
        if box[0] is None:
            box[0] = EnumerationProgress.start(out, config_text, chunk)
        box[0].keep(case, start, rows)

    enums = exhaustive.enumerate_cases(scenes, [], problem.settings, progress, chunk=chunk, done=done, keep=keep)
    return {c: e for c, e in zip(ENUMERATION_ORDER, enums)}, box[0]


def absolute_outputs(problem, tables: dict, column: int) -> tuple[np.ndarray, np.ndarray]:
    """(floor force of bottom position ``column`` in every case (2^n, 4), k_soft D^2; usable (2^n,))."""
    outs = np.column_stack([tables[c].forces[:, column] * problem.scenes[c].f_in for c in problem.cases])
    ok = np.all(np.column_stack([tables[c].converged for c in problem.cases]), axis=1)
    return outs, ok


def md_outputs(problem, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(every bottom disk's floor force in every case (m, 4, n_bottom), k_soft D^2; usable (m,)) by md."""
    from granforce.dem.solve import solve
    from granforce.design.exhaustive import genomes_of

    genomes = genomes_of(np.asarray(indices, np.int64), problem.n)
    md = replace(problem.settings, method="md", tol=1e-12, probe=False)
    forces, ok = [], np.ones(len(genomes), bool)
    for c in problem.cases:
        r = solve(problem.scenes[c], genomes, md)
        forces.append(r.forces * r.f_in)
        ok &= r.usable
    return np.stack(forces, axis=1), ok


def certify_gates(problem, tables: dict, gates=GATES, md=None) -> dict:
    """For every gate and every bottom disk: the best pattern by margin, md-certified.

    Each pattern's margin is md's where md re-solved it, else the table's. The best, and every
    pattern within CERTIFY_MARGIN of it, are re-solved by md (with every pattern not usable in
    some case, once); where md moves the best below another pattern that md has not seen, that
    one is re-solved in its turn, until the best is md's own value. ``md``: (indices) -> (floor
    forces (m, 4, n_bottom), usable (m,)), md_outputs by default (a test's stand-in)."""
    from granforce.design.exhaustive import genomes_of, mirror_indices
    from granforce.genome import genome_to_str

    md = md or (lambda indices: md_outputs(problem, indices))
    scene = problem.scene
    bottom = np.arange(scene.n_bottom) if scene.bottom is None else np.asarray(scene.bottom)
    usable = np.all(np.column_stack([tables[c].converged for c in problem.cases]), axis=1)
    unusable = np.flatnonzero(~usable)
    resolved: dict = {}          # pattern index -> (md floor forces (4, n_bottom), md usable)

    def resolve(indices) -> None:
        new = np.array(sorted(set(int(i) for i in indices) - resolved.keys()), dtype=np.int64)
        if new.size:
            f, ok = md(new)
            for i, fi, oi in zip(new, f, ok):
                resolved[int(i)] = (fi, bool(oi))

    resolve(unusable)
    out = {gate: {} for gate in gates}
    for column, particle in enumerate(bottom):
        outs, ok = absolute_outputs(problem, tables, column)
        for gate in gates:
            targets = truth_table(gate, problem.cases)
            m = np.where(ok, gate_value("margin", targets, outs), -np.inf)
            table = m.copy()
            positive = int((m > 0).sum())
            seen_close = set()
            while True:
                for i, (f, good) in resolved.items():
                    m[i] = gate_value("margin", targets, f[None, :, column])[0] if good else -np.inf
                best = float(m.max())
                close = np.flatnonzero(m >= best - CERTIFY_MARGIN)
                seen_close.update(int(i) for i in close)
                if all(int(i) in resolved for i in close):
                    break
                resolve(close)
            winners = close[m[close] >= best - TIE]
            win = int(winners.min())
            # every pattern md decided here: the table's own near-best (some md may have re-solved
            # for another gate or disk already) and those the loop met
            seen_close.update(int(i) for i in np.flatnonzero(table >= best - CERTIFY_MARGIN))
            near = np.array(sorted(i for i in seen_close if resolved.get(i, (None, False))[1] and usable[i]),
                            dtype=np.int64)
            diff = float(np.abs(m[near] - table[near]).max()) if near.size else 0.0
            mirror = int(mirror_indices(np.array([win]), scene.rows)[0])
            f_win = resolved[win][0]
            out[gate][str(int(particle) + 1)] = {
                "margin": best, "genome": genome_to_str(genomes_of([win], problem.n)[0]),
                "mirror": genome_to_str(genomes_of([mirror], problem.n)[0]), "default_margin": float(table[win]),
                "outputs": {c: float(f_win[k, column]) for k, c in enumerate(problem.cases)},
                "ties": int(winners.size), "candidates": len(seen_close), "md_max_difference": diff,
                "positive": positive, "possible": bool(best > 0)}
        del outs
    result = {}
    for gate in gates:
        per = out[gate]
        best_p = max(per, key=lambda p: per[p]["margin"])
        result[gate] = {"outputs": per, "best": {"particle": int(best_p), **{k: per[best_p][k] for k in
                                                                                ("margin", "genome", "outputs")}},
                        "possible": any(v["possible"] for v in per.values())}
    return {"gates": result, "impossible": [g for g in gates if not result[g]["possible"]],
            "md_resolved": len(resolved), "unusable": int(unusable.size), "patterns": int(usable.size)}


def afpo_run(problem, cfg, budget: int, rng):
    """AFPO with the config's population and mutation rate, stopped before the generation that
    would pass ``budget`` patterns (as evolve --evaluations does): (genomes, values, feasible) in
    evaluation order."""
    from granforce.search.afpo import run_to_budget

    P = int(cfg.afpo.population)
    if budget < P:
        raise UserError(f"--evaluations {budget}: AFPO's first generation alone is afpo.population = {P} patterns")
    algo = problem.afpo(P, rng, float(cfg.afpo.mutation_rate))
    algo.initial()
    run_to_budget(algo, budget, 1 << problem.n if problem.n < 62 else None)
    genes, values, feasible, _, _ = algo.cache.arrays()
    return genes, values, feasible


def search_problem(problem, gate: str, particle: int, mirror: bool = False):
    """gate_problem, or its mirror-symmetric patterns (granforce.design.problems.mirror_gate)."""
    from granforce.design.problems.mirror_gate import MirrorPatternGate

    prob = gate_problem(problem, gate, particle)
    return MirrorPatternGate(prob) if mirror else prob


def _patterns(prob, genes) -> np.ndarray:
    return prob.expand(genes) if hasattr(prob, "expand") else np.asarray(genes, np.uint8)


def afpo_to_optimum(cfg, problem, gate: str, particle: int, optimum: Optional[float], seeds, evaluations: int,
                    mirror: bool = False) -> dict:
    """AFPO (the config's population and mutation rate) on ``gate`` at
    bottom ``particle`` (1-based), seed by seed: its best margin, and the evaluations it took to
    reach ``optimum`` (None: not reached). ``mirror``: over the mirror-symmetric patterns."""
    from granforce.genome import genome_to_str

    runs = []
    for seed in seeds:
        prob = search_problem(problem, gate, particle - 1, mirror)
        start = time.perf_counter()
        genes, values, feasible = afpo_run(prob, cfg, int(evaluations), np.random.default_rng(seed))
        genes = _patterns(prob, genes)
        v = np.where(feasible, values[:, 0], -np.inf)
        at = int(np.argmax(v))
        hit = None if optimum is None else np.flatnonzero(v >= optimum - REACHED)
        runs.append({"seed": int(seed), "best": float(v[at]), "genome": genome_to_str(np.asarray(genes[at], np.uint8)),
                     "evaluations": int(len(genes)), "evaluations_to_best": int(np.flatnonzero(v >= v[at])[0]) + 1,
                     "evaluations_to_optimum": None if hit is None or hit.size == 0 else int(hit[0]) + 1,
                     "seconds": round(time.perf_counter() - start, 2)})
    return {"particle": int(particle), "optimum": optimum, "evaluations": int(evaluations), "mirror": bool(mirror),
            "reached": sum(r["evaluations_to_optimum"] is not None for r in runs), "seeds": runs}


def gradient_to_optimum(problem, gate: str, particle: int, optimum: Optional[float], seeds, evaluations: int,
                        mirror: bool = False) -> dict:
    """The pattern gradient design of a press gate (granforce.design.gate_gradient) on ``gate`` at
    bottom ``particle`` (1-based), seed by seed, as afpo_to_optimum reports AFPO's runs (an
    evaluation: one pattern solved in every case, or its adjoints in every case)."""
    from granforce.design.gate_gradient import gate_gradient_run
    from granforce.genome import genome_to_str

    runs = []
    for seed in seeds:
        start = time.perf_counter()
        prob = search_problem(problem, gate, particle - 1, mirror)
        genes, values, feasible, counts = gate_gradient_run(prob, int(evaluations), np.random.default_rng(seed))
        genes = _patterns(prob, genes)
        v = np.where(feasible, values[:, 0], -np.inf)
        at = int(np.argmax(v))
        hit = None if optimum is None else np.flatnonzero(v >= optimum - REACHED)
        runs.append({"seed": int(seed), "best": float(v[at]), "genome": genome_to_str(np.asarray(genes[at], np.uint8)),
                     "evaluations": int(counts[-1]), "evaluations_to_best": int(counts[np.flatnonzero(v >= v[at])[0]]),
                     "evaluations_to_optimum": None if hit is None or hit.size == 0 else int(counts[hit[0]]),
                     "seconds": round(time.perf_counter() - start, 2)})
    return {"particle": int(particle), "optimum": optimum, "evaluations": int(evaluations), "mirror": bool(mirror),
            "reached": sum(r["evaluations_to_optimum"] is not None for r in runs), "seeds": runs}


# the searches run to each certified optimum: a mirror search only where the optimum is its own
# mirror image on a problem that is (granforce.design.problems.mirror_gate)
SEARCHES = {"afpo": (afpo_to_optimum, False), "gradient": (gradient_to_optimum, False),
            "afpo_mirror": (afpo_to_optimum, True), "gradient_mirror": (gradient_to_optimum, True)}
SEARCH_TITLES = (("afpo", "AFPO"), ("gradient", "gradient"), ("afpo_mirror", "AFPO, mirror genes"),
                 ("gradient_mirror", "gradient, mirror genes"))
# a search that reaches an optimum with no seed at the budget runs again at this many times it
ESCALATE = 10


def mirror_applies(problem, gate: str, best: dict) -> bool:
    from granforce.design.problems.mirror_gate import refuse_asymmetric
    from granforce.genome import mirror_genome

    if best["genome"] != mirror_genome(best["genome"], problem.scene.rows):
        return False
    try:
        refuse_asymmetric(gate_problem(problem, gate, best["particle"] - 1))
    except UserError:
        return False
    return True


def searches(cfg, problem, summary: dict, seeds, evaluations: int, escalate: int = ESCALATE, say=None,
             gradient_evaluations: Optional[int] = None, done: Optional[dict] = None, on_result=None) -> dict:
    """Every search of SEARCHES to every gate's certified optimum, seed by seed, at ``evaluations``
    a seed (the gradient design's ``gradient_evaluations`` where given), and at ``escalate`` times
    that where no seed reached it: {search: {gate: result}}. ``done``: results kept from a killed
    run, not searched again; ``on_result(out)`` after each gate, so a kill loses one search."""
    out = {name: dict((done or {}).get(name, {})) for name in SEARCHES}
    for name, (to_optimum, mirror) in SEARCHES.items():
        budget = evaluations if to_optimum is afpo_to_optimum else (gradient_evaluations or evaluations)
        for gate in GATES:
            if gate in out[name]:
                continue
            best = summary["gates"][gate]["best"]
            if mirror and not mirror_applies(problem, gate, best):
                continue
            args = (problem, gate, best["particle"], best["margin"], seeds)
            if to_optimum is afpo_to_optimum:
                args = (cfg, *args)
            r = to_optimum(*args, budget, mirror=mirror)
            if r["reached"] == 0 and escalate > 1:
                r = to_optimum(*args, budget * escalate, mirror=mirror)
            out[name][gate] = r
            if on_result is not None:
                on_result(out)
            if say is not None:
                say(f"  {name} {gate}: {r['reached']}/{len(seeds)} seeds at {r['evaluations']:,} evaluations")
    return out


def simulate(problem, genome: str) -> dict:
    """One pattern's floor force at the config's output in every case and each gate's margin."""
    from granforce.genome import parse_genome

    bits = parse_genome(genome, problem.n)
    cases = problem.outcomes(bits)
    feasible = all(c.state.converged for c in cases)
    values = problem.values_of(np.array([c.output for c in cases]))
    return {"genome": genome, "units": "k_soft D^2", "output": problem.output[0] + 1,
            "objectives": {n: (float(v) if feasible else None) for n, v in zip(problem.names, values)},
            "cases": {c.case: {"output": c.output, "usable": c.state.converged, "status": c.state.reason,
                               "f_in": c.state.force_scale} for c in cases}}


def run(config, out: Path, resume: bool = False, overwrite: bool = False, max_minutes: float = 60.0,
        threads: Optional[int] = None, seeds=(1, 2, 3, 4, 5), evaluations: int = 2000, quiet: bool = False,
        chunk: Optional[int] = None, gradient_evaluations: Optional[int] = None) -> dict:
    """The whole certification; writes OUT/summary.json and returns it. ``evaluations``: AFPO's
    budget a seed, and the gradient design's unless ``gradient_evaluations`` is given (each
    ESCALATE times it where no seed reaches an optimum)."""
    import numba

    from granforce.pipeline.durations import human_duration

    cfg, text, problem = load_problem(config)
    if threads:
        numba.set_num_threads(int(threads))
    cores = numba.get_num_threads()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = out / "enumerate.h5"        # the name whose progress folder keeps the chunks
    started = time.perf_counter()
    seconds, solved = estimate(problem, cores)
    if resume:
        from granforce.io.enumerate_progress import EnumerationProgress

        store = EnumerationProgress.reopen(table, text, str(config))
        scenes = enumeration_scenes(problem)
        from granforce.design.exhaustive import solving_order

        have = sum((store.solved(c).count if store.solved(c) is not None else 0) for c in range(len(scenes)))
        need = sum(solving_order(scenes[c])[0].size for c in range(len(scenes)) if ENUMERATION_ORDER[c] in solved)
        seconds *= max(0.0, 1.0 - have / max(1, need))
    if seconds > max_minutes * 60:
        raise UserError(f"{config}: 2^{problem.n} patterns in {len(solved)} cases would take about "
                        f"{human_duration(seconds)} on {cores} cores (limit --max-minutes {max_minutes:g})")
    say = (lambda *a: None) if quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
    say(f"{1 << problem.n:,} patterns, cases {', '.join(solved)} solved ({ENUMERATION_ORDER[2]} read off "
        f"{ENUMERATION_ORDER[1]} where mirror images), about {human_duration(seconds)} on {cores} cores")
    last = [0.0]

    def progress(done, total):
        if time.perf_counter() - last[0] > 30 or done == total:
            last[0] = time.perf_counter()
            say(f"  {done:,} / {total:,} of a case, {time.perf_counter() - started:.0f} s")

    tables, store = case_tables(problem, table, text, resume, progress, chunk, overwrite)
    solve_seconds = time.perf_counter() - started
    cert = certify_gates(problem, tables)
    summary = {"config": str(config), "units": "k_soft D^2",
               "scene": f"{problem.n} disks, rows {list(problem.scene.rows)}, top load {problem.scene.load:g}",
               "inputs": {"particles": [p + 1 for p in problem.inputs.particles], "encoding": "press",
                          "off": problem.inputs.off, "on": problem.inputs.on},
               "cases": {c: {"f_in": problem.scenes[c].f_in, "solved": int(tables[c].solved),
                             "read_off": "10" if c == "01" and not tables[c].solved else None,
                             "usable": int(tables[c].converged.sum()), "doubt": int(tables[c].flagged.sum()),
                             "multistable": int(tables[c].multistable.sum())} for c in problem.cases},
               "solves": int(sum(t.solved for t in tables.values())), "estimate_seconds": round(seconds, 1),
               "solve_seconds": round(solve_seconds, 1), "threads": cores, **cert}
    summary.update(searches(cfg, problem, summary, seeds, evaluations, say=say, gradient_evaluations=gradient_evaluations))
    summary["seconds"] = round(time.perf_counter() - started, 1)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    if store is not None:
        store.remove()
    return summary


def rerun_searches(config, out: Path, seeds, evaluations: int, resume: bool = False) -> dict:
    """The searches of a finished certification (OUT/summary.json) run again and stored in it,
    each gate's as it ends; ``resume`` keeps the searches a killed rerun had stored."""
    path = Path(out) / "summary.json"
    if not path.is_file():
        raise UserError(f"{path}: no certification to search to (run it first, without --searches)")
    summary = json.loads(path.read_text())
    cfg, _, problem = load_problem(config)
    done = {name: summary.get(name, {}) for name in SEARCHES} if resume else None
    for name in SEARCHES:
        summary.pop(name, None)
    started = time.perf_counter()

    def keep(found):
        summary.update(found)
        summary["search_seconds"] = round(time.perf_counter() - started, 1)
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(summary, indent=1))
        tmp.replace(path)

    keep(searches(cfg, problem, summary, seeds, evaluations, say=lambda msg: print(msg, file=sys.stderr, flush=True),
                  done=done, on_result=keep))
    return summary


def search_only(config, seeds, evaluations: int, particles=None, gates=GATES, population: Optional[int] = None) -> dict:
    """AFPO alone (no enumeration): every gate at every bottom disk (or ``particles``, 1-based),
    the best margin found, its pattern re-solved by md (a margin > 0 there is a gate the scene
    makes; a margin <= 0 proves nothing). ``population``: instead of afpo.population."""
    from granforce.design.exhaustive import index_of
    from granforce.genome import parse_genome

    cfg, _, problem = load_problem(config)
    if population:
        cfg = cfg.model_copy(update={"afpo": cfg.afpo.model_copy(update={"population": int(population)})})
    scene = problem.scene
    bottom = np.arange(scene.n_bottom) if scene.bottom is None else np.asarray(scene.bottom)
    chosen = [int(p) + 1 for p in bottom] if particles is None else list(particles)
    out = {}
    for gate in gates:
        out[gate] = {}
        for p in chosen:
            a = afpo_to_optimum(cfg, problem, gate, p, None, seeds, evaluations)
            top = max(a["seeds"], key=lambda r: r["best"])
            f, ok = md_outputs(problem, np.array([index_of(parse_genome(top["genome"], problem.n))]))
            column = bottom_column(problem, p - 1)
            a["best"] = {"genome": top["genome"], "margin": top["best"],
                         "md_margin": float(gate_value("margin", truth_table(gate, problem.cases), f[0, :, column]))
                         if ok[0] else None,
                         "outputs": {c: float(f[0, k, column]) for k, c in enumerate(problem.cases)}}
            out[gate][str(p)] = a
    return out


def bottom_column(problem, particle: int) -> int:
    from granforce.design.problems.pattern_gate import bottom_position

    return bottom_position(problem.scene, particle)


def markdown(summary: dict) -> str:
    """docs/gates.md's certified tables from a summary.json: every gate's md-certified best margin
    at each bottom disk (k_soft D^2; the mirror disks are equal), and each search's seeds to
    the gate's optimum."""
    disks = sorted(next(iter(summary["gates"].values()))["outputs"], key=int)
    half = disks[:(len(disks) + 1) // 2]
    lines = ["| gate | " + " | ".join(f"disk {d}" for d in half) + " | best pattern (disk) | made by the scene |",
             "|---|" + "---|" * (len(half) + 2)]
    for gate, g in summary["gates"].items():
        cells = []
        for d in half:
            o = g["outputs"][d]
            mark = "**" if int(d) == g["best"]["particle"] or str(len(disks) + 1 - int(d)) == str(g["best"]["particle"]) else ""
            cells.append(f"{mark}{o['margin']:.4e}{mark} ({o['positive']:,} > 0)")
        lines.append(f"| {gate} | " + " | ".join(cells) + f" | `{g['best']['genome']}` ({g['best']['particle']}) | "
                     + ("yes" if g["possible"] else "**no**: margin <= 0 for every pattern at every disk") + " |")
    present = [(name, title) for name, title in SEARCH_TITLES if isinstance(summary.get(name), dict)]
    lines += ["", "| gate | optimum | " + " | ".join(title for _, title in present) + " |",
              "|---|---|" + "---|" * len(present)]
    for gate in summary["gates"]:
        cells = []
        for name, _ in present:
            a = summary[name].get(gate)
            if a is None:
                cells.append("n/a" if name.endswith("_mirror") else "-")
                continue
            steps = ", ".join("-" if r["evaluations_to_optimum"] is None else f"{r['evaluations_to_optimum']:,}"
                              for r in a["seeds"])
            cells.append(f"{a['reached']}/{len(a['seeds'])} ({a['evaluations']:,}): {steps}")
        lines.append(f"| {gate} | {summary['gates'][gate]['best']['margin']:.4e} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _seeds(text: str) -> list[int]:
    out = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m granforce.pipeline.gates_certify",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("config")
    ap.add_argument("--out", default="runs/gates_certify", help="folder of summary.json and the progress of the solves")
    ap.add_argument("--resume", action="store_true", help="continue the solves kept in OUT/enumerate.h5.progress")
    ap.add_argument("--overwrite", action="store_true", help="start over, throwing away kept solves")
    ap.add_argument("--max-minutes", type=float, default=60.0, help="refuse when the estimate exceeds this")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--seeds", default="1-5", help="AFPO seeds run to each certified optimum")
    ap.add_argument("--evaluations", type=int, default=2000, help="AFPO's budget a seed, in patterns")
    ap.add_argument("--genome", help="simulate this pattern in every case instead (JSON)")
    ap.add_argument("--search-only", action="store_true", help="AFPO alone at every gate and bottom disk (JSON)")
    ap.add_argument("--particles", default=None, help="--search-only: these bottom disks only, e.g. 1-3")
    ap.add_argument("--gates", default=",".join(GATES), help="--search-only: these gates only, e.g. NAND,NOR")
    ap.add_argument("--population", type=int, default=None, help="--search-only: instead of afpo.population")
    ap.add_argument("--name", default="search.json", help="--search-only: the file written in OUT")
    ap.add_argument("--table", action="store_true", help="print docs/gates.md's tables of OUT/summary.json")
    ap.add_argument("--searches", action="store_true",
                    help="run the searches to OUT/summary.json's certified optima again (no enumeration) and store them")
    a = ap.parse_args(argv)
    try:
        if a.table:
            print(markdown(json.loads((Path(a.out) / "summary.json").read_text())))
        elif a.searches:
            rerun_searches(a.config, Path(a.out), _seeds(a.seeds), a.evaluations, a.resume)
        elif a.genome:
            _, _, problem = load_problem(a.config)
            print(json.dumps(simulate(problem, a.genome), indent=1))
        elif a.search_only:
            gates = [g.strip() for g in a.gates.split(",")]
            if not set(gates) <= set(GATES):
                raise UserError(f"--gates {a.gates}: name some of {', '.join(GATES)}")
            found = search_only(a.config, _seeds(a.seeds), a.evaluations, a.particles and _seeds(a.particles), gates,
                                a.population)
            if a.out:
                Path(a.out).mkdir(parents=True, exist_ok=True)
                (Path(a.out) / a.name).write_text(json.dumps(found, indent=1))
            print(json.dumps({g: {p: v["best"] for p, v in per.items()} for g, per in found.items()}, indent=1))
        else:
            s = run(a.config, Path(a.out), a.resume, a.overwrite, a.max_minutes, a.threads, _seeds(a.seeds),
                    a.evaluations)
            print(json.dumps({g: s["gates"][g]["best"] for g in GATES} | {"impossible": s["impossible"]}, indent=1))
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"interrupted; the solved chunks are kept in {a.out}/enumerate.h5.progress: continue with --resume",
              file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
