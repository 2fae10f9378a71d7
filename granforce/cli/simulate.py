"""granforce simulate: the static force network of one or many soft/stiff patterns
(granforce.pipeline.simulate does the work)."""
from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.table import Table

from granforce.cli.app import app
from granforce.cli.common import (check_new_output, emit_json, err_console, numbered_genomes, out_console,
                                  resolve_genome_arg)
from granforce.cli.simulate_ramp import check_friction_run, ramp_progress, simulate_ramp
from granforce.errors import Interrupted, UserError
from granforce.genome import genome_to_str


def genome_rows(genome: Optional[str], genomes: Optional[Path], n: int) -> np.ndarray:
    """(g, n) uint8: the --genome, or every genome of the --genomes file. A file of plain
    n-character 0/1 lines is read in one vectorised pass; any other (a named packing, a bad
    line) goes line by line, so that its error names the line."""
    if genome is not None:
        return _bits(resolve_genome_arg(genome, n))[None, :]
    numbered = numbered_genomes(genomes)
    texts = [g for _, g in numbered]
    if all(len(t) == n for t in texts):
        try:
            buf = "".join(texts).encode("ascii")
        except UnicodeEncodeError:
            buf = None
        if buf is not None:
            bits = (np.frombuffer(buf, np.uint8) - np.uint8(48)).reshape(len(texts), n)
            if (bits <= 1).all():
                return bits
    return np.stack([_bits(resolve_genome_arg(g, n, what=f"{genomes}: line {i}: genome")) for i, g in numbered])


def _bits(text: str) -> np.ndarray:
    return np.frombuffer(text.encode("ascii"), np.uint8) - np.uint8(48)


