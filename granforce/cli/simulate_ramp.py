"""``granforce simulate`` on a friction scene: the experiment's load ramp (granforce.dem.friction.ramp)."""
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
    if cfg.load_cases:
        raise UserError(f"{config}: load_cases are not supported with scene.friction")
    if "method" in cfg.solver.model_fields_set and cfg.solver.method != "md":
        raise UserError(f"{config}: key 'solver.method': a friction scene is relaxed by md (its states depend on "
                        f"the path), got {cfg.solver.method!r}")


def simulate_ramp(config, cfg, text: str, rows: np.ndarray, out, plot, json_out: bool) -> None:
    from granforce.config import scene_from_config
    from granforce.genome import genome_to_str
    from granforce.dem.friction.ramp import frictional_ramp

    check_friction_run(config, cfg, rows)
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


def _report(ramp, cfg, json_out: bool, wall: float) -> None:
    fr = ramp.friction
    broken = np.flatnonzero(~ramp.converged)
    payload = {
        "genome": ramp.genome,
        "friction": {"mu": fr.mu, "mu_wall": fr.mu_wall, "tangential": fr.tangential, "kt_ratio": fr.kt_ratio},
        "ramp_steps": int(cfg.scene.ramp_steps),
        "n": len(ramp.loads),
        "n_converged": int(ramp.converged.sum()),
        "loads": ramp.loads.tolist(),
        # a step that did not converge has no value: null, with its residual and reason
        "forces": [row.tolist() if ok else None for row, ok in zip(ramp.forces, ramp.converged)],
        "converged": ramp.converged.tolist(),
        "residual": [float(r) if np.isfinite(r) else None for r in ramp.residual],
        "rearranged": ramp.rearranged.tolist(),
        "first_rearranged": ramp.first_rearranged,
        "top": [float(t) if np.isfinite(t) else None for t in ramp.top],
        "sliding": ramp.sliding.tolist(),
        "md_steps": int(ramp.steps.sum()),
        "seconds": wall,
        "ramp_solver": cfg.scene.ramp_solver,
    }
    if ramp.quasistatic is not None:
        # which steps the static increment gave; md took the others (the switch-on and fallbacks)
        payload["quasistatic"] = ramp.quasistatic.tolist()
    if broken.size:
        payload["not_converged"] = {"step": int(broken[0]), "load": float(ramp.loads[broken[0]]),
                                    "reason": ramp.reason(int(broken[0]))}
    if cfg.objectives:
        from granforce.pipeline.simulate import ramp_objectives, ramp_specs

        payload["objectives"] = ramp_objectives(ramp_specs(cfg), ramp.genome, [ramp], over_draws=False)
    if json_out:
        emit_json(payload)
        return
    from rich.table import Table

    t = Table(title=f"friction ramp {ramp.genome}  mu {fr.mu:g}  mu_wall {fr.mu_wall:g}  {fr.tangential}")
    t.add_column("F_i/(k D^2)", justify="right")
    for p in range(ramp.forces.shape[1]):
        t.add_column(f"F_o,{p + 1}/F_i", justify="right")
    t.add_column("top wall (D)", justify="right")
    t.add_column("sliding", justify="right")
    t.add_column("state")
    for s in range(len(ramp.loads)):
        if not ramp.converged[s]:
            t.add_row(f"{ramp.loads[s]:.4g}", *["-"] * ramp.forces.shape[1], "-", "-",
                      "NOT converged" if ramp.status[s] >= 0 else "not reached")
            continue
        t.add_row(f"{ramp.loads[s]:.4g}", *[f"{v:.5f}" for v in ramp.forces[s]], f"{ramp.top[s]:.5f}",
                  str(ramp.sliding[s]), "rearranged" if ramp.rearranged[s] else "")
    out_console.print(t)
    first = ramp.first_rearranged
    out_console.print(f"{payload['n_converged']}/{payload['n']} steps converged to {cfg.solver.tol:g} F_i; "
                      + (f"first rearranged at F_i = {first:g}" if first is not None else "no rearrangement")
                      + f"; {payload['md_steps']:,} md steps"
                      + (f" ({int(ramp.quasistatic.sum())} steps by the quasi-static increment)"
                         if ramp.quasistatic is not None else "")
                      + f" in {wall:.2f} s")
    if broken.size:
        out_console.print(f"step {broken[0] + 1} (F_i = {ramp.loads[broken[0]]:g}) did not converge: "
                          f"{ramp.reason(int(broken[0]))}, residual {ramp.residual[broken[0]]:.3g} F_i; "
                          "the steps after it were not run")
    for name, o in payload.get("objectives", {}).items():
        out_console.print(f"{name}: " + (f"{o['value']:.6g}" if o["value"] is not None else f"no value: {o['reason']}"))
