"""``granforce simulate`` on a friction scene: the experiment's load ramp (granforce.dem.friction.ramp),
or with load_cases each case's ramp to its own top load and presses."""
from __future__ import annotations

import contextlib
import time

import numpy as np

from granforce.cli.common import emit_json, err_console, out_console
from granforce.errors import UserError


def check_friction_run(config, cfg, rows: np.ndarray) -> None:
    """What a friction scene's simulate refuses, with or without an ensemble."""
    if len(rows) != 1:
        raise UserError(f"{config}: a friction scene (scene.friction) takes a single --genome: its states follow "
                        "the load path")
    if "method" in cfg.solver.model_fields_set and cfg.solver.method != "md":
        raise UserError(f"{config}: key 'solver.method': a friction scene is relaxed by md (its states depend on "
                        f"the path), got {cfg.solver.method!r}")


def simulate_ramp(config, cfg, text: str, rows: np.ndarray, out, plot, json_out: bool) -> None:
    from granforce.config import scene_from_config
    from granforce.genome import genome_to_str
    from granforce.dem.friction.ramp import frictional_ramp

    check_friction_run(config, cfg, rows)
    if cfg.load_cases:
        _simulate_cases(config, cfg, genome_to_str(rows[0]), out, plot, json_out)
        return
    scene = scene_from_config(cfg)
    friction = cfg.scene.friction.law()
    genome = genome_to_str(rows[0])
    loads = cfg.scene.loads()
    t0 = time.perf_counter()
    done = [0]
    try:
        with ramp_progress(len(loads), quiet=json_out) as show:
            def progress(k, total):
                done[0] = k
                show(k)

            ramp = frictional_ramp(scene, genome, friction, loads, cfg.scene.ramp_steps, cfg.solver.tol,
                                   cfg.solver.max_steps, progress, solver=cfg.scene.ramp_solver)
    except KeyboardInterrupt:
        from granforce.errors import Interrupted

        raise Interrupted(f"interrupted during the ramp, after {done[0]} of {len(loads)} load steps; nothing was "
                          "written" + (f" to {out}" if out is not None else "")) from None
    wall = time.perf_counter() - t0
    if out is not None:
        from granforce.io.simulate_h5 import write_ramp

        write_ramp(out, ramp, cfg, text)
    if plot is not None:
        from granforce.plots.packing import ramp_figure

        ramp_figure(plot, ramp, cfg.scene.units)
    _report(ramp, cfg, json_out, wall)


@contextlib.contextmanager
def ramp_progress(total: int, quiet: bool):
    """A progress bar on stderr over the ramp's load steps, as ``simulate`` shows a batch's
    genomes (rich: redrawn in place on a terminal; through a pipe or into a log, its last state
    once, on a line of its own, when the ramp ends or is interrupted). ``show(done)`` moves it."""
    if quiet or total <= 1:
        yield lambda done: None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("ramp"), BarColumn(), TextColumn("{task.completed:.0f}/{task.total:.0f} load steps"),
                  TimeElapsedColumn(), console=err_console) as bar:
        task = bar.add_task("ramp", total=total)
        yield lambda done: bar.update(task, completed=done)


def _simulate_cases(config, cfg, genome: str, out, plot, json_out: bool) -> None:
    """Each load case's ramp from the sweep's start to its own top load and presses
    (granforce.pipeline.simulate.simulate_friction_cases), reported under its name."""
    from granforce.pipeline.simulate import simulate_friction_cases

    for flag, path in (("--out", out), ("--plot", plot)):
        if path is not None:
            raise UserError(f"{flag} {path}: writes one ramp, and the load_cases of {config} are "
                            f"{len(cfg.load_cases)}; read them with --json, or drop load_cases to write the ramp")
    total = len(cfg.load_cases) * len(cfg.scene.loads())
    done = [0]
    try:
        with ramp_progress(total, quiet=json_out) as show:
            def progress(k, _):
                done[0] = k
                show(k)

            summary = simulate_friction_cases(cfg, genome, progress)
    except KeyboardInterrupt:
        from granforce.errors import Interrupted

        raise Interrupted(f"interrupted during the load cases' ramps, after {done[0]} of {total} load steps") from None
    payload = summary.to_json()
    if json_out:
        emit_json(payload)
        return
    for name, ramp in zip(summary.names, summary.ramps):
        _print_ramp(ramp, cfg, payload["cases"][name], f"case {name}: ")
    for name, o in payload.get("objectives", {}).items():
        out_console.print(f"{name}: " + (f"{o['value']:.6g}" if o["value"] is not None else f"no value: {o['reason']}"))
    out_console.print(f"{len(summary.names)} cases in {summary.seconds:.2f} s")