@app.command("simulate")
def simulate_cmd(
    config: Path = typer.Argument(..., help="YAML case definition."),
    genome: Optional[str] = typer.Option(None, "--genome", help="One genome (23 bits, 1 = stiff) or a name: C*, C1*, C1*m, C2*."),
    genomes: Optional[Path] = typer.Option(None, "--genomes", help="File: one genome per line, or a CSV with a 'genome' column."),
    out: Optional[Path] = typer.Option(None, "--out", help="HDF5 output file."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing output file."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG of the packing and its force network (single genome)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
    threads: Optional[int] = typer.Option(None, "--threads", min=1, help="Numba threads (default: all cores)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Run the genome batches on a Dask cluster: tcp://HOST:PORT."),
    stiffness: Optional[str] = typer.Option(None, "--stiffness", help="A continuous design (docs/gates.md): each "
                                            "particle's k in k_soft, 'k1 k2 ... kN'."),
    expansion: Optional[str] = typer.Option(None, "--expansion", help="A continuous design: each particle's "
                                            "expansion e (diameter D (1 + e)), 'e1 ... eN'."),
):
    """Solve the static force network of each genome and report F_o,p / F_i and the objectives."""
    from granforce.config import load_config
    from granforce.config.build import refuse_unused_keys
    from granforce.pipeline.simulate import simulate_batch, simulate_sweep

    cfg, text = load_config(config)
    if cfg.is_static_gate or cfg.scene.is_composed or stiffness is not None or expansion is not None:
        from granforce.cli.gates import simulate_static_cmd

        return simulate_static_cmd(config, cfg, genome, genomes, stiffness, expansion, json_out,
                                   {"--out": out, "--plot": plot, "--threads": threads, "--scheduler": scheduler})
    n = cfg.scene.n_particles
    if (genome is None) == (genomes is None):
        raise UserError("give exactly one of --genome BITS or --genomes FILE")
    rows = genome_rows(genome, genomes, n)
    sweeping = len(cfg.scene.loads()) > 1
    refuse_unused_keys(cfg, "simulate of a friction scene" if cfg.scene.friction is not None
                       else "simulate's load sweep" if sweeping else "simulate", config)
    if sweeping and len(rows) != 1 and cfg.scene.friction is None:
        raise UserError(f"{config}: a load sweep (scene.load with start/stop/count) takes a single --genome")
    if plot is not None and len(rows) != 1:
        raise UserError("--plot draws a single genome; pass --genome")
    if scheduler is not None and (sweeping or cfg.scene.friction is not None):
        raise UserError(f"--scheduler {scheduler}: runs batches of genomes (--genomes at one load), not a "
                        f"{'ramp' if cfg.scene.friction is not None else 'load sweep'}")
    out = check_new_output(out, overwrite)
    plot = check_new_output(plot, overwrite, figure=True)
    if cfg.scene.friction is not None:
        _simulate_friction(config, cfg, text, rows, out, plot, json_out)
        return
    if sweeping:
        summary = simulate_sweep(cfg, genome_to_str(rows[0]), threads, source=config)
    else:
        done = [0]
        try:
            with _batch_progress(len(rows), quiet=json_out) as show:
                def progress(k, total):
                    done[0] = k
                    show(k)

                summary = simulate_batch(cfg, rows, threads, scheduler, with_contacts=out is not None,
                                         progress=progress, source=config)
        except KeyboardInterrupt:
            raise Interrupted(f"interrupted after {done[0]:,} of {len(rows):,} genomes; nothing was written"
                              + (f" to {out}" if out is not None else "")) from None
    if out is not None:
        summary.write(out, text)
    if plot is not None:
        summary.draw(plot)
    payload = summary.to_json()
    if json_out:
        emit_json(payload)
    elif sweeping:
        _print_sweep(summary)
    elif len(summary.run.result) == 1:
        _print_one(summary.run, summary.cases)
    else:
        _print_many(summary.run, payload)


def _simulate_friction(config, cfg, text: str, rows: np.ndarray, out, plot, json_out: bool) -> None:
    """A friction scene's ramp (granforce.cli.simulate_ramp), or with scene.ensemble the ramp on
    every draw, each reported and their spread."""
    from granforce.pipeline.simulate import simulate_ensemble

    if cfg.scene.ensemble is None:
        simulate_ramp(config, cfg, text, rows, out, plot, json_out)
        return
    size = cfg.scene.ensemble.size
    check_friction_run(config, cfg, rows)
    for flag, path in (("--out", out), ("--plot", plot)):
        if path is not None:
            raise UserError(f"{flag} {path}: writes one ramp, and scene.ensemble of {config} runs {size}; "
                            "read them with --json, or drop scene.ensemble to write one")
    steps = len(cfg.scene.loads())
    try:
        with ramp_progress(size * steps, quiet=json_out) as show:
            summary = simulate_ensemble(cfg, genome_to_str(rows[0]), lambda k, total: show(k))
    except KeyboardInterrupt:
        raise Interrupted(f"interrupted during the ramps of the {size} draws of scene.ensemble; nothing was "
                          "written") from None
    payload = summary.to_json()
    if json_out:
        emit_json(payload)
        return
    _print_ensemble(payload)


def _print_ensemble(p: dict) -> None:
    fr, e = p["friction"], p["ensemble"]
    names = list(p["objectives"])
    t = Table(title=f"friction ramp {p['genome']} on {e['size']} draws of polydispersity {e['polydispersity']:g}  "
                    f"mu {fr['mu']:g}  mu_wall {fr['mu_wall']:g}  {fr['tangential']}")
    for col in ("seed", "steps converged", "first rearranged", *names):
        t.add_column(col, justify="right")
    for d, draw in enumerate(p["draws"]):
        values = [p["objectives"][k].get("draws", [p["objectives"][k]["value"]] * e["size"])[d] for k in names]
        t.add_row(str(draw["seed"]), f"{draw['n_converged']}/{p['n']}",
                  "never" if draw["first_rearranged"] is None else f"{draw['first_rearranged']:g}",
                  *("-" if v is None else f"{v:.5f}" for v in values))
    out_console.print(t)
    spread = p["spread"]
    s = Table(title="F_o,p / F_i over the draws: mean ± std")
    s.add_column("F_i/(k D^2)", justify="right")
    s.add_column("draws", justify="right")
    width = len(next((m for m in spread["mean"] if m is not None), []))
    for k in range(width):
        s.add_column(f"F_o,{k + 1}/F_i", justify="right")
    for step, load in enumerate(p["loads"]):
        mean, std = spread["mean"][step], spread["std"][step]
        s.add_row(f"{load:.4g}", str(spread["n_draws"][step]),
                  *(["-"] * width if mean is None else [f"{m:.5f} ± {v:.5f}" for m, v in zip(mean, std)]))
    out_console.print(s)
    for name, o in p["objectives"].items():
        if "over" in o:
            out_console.print(f"{name} ({o['over']} over the draws): "
                              + (f"{o['value']:.6f}" if o["value"] is not None else f"no value: {o['reason']}"))
    out_console.print(f"{p['md_steps']:,} md steps in {p['seconds']:.2f} s")


@contextlib.contextmanager
def _batch_progress(total: int, quiet: bool):
    """A progress bar on stderr for batches of more than one chunk."""
    from granforce.design.executor import LOCAL_CHUNK

    if quiet or total <= LOCAL_CHUNK:
        yield lambda done: None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("solving"), BarColumn(), TextColumn("{task.completed:,.0f}/{task.total:,.0f} genomes"),
                  TimeElapsedColumn(), console=err_console) as bar:
        task = bar.add_task("solve", total=total)
        yield lambda done: bar.update(task, completed=done)


