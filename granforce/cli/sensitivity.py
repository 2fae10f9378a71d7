"""granforce sensitivity: an objective's derivative with respect to every particle's modulus,
by the adjoint of the converged equilibrium (granforce.dem.static.adjoint)."""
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


@app.command("sensitivity")
def sensitivity_cmd(
    config: Path = typer.Argument(..., help="YAML case definition (its objectives; the paper's O0, O1, O2 without)."),
    genome: str = typer.Option(..., "--genome", help="The pattern (1 = stiff) or a name: C*, C1*, C1*m, C2*."),
    objective: Optional[str] = typer.Option(None, "--objective", help="Which objective (default: the config's first)."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG of the packing coloured by dO/dk_p."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing --plot."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
):
    """dO/dk_p for every particle p at the pattern's equilibrium: one more linear solve."""
    from granforce.config import case_names, case_scenes, load_config, objective_specs, solver_settings
    from granforce.config.build import refuse_unused_keys
    from granforce.dem.static.adjoint import sensitivity

    cfg, _ = load_config(config)
    refuse_unused_keys(cfg, "sensitivity", config)
    if cfg.scene.is_vibration:
        raise UserError(f"{config}: sensitivity differentiates the paper's Hertz scene, not a vibration design")
    if len(cfg.scene.loads()) > 1:
        raise UserError(f"{config}: sensitivity works at one load, but scene.load is a sweep (start/stop/count)")
    specs = objective_specs(cfg)
    names = [s.name for s in specs]
    if objective is None:
        spec = specs[0]
    elif objective in names:
        spec = specs[names.index(objective)]
    else:
        raise UserError(f"--objective {objective!r}: {config} has objectives {', '.join(names)}")
    bits = resolve_genome_arg(genome, cfg.scene.n_particles)
    plot = check_new_output(plot, overwrite, figure=True)
    scene = case_scenes(cfg)[spec.case]
    res = solve(scene, [bits], solver_settings(cfg, source=config))
    if not res.converged[0]:
        raise UserError(f"genome {bits}: the simulator did not converge ({res.reason(0)}, residual "
                        f"{res.residual[0]:.2g}); a derivative needs an equilibrium")
    k = scene.stiffness(res.genomes[0]).astype(float)
    s = sensitivity(scene, k, res.q[0], spec)
    payload = {
        "genome": bits,
        "objective": spec.name,
        "case": case_names(cfg)[spec.case],
        "value": None if not np.isfinite(s.value) else float(s.value),
        "dk": [None if not np.isfinite(v) else float(v) for v in s.dk],
        "reasons": {str(p + 1): why for p, why in sorted(s.reasons.items())},
        "reason": s.reason,
        "near_opening": [[_body(a), _body(b)] for a, b in s.near_opening],
        "multistable": bool(res.multistable[0]),
        "k": k.tolist(),
    }
    if plot is not None:
        if s.reason:
            raise UserError(f"{spec.name}: nothing to draw, {s.reason}")
        from granforce.plots.packing import sensitivity_figure

        sensitivity_figure(plot, scene, res.q[0], res.genomes[0], s.dk, spec.name, s.value, ringed=spec.particles,
                           title=bits if scene.n <= 40 else f"{scene.n} disks")
    if json_out:
        emit_json(payload)
        return

    if s.reason:
        out_console.print(f"{spec.name}: no derivative: {s.reason}")
        return
    t = Table(title=f"granforce sensitivity: {spec.name} = {s.value:.8f} of {bits if scene.n <= 40 else 'the pattern'}")
    for col in ("particle", "k", f"d{spec.name}/dk"):
        t.add_column(col, justify="right")
    for p in range(scene.n):
        t.add_row(str(p + 1), f"{k[p]:g}", f"{s.dk[p]:+.6e}" if np.isfinite(s.dk[p]) else s.reasons.get(p, "-"))
    out_console.print(t)
    if s.near_opening:
        out_console.print("contacts about to open (the derivative is one-sided there): "
                          + ", ".join(f"{_body(a)}-{_body(b)}" for a, b in s.near_opening))
    if res.multistable[0]:
        out_console.print("this pattern has another stable state; the derivative is of the one the protocol reaches")