def _report(ramp, cfg, json_out: bool, wall: float) -> None:
    from granforce.pipeline.simulate import ramp_json, ramp_tail_json

    fr = ramp.friction
    payload = {
        "genome": ramp.genome,
        "friction": {"mu": fr.mu, "mu_wall": fr.mu_wall, "tangential": fr.tangential, "kt_ratio": fr.kt_ratio},
        "ramp_steps": int(cfg.scene.ramp_steps),
        **ramp_json(ramp),
        "seconds": wall,
        "ramp_solver": cfg.scene.ramp_solver,
        **ramp_tail_json(ramp),
    }
    if cfg.objectives:
        from granforce.pipeline.simulate import ramp_objectives, ramp_specs

        payload["objectives"] = ramp_objectives(ramp_specs(cfg), ramp.genome, [ramp], over_draws=False)
    if json_out:
        emit_json(payload)
        return
    _print_ramp(ramp, cfg, payload, "", wall)
    for name, o in payload.get("objectives", {}).items():
        out_console.print(f"{name}: " + (f"{o['value']:.6g}" if o["value"] is not None else f"no value: {o['reason']}"))


def _print_ramp(ramp, cfg, payload: dict, case: str, wall: float | None = None) -> None:
    """One ramp's table and its summary lines (``case``: the load case's name, as a prefix)."""
    from rich.table import Table

    fr = ramp.friction
    broken = np.flatnonzero(~ramp.converged)
    t = Table(title=f"{case}friction ramp {ramp.genome}  mu {fr.mu:g}  mu_wall {fr.mu_wall:g}  {fr.tangential}")
    t.add_column("F_i/(k D^2)", justify="right")
    for p in range(ramp.forces.shape[1]):
        t.add_column(f"F_o,{p + 1}/F_i", justify="right")
    t.add_column("top wall (D)", justify="right")
    t.add_column("sliding", justify="right")
    t.add_column("state")
    f_in = ramp.loads if ramp.f_in is None else ramp.f_in
    for s in range(len(ramp.loads)):
        if not ramp.converged[s]:
            t.add_row(f"{f_in[s]:.4g}", *["-"] * ramp.forces.shape[1], "-", "-",
                      "NOT converged" if ramp.status[s] >= 0 else "not reached")
            continue
        t.add_row(f"{f_in[s]:.4g}", *[f"{v:.5f}" for v in ramp.forces[s]], f"{ramp.top[s]:.5f}",
                  str(ramp.sliding[s]), "rearranged" if ramp.rearranged[s] else "")
    out_console.print(t)
    hit = np.flatnonzero(ramp.rearranged & ramp.converged)
    first = float(f_in[hit[0]]) if hit.size else None
    out_console.print(f"{payload['n_converged']}/{payload['n']} steps converged to {cfg.solver.tol:g} F_i; "
                      + (f"first rearranged at F_i = {first:g}" if first is not None else "no rearrangement")
                      + f"; {payload['md_steps']:,} md steps"
                      + (f" ({int(ramp.quasistatic.sum())} steps by the quasi-static increment)"
                         if ramp.quasistatic is not None else "")
                      + (f" in {wall:.2f} s" if wall is not None else ""))
    if broken.size:
        out_console.print(f"step {broken[0] + 1} (F_i = {f_in[broken[0]]:g}) did not converge: "
                          f"{ramp.reason(int(broken[0]))}, residual {ramp.residual[broken[0]]:.3g} F_i; "
                          "the steps after it were not run")
