"""granforce sensitivity: an objective's derivative with respect to every particle's modulus,
by the adjoint of the converged equilibrium (granforce.dem.static.adjoint; a composed scene's,
granforce.design.sensitivity.composed; a friction scene's ramp's last state through its sticking
tangent, granforce.dem.friction.sensitivity)."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.table import Table

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console, resolve_genome_arg
from granforce.dem.solve import solve
from granforce.errors import UserError


def _body(code: int) -> str:
    return {-1: "left wall", -2: "right wall", -3: "bottom wall", -4: "top wall"}.get(code, str(code + 1))


def _objective(config, specs, objective):
    names = [s.name for s in specs]
    if objective is None:
        return specs[0]
    if objective in names:
        return specs[names.index(objective)]
    raise UserError(f"--objective {objective!r}: {config} has objectives {', '.join(names)}")


def _sensitivity(scene, k, q, spec, settings):
    """The paper scene's adjoint, or a composed scene's (its state solved again to hand the adjoint
    its contacts: the same solve, so the same state)."""
    from granforce.dem.scene import Scene

    if isinstance(scene, Scene):
        from granforce.dem.static.adjoint import sensitivity

        return sensitivity(scene, k, q, spec)
    from granforce.dem.composed.static import static_state
    from granforce.design.sensitivity.composed import composed_sensitivity

    return composed_sensitivity(scene, static_state(scene, k, **settings.options()), k, spec)


@app.command("sensitivity")
def sensitivity_cmd(
    config: Path = typer.Argument(..., help="YAML case definition (its objectives; the paper's O0, O1, O2 without)."),
    genome: str = typer.Option(..., "--genome", help="The pattern (1 = stiff) or a name: C*, C1*, C1*m, C2*."),
    objective: Optional[str] = typer.Option(None, "--objective", help="Which objective (default: the config's first)."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG of the packing coloured by dO/dk_p."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing --plot."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
):
    """dO/dk_p for every particle p at the pattern's equilibrium (a friction scene: its ramp's last
    state, through the sticking tangent): one more linear solve."""
    from granforce.config import case_names, case_scenes, load_config, objective_specs, solver_settings
    from granforce.config.build import refuse_unused_keys

    cfg, _ = load_config(config)
    refuse_unused_keys(cfg, "sensitivity", config)
    if cfg.scene.is_vibration:
        raise UserError(f"{config}: sensitivity differentiates a static scene, not a vibration design")
    if cfg.scene.friction is None and len(cfg.scene.loads()) > 1:
        raise UserError(f"{config}: sensitivity works at one load, but scene.load is a sweep (start/stop/count)")
    spec = _objective(config, objective_specs(cfg), objective)
    bits = resolve_genome_arg(genome, cfg.scene.n_particles)
    if cfg.scene.friction is not None and cfg.scene.is_composed:
        return _composed_friction_sensitivity(config, cfg, spec, bits, plot, json_out)
    if cfg.scene.friction is not None:
        return _friction_sensitivity(config, cfg, spec, bits, check_new_output(plot, overwrite, figure=True), json_out)
    if plot is not None and cfg.scene.is_composed:
        raise UserError(f"--plot {plot}: draws the paper solver's state; this scene has {cfg.scene.composed_label} "
                        "(read the derivatives with --json)")
    plot = check_new_output(plot, overwrite, figure=True)
    scene = case_scenes(cfg, composed=True)[spec.case]
    res = solve(scene, [bits], solver_settings(cfg, source=config))
    if not res.converged[0]:
        raise UserError(f"genome {bits}: the simulator did not converge ({res.reason(0)}, residual "
                        f"{res.residual[0]:.2g}); a derivative needs an equilibrium")
    k = scene.stiffness(res.genomes[0]).astype(float)
    s = _sensitivity(scene, k, res.q[0], spec, solver_settings(cfg))
    payload = {
        "genome": bits,
        "objective": spec.name,
        "case": case_names(cfg)[spec.case],
        **_derivatives(s),
        "multistable": bool(res.multistable[0]),
        "k": k.tolist(),
    }
    _emit(payload, s, scene, res.q[0], res.genomes[0], k, spec, bits, plot, json_out)
    if res.multistable[0] and not json_out and not s.reason:
        out_console.print("this pattern has another stable state; the derivative is of the one the protocol reaches")


def _derivatives(s) -> dict:
    return {
        "value": None if not np.isfinite(s.value) else float(s.value),
        "dk": [None if not np.isfinite(v) else float(v) for v in s.dk],
        "reasons": {str(p + 1): why for p, why in sorted(s.reasons.items())},
        "reason": s.reason,
        "near_opening": [[_body(a), _body(b)] for a, b in s.near_opening],
    }


def _friction_sensitivity(config, cfg, spec, bits: str, plot, json_out: bool) -> None:
    """A friction scene: the ramp's last state, differentiated through its sticking tangent
    (granforce.dem.friction.sensitivity); a state with sliding contacts is refused."""
    from granforce.cli.simulate_ramp import check_friction_run
    from granforce.config import scene_from_config
    from granforce.config.build import friction_case_paths
    from granforce.dem.friction.sensitivity import frictional_sensitivity

    check_friction_run(config, cfg, [bits])
    if cfg.scene.ensemble is not None:
        raise UserError(f"{config}: key 'scene.ensemble': sensitivity differentiates one scene's ramp, not an "
                        f"ensemble of {cfg.scene.ensemble.size} draws")
    if spec.kind == "slope":
        raise UserError(f"{config}: objective {spec.name} is a slope of the ramp's forces over F_i {spec.loads[0]:g}-"
                        f"{spec.loads[1]:g}: sensitivity differentiates a force of the ramp's last state (a force "
                        "objective on the bottom wall), not a fit along the path")
    friction = cfg.scene.friction.law()
    if cfg.load_cases:   # the objective's case: its ramp, the presses raised with the load
        scene, paths = friction_case_paths(cfg)
        name, loads, points = paths[spec.case]
        case = {"case": name}
    else:
        scene, loads, points, case = scene_from_config(cfg), cfg.scene.loads(), None, {}
    g = np.frombuffer(bits.encode("ascii"), np.uint8) - np.uint8(48)
    k = scene.stiffness(g).astype(float)
    s = frictional_sensitivity(scene, bits, friction, loads, spec, cfg.scene.ramp_steps, cfg.solver.tol,
                               cfg.solver.max_steps, solver=cfg.scene.ramp_solver, points=points)
    if s.sliding:
        raise UserError(f"genome {bits}: {s.reason}")
    payload = {
        "genome": bits,
        "objective": spec.name,
        "load": float(s.ramp.loads[-1]),
        **case,
        **_derivatives(s),
        "sliding": int(s.sliding),
        "ramp_solver": cfg.scene.ramp_solver,
        "steps": int(s.ramp.loads.size),
        "shift": None if not np.isfinite(s.shift) else s.shift,
        "k": k.tolist(),
    }
    q = s.q if s.q is not None else s.ramp.q[-1]
    _emit(payload, s, scene, q, g, k, spec, bits, plot, json_out)


def _composed_friction_sensitivity(config, cfg, spec, bits: str, plot, json_out: bool) -> None:
    """A composed scene with friction: its relaxation's final state differentiated through its
    sticking tangent (granforce.pipeline.composed.friction.sensitivity_of)."""
    from granforce.cli.simulate_ramp import check_friction_run
    from granforce.config.build import check_composed_ramp_solver
    from granforce.pipeline.composed.friction import sensitivity_of

    check_friction_run(config, cfg, [bits])
    check_composed_ramp_solver(cfg)
    if spec.kind == "slope":
        raise UserError(f"{config}: objective {spec.name} is a slope of the ramp's forces over F_i {spec.loads[0]:g}-"
                        f"{spec.loads[1]:g}: sensitivity differentiates a force of the ramp's last state (a force "
                        "objective on the bottom wall), not a fit along the path")
    if plot is not None:
        raise UserError(f"--plot {plot}: draws the paper solver's state; this scene has {cfg.scene.composed_label} "
                        "(read the derivatives with --json)")
    scene, g, k, run, sens = sensitivity_of(cfg, spec, bits)
    if sens.sliding:
        raise UserError(f"genome {bits}: {sens.reason}")
    payload = {"genome": bits, "objective": spec.name, "load": sens.load, "units": sens.units, **_derivatives(sens),
               "sliding": int(sens.sliding), "md_steps": int(sum(st.md_steps for st in run.stages)), "k": k.tolist()}
    _emit(payload, sens, scene, None, g, k, spec, bits, None, json_out)


def _emit(payload, s, scene, q, genome, k, spec, bits, plot, json_out: bool) -> None:
    """The figure where asked, then the JSON object or the table."""
    if plot is not None:
        if s.reason:
            raise UserError(f"{spec.name}: nothing to draw, {s.reason}")
        from granforce.plots.packing import sensitivity_figure

        sensitivity_figure(plot, scene, q, genome, s.dk, spec.name, s.value, ringed=spec.particles,
                           title=bits if scene.n <= 40 else f"{scene.n} disks")
    if json_out:
        emit_json(payload)
        return
    if s.reason:
        out_console.print(f"{spec.name}: no derivative: {s.reason}")
        return
    t = Table(title=f"granforce sensitivity: {spec.name} = {s.value:.8f} of {bits if scene.n <= 40 else 'the pattern'}"
              + (f" at the ramp's last load, F_i = {payload['load']:g}" if payload.get("load") is not None else ""))
    for col in ("particle", "k", f"d{spec.name}/dk"):
        t.add_column(col, justify="right")
    for p in range(scene.n):
        t.add_row(str(p + 1), f"{k[p]:g}", f"{s.dk[p]:+.6e}" if np.isfinite(s.dk[p]) else s.reasons.get(p, "-"))
    out_console.print(t)
    if s.near_opening:
        out_console.print("contacts about to open (the derivative is one-sided there): "
                          + ", ".join(f"{_body(a)}-{_body(b)}" for a, b in s.near_opening))
