"""granforce vibrate: the gains of one vibrating design (linear response or the authors' md)."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.table import Table

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console
from granforce.errors import Interrupted, UserError, nothing_written
from granforce.io.run_h5 import read_best_design
from granforce.io.vibrate_h5 import write_vibration
from granforce.plots import vibration as vib_figures


def parse_omegas(text: str) -> np.ndarray:
    """START:STOP[:STEP], both ends included, STEP 1 by default."""
    parts = text.split(":")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise UserError(f"--omegas {text!r}: expected START:STOP[:STEP] numbers") from None
    if len(vals) not in (2, 3):
        raise UserError(f"--omegas {text!r}: expected START:STOP[:STEP]")
    if not np.isfinite(vals).all():
        raise UserError(f"--omegas {text!r}: expected finite numbers")
    start, stop, step = vals[0], vals[1], vals[2] if len(vals) == 3 else 1.0
    if not step > 0 or stop < start:
        raise UserError(f"--omegas {text!r}: needs STOP >= START and STEP > 0")
    count = int(np.floor((stop - start) / step + 1e-9)) + 1
    return start + step * np.arange(count)


def parse_particle(text: str, n: int, what: str) -> int:
    try:
        p = int(text)
    except ValueError:
        raise UserError(f"{what} {text!r}: expected a particle number 1..{n}") from None
    if not 1 <= p <= n:
        raise UserError(f"{what} {p}: particle does not exist (particles are 1..{n})")
    return p - 1


def parse_inputs(text: str, n: int) -> tuple[int, int]:
    parts = [p for p in text.replace(" ", "").split(",") if p]
    if len(parts) != 2:
        raise UserError(f"--inputs {text!r}: expected two particle numbers I1,I2")
    return parse_particle(parts[0], n, "--inputs"), parse_particle(parts[1], n, "--inputs")


@app.command("vibrate")
def vibrate_cmd(
    config: Path = typer.Argument(..., help="YAML case with the vibration scene (e.g. configs/nand.yaml)."),
    stiffness: Optional[str] = typer.Option(None, "--stiffness", help="The design: 'k1 ... kN', each in [1, 10] in steps of 0.1."),
    run: Optional[Path] = typer.Option(None, "--run", help="Take the design (stiffness and inputs) from a run file's best."),
    inputs: Optional[str] = typer.Option(None, "--inputs", help="The two input particles I1,I2 (1..N)."),
    output: Optional[str] = typer.Option(None, "--output", help="Output particle P (default: response.output)."),
    outputs: Optional[str] = typer.Option(None, "--outputs", help="'all': every particle except the three drives."),
    omega: Optional[float] = typer.Option(None, "--omega", help="Drive angular frequency (default: response.omega)."),
    omegas: Optional[str] = typer.Option(None, "--omegas", help="A sweep START:STOP[:STEP], both ends included."),
    amplitude: Optional[float] = typer.Option(None, "--amplitude", help="Drive amplitude A (md; default response.amplitude)."),
    method: Optional[str] = typer.Option(None, "--method", help="linear (default), verlet (the linear steady state of md's integrator) or md."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG: gains against frequency with the modes marked; with --outputs all, the packing coloured by gain."),
    out: Optional[Path] = typer.Option(None, "--out", help="HDF5 output file."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace existing output files."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object: method, omegas, outputs, gains."),
):
    """Gains g00, g01, g10, g11 = |X_out| / sum |X_drive| of a design driven at the source and inputs."""
    from granforce.config import load_config, vib_scene_from_config
    from granforce.config.build import refuse_unused_keys
    from granforce.vibration.drives import Drives
    from granforce.vibration.vibrate import METHODS, vibrate

    cfg, text = load_config(config)
    scene = vib_scene_from_config(cfg)
    refuse_unused_keys(cfg, "vibrate", config)
    n = scene.n
    resp = cfg.response
    tenths, (in1, in2) = _design(stiffness, run, inputs, n)
    drives = Drives(resp.source - 1, in1, in2)
    outs = _outputs(output, outputs, drives, n, resp.output)
    if omega is not None and omegas is not None:
        raise UserError("give at most one of --omega W and --omegas START:STOP[:STEP]")
    w = parse_omegas(omegas) if omegas is not None else np.array([resp.omega if omega is None else omega])
    method = method or resp.method
    if method not in METHODS:
        raise UserError(f"--method {method!r}: expected one of {', '.join(METHODS)}")
    amp = resp.amplitude if amplitude is None else amplitude
    out = check_new_output(out, overwrite)
    plot = check_new_output(plot, overwrite, figure=True)
    drives.check(n, outs)

    try:
        vib = vibrate(scene, tenths, drives, w, outs, method, amp, resp.drag)
    except KeyboardInterrupt:
        raise Interrupted(f"interrupted while computing the gains at {w.size} frequencies ({method}); "
                          + nothing_written(out, plot)) from None
    if out is not None:
        write_vibration(out, vib, text)
    if plot is not None:
        if outputs == "all":
            vib_figures.packing_by_gain(plot, scene, vib)
        else:
            vib_figures.gains_vs_frequency(plot, vib)
    if json_out:
        emit_json(_gains_json(vib))
        return
    _table(vib)


def _design(stiffness: Optional[str], run: Optional[Path], inputs: Optional[str], n: int):
    """The design's stiffnesses (tenths) and its two input particles: --stiffness with --inputs,
    or a run file's best (its inputs unless --inputs replaces them)."""
    from granforce.vibration.scene import parse_stiffness

    if (stiffness is None) == (run is None):
        raise UserError("give exactly one of --stiffness 'k1 ... kN' or --run RUN.h5")
    if stiffness is not None:
        tenths = parse_stiffness(stiffness, n)
        if inputs is None:
            raise UserError("--stiffness needs --inputs I1,I2")
        return tenths, parse_inputs(inputs, n)
    tenths, pair = read_best_design(run, n)
    return tenths, parse_inputs(inputs, n) if inputs is not None else pair