def _value(spec, v: float, fmt: str) -> str:
    """A flip or particle count is a whole number; a force ratio gets its digits."""
    if spec.kind in ("flips", "count") and np.isfinite(v):
        return str(int(round(v)))
    return format(v, fmt)


def _print_one(run, cases) -> None:
    from granforce.pipeline.simulate import bound_limit

    r = run.result
    t = Table(title=f"granforce simulate  {genome_to_str(r.genomes[0])}")
    t.add_column("quantity")
    t.add_column("value", justify="right")
    for p, v in enumerate(r.forces[0]):
        t.add_row(f"F_o,{p + 1} / F_i", f"{v:.10f}")
    for c, s in enumerate(run.specs):
        t.add_row(s.name, _value(s, run.objectives[0, c], ".10f"))
    loads = run.case_loads(0)
    top = np.argsort(-loads.contact_max[0])[:3]
    t.add_row("most loaded (contact_max / F_i)", ", ".join(f"{p + 1}: {loads.contact_max[0, p]:.4f}" for p in top))
    for c, (spec, lo, hi) in enumerate(run.bounds or []):
        v = run.bound_values[0, c]
        if bound_limit(hi) is None and spec.kind == "power" and not np.isfinite(lo):   # the holdability bound
            t.add_row(spec.name, "no: the heaters cannot hold it" if v == np.inf else f"yes, with {v:.4g} W")
            continue
        t.add_row(f"bound {spec.name} in [{lo:g}, {hi:g}]", f"{v:.6g}")
    if run.constrained:
        t.add_row("feasible", _feasibility(run))
    if cases:
        for c, name in enumerate(cases[1:], start=1):
            rc = run.results[c]
            t.add_row(f"case {name}: F_o,p / F_i", " ".join(f"{v:.5f}" for v in rc.forces[0]))
    # a state past the contact law's range converged, but is no value: say which
    state = "converged" if run.converged[0] or run.past_law[0] else f"NOT converged: {run.reason(0)}"
    t.add_row("state", f"{state}, {'stable' if r.stable[0] else 'not stable'}"
              + (", multistable" if r.multistable[0] else ""))
    t.add_row("residual / F_i", f"{r.residual[0]:.1e}")
    t.add_row("largest overlap / D", f"{run.overlap_max[0]:.4f}")
    if len(run.rattlers):
        t.add_row("rattlers", ", ".join(str(p + 1) for p in run.rattlers))
    out_console.print(t)
    if run.past_law[0]:
        out_console.print(f"WARNING: {run.reason(0)}; not a value: searches leave it out")


