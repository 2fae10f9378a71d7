"""``granforce evolve --algorithm gradient``: the seeds one after another, a progress bar in
evaluations, the summary table or JSON (granforce.pipeline.gradient_run does the work)."""
from __future__ import annotations

import shlex

from granforce.cli.common import check_new_output, emit_json
from granforce.cli.runs import print_runs, progress_bar
from granforce.errors import Interrupted, UserError
from granforce.io.run_h5 import check_resumable
from granforce.pipeline.seeds import parse_seeds, seed_path, stop_between_generations


def gradient_cmd(cfg, text, config, seed, seeds, out, overwrite, resume, jobs, threads, json_out, evaluations,
                 afpo_only) -> None:
    from granforce.pipeline.gradient_run import (budget_of, check_gradient_file, design, gradient_problem,
                                                 start_pattern)

    if afpo_only:
        budget = any(o in ("--population", "--generations") for o in afpo_only)
        raise UserError(f"{', '.join(afpo_only)}: AFPO's option{'s' if len(afpo_only) > 1 else ''}, not "
                        f"--algorithm gradient's" + ("; its budget is --evaluations" if budget else ""))
    if jobs > 1:
        raise UserError("--jobs runs AFPO seeds side by side; gradient seeds run one after another (drop --jobs)")
    if seed is not None and seeds is not None:
        raise UserError("give --seed or --seeds, not both")
    if resume and out is None:
        raise UserError("--resume needs --out RUN.h5 (the file to continue)")
    if resume and overwrite:
        raise UserError("give --resume or --overwrite, not both")
    prob = gradient_problem(cfg, threads, str(config))   # refuses what the adjoint cannot do, before any file
    budget = budget_of(cfg, evaluations)
    start_pattern(cfg.gradient.start, prob.n, prob.constraints)
    seed_list = parse_seeds(seeds) if seeds is not None else [cfg.afpo.seed if seed is None else seed]
    paths = [seed_path(out, s, len(seed_list) > 1) for s in seed_list]
    if out is not None and len({str(p) for p in paths}) != len(paths):
        raise UserError(f"--out {out}: several seeds would write the same file")
    for s, p in zip(seed_list, paths):
        if p is None:
            continue
        if resume:
            check_resumable(p, "evolve", text, s)
            check_gradient_file(p, evaluations)
        else:
            check_new_output(p, overwrite)
    bar = None if json_out else progress_bar("eval", "current")
    results = []
    try:
        if bar is not None:
            bar.start()
        for s, p in zip(seed_list, paths):
            task = None if bar is None else bar.add_task(f"seed {s}", total=budget, best="-", mean="-", rate="-")

            with stop_between_generations() as stop_if_asked:
                def cb(pr, task=task):
                    if bar is not None:
                        rate = pr.solves_now / pr.seconds if pr.seconds > 0 else 0.0
                        bar.update(task, completed=pr.evaluations, total=pr.generations, best=f"{pr.best:.6f}",
                                   mean=f"{pr.mean:.6f}", rate=f"{rate:,.0f}")
                    stop_if_asked()

                results.append(design(cfg, text, s, p, evaluations, resume, overwrite, cb, threads))
    except KeyboardInterrupt:
        if bar is not None:
            bar.stop()
            bar = None
        raise Interrupted(_interrupted(config, seed_list, paths, evaluations, threads, len(results))) from None
    finally:
        if bar is not None:
            bar.stop()
    if json_out:
        payload = [r.to_json() for r in results]
        emit_json(payload[0] if len(payload) == 1 else {"runs": payload})
        return
    print_runs(results, [])


def _interrupted(config, seed_list, paths, evaluations, threads, finished) -> str:
    if paths[0] is None:
        return "interrupted; nothing was kept (no --out run file)"
    stopped = seed_list[finished]
    cmd = ["granforce", "evolve", str(config), "--algorithm", "gradient", "--seed", str(stopped)]
    for flag, value in (("--evaluations", evaluations), ("--threads", threads)):
        if value is not None:
            cmd += [flag, str(value)]
    cmd += ["--out", str(paths[finished]), "--resume"]
    rest = seed_list[finished + 1:]
    tail = f"; seeds {', '.join(map(str, rest))} not started" if rest else ""
    return f"interrupted; {paths[finished]} keeps its complete steps{tail}. Continue with: {shlex.join(cmd)}"
