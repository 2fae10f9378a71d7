"""What ``simulate`` and ``evolve`` do with a static gate config (docs/gates.md); the work is
granforce.pipeline.gates'."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

from rich.table import Table

from granforce.cli.common import check_new_output, emit_json, err_console, out_console
from granforce.errors import Interrupted, UserError


def refuse_flags(given: dict, what: str) -> None:
    """Refuse, in one line, the first flag ``what`` does not use."""
    for flag, value in given.items():
        if value not in (None, False):
            raise UserError(f"{flag}: {what} does not use it")


def simulate_static_cmd(config, cfg, genome, genomes, stiffness, expansion, json_out: bool, unused: dict) -> None:
    """simulate of a static gate's design, or of a composed scene's patterns."""
    if cfg.is_static_gate:
        refuse_flags({"--genome": genome, "--genomes": genomes, **unused}, "simulate of a static gate (docs/gates.md)")
        return simulate_gate_cmd(cfg, stiffness, expansion, json_out)
    if stiffness is not None or expansion is not None:
        raise UserError(f"--{'stiffness' if stiffness is not None else 'expansion'}: a continuous design needs a "
                        f"config with a design section and gate objectives (docs/gates.md); {config} has none")
    from granforce.cli.simulate import genome_rows

    if (genome is None) == (genomes is None):
        raise UserError("give exactly one of --genome BITS or --genomes FILE")
    refuse_flags(unused, "simulate of a composed scene (docs/scenes.md)")
    rows = genome_rows(genome, genomes, cfg.scene.n_particles)
    if cfg.scene.friction is None and len(cfg.scene.loads()) > 1 and len(rows) != 1:
        raise UserError(f"{config}: a load sweep (scene.load with start/stop/count) takes a single --genome")
    simulate_patterns_cmd(cfg, rows, json_out)


def simulate_patterns_cmd(cfg, rows, json_out: bool) -> None:
    from granforce.pipeline.gates import simulate_patterns

    payload = simulate_patterns(cfg, rows)
    if json_out:
        emit_json(payload)
        return
    if "loads" in payload and "results" not in payload:
        return _print_composed_sweep(payload)
    cases = payload.get("cases")
    units = payload["units"] + (", each case's own" if cases and payload["units"] == "F_i" else "")
    t = Table(title=f"granforce simulate  {payload['scene']}  (floor forces in {units})")
    t.add_column("genome")
    if cases:
        t.add_column("case")
    for p in payload["bottom"]:
        t.add_column(f"F_{p}", justify="right")
    t.add_column("status")
    for r in payload["results"]:
        if not cases:
            t.add_row(r["genome"], *(f"{f:.6g}" for f in r["forces"]), r["status"])
            continue
        for name, c in r["cases"].items():
            t.add_row(r["genome"], name, *(f"{f:.6g}" for f in c["forces"]), c["status"])
    out_console.print(t)


def _print_composed_sweep(payload: dict) -> None:
    t = Table(title=f"load sweep {payload['genome']}  {payload['scene']}  (floor forces over F_i; {payload['path']})")
    t.add_column("F_i", justify="right")
    for p in payload["bottom"]:
        t.add_column(f"F_{p}", justify="right")
    t.add_column("status")
    t.add_column("residual", justify="right")
    for s, load in enumerate(payload["loads"]):
        forces = payload["forces"][s]
        t.add_row(f"{load:.4g}", *(f"{f:.6g}" for f in forces) if forces is not None else ["-"] * len(payload["bottom"]),
                  payload["status"][s] + (" (contacts changed)" if s in payload["network_changed"] else ""),
                  f"{payload['residual'][s]:.1e}" if payload["residual"][s] is not None else "-")
    out_console.print(t)


def simulate_gate_cmd(cfg, stiffness: Optional[str], expansion: Optional[str], json_out: bool) -> None:
    from granforce.pipeline.gates import simulate_gate

    sim = simulate_gate(cfg, stiffness, expansion)
    payload = sim.to_json()
    if json_out:
        emit_json(payload)
        return
    t = Table(title=f"granforce simulate  {payload['scene']}  (forces in {payload['units']})")
    for col in ("case", "output", "status", "residual", "rattlers"):
        t.add_column(col, justify="right")
    for case, c in payload["cases"].items():
        t.add_row(case, f"{c['output']:.6g}", c["status"], f"{c['residual']:.1e}", str(c["rattlers"]))
    out_console.print(t)
    for name, value in payload["objectives"].items():
        note = " (a perfect gate: every off-output zero within the solve's resolution)" if name in payload["perfect"] else ""
        out_console.print(f"{name}: " + ("no value (a case did not solve to a stable state)" if value is None
                                          else f"{value:.6g}") + note)


def evolve_gate_cmd(cfg, text: str, config: Path, seed: Optional[int], seeds: Optional[str], out: Optional[Path],
                    overwrite: bool, resume: bool, json_out: bool, algorithm: str, evaluations: Optional[int],
                    objective: Optional[str], unused: dict) -> None:
    from granforce.io.gates_h5 import read_gate_run
    from granforce.pipeline.gates import check_search

    if not cfg.is_static_gate:
        raise UserError("--objective picks one of a static gate config's objectives (docs/gates.md); "
                        f"{config} searches its patterns' objectives together")
    refuse_flags(unused, "evolve of a static gate (docs/gates.md)")
    check_search(cfg, algorithm, objective, config)
    from granforce.pipeline.seeds import seeds_of

    seed_list = seeds_of(cfg, seed, seeds)
    if len(seed_list) > 1 and out is not None and "{seed}" not in str(out):
        raise UserError(f"--out {out}: with --seeds the name must hold {{seed}}, one run file a seed")
    if resume and out is None:
        raise UserError("--resume needs --out RUN.h5 (the files whose seeds are done)")
    paths = [None if out is None else Path(str(out).replace("{seed}", str(s))) for s in seed_list]
    for p in paths:
        if p is not None and not (resume and p.exists()):
            check_new_output(p, overwrite)
    runs = []
    try:
        for s, p in zip(seed_list, paths):
            if resume and p is not None and p.exists():
                runs.append(read_gate_run(p))
                continue
            runs.append(_one_seed(cfg, text, s, algorithm, objective, evaluations, p, json_out))
    except KeyboardInterrupt:
        raise Interrupted(_interrupted(seed_list, paths)) from None
    if json_out:
        emit_json(runs[0] if len(runs) == 1 else {"runs": runs})
        return
    _print_runs(runs)


def _interrupted(seed_list: list, paths: list) -> str:
    """What a stopped gate search kept: the run files on disk (a seed's file is written whole when
    its run ends, so the first seed without one was in flight)."""
    if paths[0] is None:
        return "interrupted; nothing was kept (no --out run file)"
    written = [s for s, p in zip(seed_list, paths) if p.exists()]
    flight = next(s for s, p in zip(seed_list, paths) if not p.exists()) if len(written) < len(seed_list) else None
    kept = ("no seed's run file is written" if not written else f"seed {written[0]}'s run file is written"
            if len(written) == 1 else f"the run files of seeds {', '.join(map(str, written))} are written")
    where = f" during seed {flight}" if flight is not None else ""
    return f"interrupted{where}; {kept}; continue with the same command and --resume"


def random_gate_cmd(cfg, text: str, config: Path, seed: Optional[int], n: int, out: Optional[Path], overwrite: bool,
                    json_out: bool, unused: dict) -> None:
    refuse_flags(unused, "random-search of a static gate (docs/gates.md)")
    out = check_new_output(out, overwrite)
    seed = cfg.afpo.seed if seed is None else seed
    try:
        run = _one_seed(cfg, text, seed, "random", None, n, out, json_out)
    except KeyboardInterrupt:
        raise Interrupted("interrupted; nothing was written" + (f" ({out} not created)" if out else "")) from None
    if json_out:
        emit_json(run)
        return
    _print_runs([run])


def _one_seed(cfg, text, seed, algorithm, objective, evaluations, path, quiet):
    from granforce.cli.runs import progress_bar
    from granforce.pipeline.gates import run_seed

    if quiet:
        return run_seed(cfg, text, seed, algorithm, objective, evaluations, path)
    bar = progress_bar(unit="designs", second="")
    with bar:
        task = bar.add_task(f"seed {seed} ({algorithm})", total=1, best="-", mean="", rate="-")
        return run_seed(cfg, text, seed, algorithm, objective, evaluations, path,
                        progress=lambda k, total: bar.update(task, completed=k, total=total))


def _print_runs(runs: list) -> None:
    t = Table(title="granforce evolve (static gates)")
    t.add_column("")
    for r in runs:
        t.add_column(f"seed {r['seed']}", justify="right")
    names = list(runs[0]["best"]["objectives"])
    for name in names:
        t.add_row(f"best {name}", *(_fmt(r["best"]["objectives"][name]) for r in runs))
    t.add_row("evaluations to best", *(str(r["evaluations_to_best"]) for r in runs))
    t.add_row("evaluations", *(str(r["evaluations"]) for r in runs))
    t.add_row("perfect gates", *(", ".join(r["best"]["perfect"]) or "-" for r in runs))
    out_console.print(t)
    for r in runs:
        if r.get("out"):
            err_console.print(f"seed {r['seed']}: {r['out']}", markup=False, highlight=False)


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.6g}"