def _print_many(run, payload: dict) -> None:
    r, conv, wall = run.result, run.converged, payload["seconds"]
    t = Table(title=f"granforce simulate  {len(r)} genomes in {wall:.2f} s ({len(r) / max(wall, 1e-9):,.0f} solves/s)")
    t.add_column("objective")
    for col in ("min", "mean", "max", "best genome"):
        t.add_column(col, justify="right")
    for c, s in enumerate(run.specs):
        v = np.where(conv, run.objectives[:, c], np.nan)
        if np.all(np.isnan(v)):
            continue
        best = int(np.nanargmax(v) if s.maximize else np.nanargmin(v))
        t.add_row(s.name, _value(s, np.nanmin(v), ".6f"), f"{np.nanmean(v):.6f}", _value(s, np.nanmax(v), ".6f"),
                  genome_to_str(r.genomes[best]))
    out_console.print(t)
    out_console.print(
        f"converged {payload['n_converged']}/{payload['n']}, not stable {payload['n_unstable']}, "
        f"multistable {payload['n_multistable']}, max residual/F_i {payload['max_residual']:.1e}"
    )
    if payload["n_past_contact_law"]:
        from granforce.dem.solve import OVERLAP_BOUND

        out_console.print(f"WARNING: {payload['n_past_contact_law']} converged states overlap past the Hertz law's "
                          f"range ({OVERLAP_BOUND:g} D; docs/solver.md): not values, not counted as converged")
    if run.constrained:
        out_console.print(f"feasible {payload['n_feasible']}/{payload['n']} (constraints.fixed and bounds)")


def _feasibility(run) -> str:
    """yes, or no with every constraint the single genome breaks."""
    if run.feasible[0]:
        return "yes"
    g = run.result.genomes[0]
    why = [f"particle {p + 1} is fixed {'stiff' if bit else 'soft'}" for p, bit in sorted(run.fixed.items())
           if g[p] != bit]
    why += [f"{spec.name} outside [{lo:g}, {hi:g}]" for c, (spec, lo, hi) in enumerate(run.bounds or [])
            if not lo <= run.bound_values[0, c] <= hi]
    if not run.converged[0]:
        why.append(run.reason(0) if run.past_law[0] else "not converged")
    return "no: " + "; ".join(why)


def _print_sweep(summary) -> None:
    from granforce.dem.solve import OVERLAP_BOUND

    sweep, values = summary.sweep, summary.objective_values()
    t = Table(title=f"load sweep {sweep.genome}")
    t.add_column("F_i/(k D^2)", justify="right")
    for p in range(sweep.forces.shape[1]):
        t.add_column(f"F_o,{p + 1}/F_i", justify="right")
    for name in values:
        t.add_column(name, justify="right")
    t.add_column("overlap/D", justify="right")
    t.add_column("network")
    for s in range(len(sweep.loads)):
        t.add_row(f"{sweep.loads[s]:.4g}", *[f"{v:.5f}" for v in sweep.forces[s]],
                  *[f"{v[s]:.5f}" for v in values.values()],
                  f"{sweep.overlap_max[s]:.3f}" + (" !" if sweep.overlap_max[s] > OVERLAP_BOUND else ""),
                  "changed" if sweep.network_changed[s] else ("" if sweep.converged[s] else "NOT converged"))
    out_console.print(t)
    past = int((sweep.overlap_max > OVERLAP_BOUND).sum())
    if past:
        out_console.print(f"WARNING: ! marks {past} of {len(sweep.loads)} steps whose largest overlap is past the "
                          f"Hertz law's range ({OVERLAP_BOUND:g} D; docs/solver.md): the model's values, not the "
                          "contact law's physics")