def _outputs(output: Optional[str], outputs: Optional[str], drives, n: int, default: int) -> np.ndarray:
    """The output particles (0-based): --output P, every one but the drives (--outputs all), or
    particle ``default`` (1-based, the config's response.output)."""
    if output is not None and outputs is not None:
        raise UserError("give at most one of --output P and --outputs all")
    if outputs is not None and outputs != "all":
        raise UserError(f"--outputs {outputs!r}: the only choice is 'all' (use --output P for one)")
    if outputs == "all":
        drives.check(n)
        return np.array([i for i in range(n) if i not in (drives.source, drives.in1, drives.in2)])
    return np.array([parse_particle(output, n, "--output") if output is not None else default - 1])


def _gains_json(vib) -> dict:
    state = vib.state
    return {"method": vib.method, "omegas": vib.omegas, "outputs": (vib.outputs + 1).tolist(),
            "gains": [[[None if not np.isfinite(v) else float(v) for v in vib.gains[i, j]]
                       for j in range(vib.outputs.size)] for i in range(vib.omegas.size)],
            "modes": vib.modes, "static": {"converged": state.converged, "status": state.reason,
                                           "residual": state.residual}}


def _table(vib) -> None:
    s = vib.state
    if not s.converged:
        out_console.print(f"[red]static state not converged: {s.reason}, residual {s.residual:.2e}; no gains[/red]")
    t = Table(title=f"gains ({vib.method}), static residual {s.residual:.1e}")
    for col in ("omega", "output", "g00", "g01", "g10", "g11"):
        t.add_column(col, justify="right")
    for i, w in enumerate(vib.omegas):
        for j, o in enumerate(vib.outputs):
            t.add_row(f"{w:g}", str(int(o) + 1), *(f"{v:.4f}" for v in vib.gains[i, j]))
    out_console.print(t)
    lo = vib.modes[:8]
    out_console.print("modes (drives clamped): " + ", ".join(f"{m:.2f}" for m in lo) + (" ..." if vib.modes.size > 8 else ""))
