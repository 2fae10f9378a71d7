"""granforce fit-photo: the boundary forces F_o,p from photoelastic images or videos."""
from __future__ import annotations

import time
from pathlib import Path
from typing import List, Optional

import numpy as np
import typer
from rich.table import Table

from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console, parse_float_list
from granforce.errors import UserError
from granforce.inputs import input_file


def _fit_options(cfg, contacts: Optional[str], surface_row: Optional[float], fit_angles: Optional[bool], source: str):
    from granforce.experiments.photo.fit import FitOptions

    ph = cfg.photo
    x = parse_float_list(contacts, "--contacts") if contacts is not None else ph.contacts
    if not x:
        raise UserError(f"give the contact columns: --contacts X1,X2,... or photo.contacts in {source}")
    if len(set(x)) != len(x):
        raise UserError(f"contact columns {x}: two contacts share a column")
    y = surface_row if surface_row is not None else ph.surface_row
    if y is None:
        raise UserError(f"give the surface row: --surface-row Y or photo.surface_row in {source}")
    return FitOptions(
        surface=float(y), contacts=tuple(sorted(float(v) for v in x)),
        fit_angles=ph.fit_angles if fit_angles is None else fit_angles,
        fit_positions=ph.fit_positions, fit_intensity=ph.fit_intensity, i0=ph.i0, background=ph.background,
        depth=ph.depth_px, mask_radius=ph.mask_radius_px, min_fringe_period=ph.min_fringe_period_px,
        f_max=ph.f_max_px, position_range=ph.position_range_px,
    )


def _check_geometry(opt, shape, source: str) -> None:
    h, w = shape
    x = np.asarray(opt.contacts)
    if np.any(x < 0) or np.any(x > w - 1):
        raise UserError(f"{source}: contact columns {x.tolist()} do not all lie inside the image (0..{w - 1})")
    if not 0 <= opt.surface <= h - 3:
        raise UserError(f"{source}: surface row {opt.surface:g} must lie in 0..{h - 3} (the image is {h} px high)")


def _values(a):
    """JSON-safe list: NaN (no force at all in the image) becomes null."""
    return [float(v) if np.isfinite(v) else None for v in np.asarray(a, float)]


def _frame_dict(src, frame, fit, input_force, seconds):
    return {
        "source": src, "frame": frame,
        "forces": None if input_force is None else _values(fit.forces(input_force)),
        "forces_err": None if input_force is None else _values(fit.fractions_err * input_force),
        "fractions": _values(fit.fractions), "fractions_err": _values(fit.fractions_err),
        "f": _values(fit.params.f), "f_err": _values(fit.f_err),
        "x": _values(fit.params.x), "angles_deg": _values(np.rad2deg(fit.params.phi)),
        "i0": fit.params.i0, "background": fit.params.background,
        "residual_rms": fit.residual_rms, "success": fit.success, "message": fit.message,
        "warm": fit.warm, "seconds": seconds,
    }


@app.command("fit-photo")
def fit_photo_cmd(
    images: List[Path] = typer.Argument(..., help="PNG/TIFF images (8/16-bit, grey or RGB) or videos, fitted in order."),
    config: Optional[Path] = typer.Option(None, "--config", help="YAML with a photo: section (docs/config.md)."),
    contacts: Optional[str] = typer.Option(None, "--contacts", help="Contact columns (px), comma-separated: the fit's start."),
    surface_row: Optional[float] = typer.Option(None, "--surface-row", help="Row of the boundary's surface; material below."),
    input_force: Optional[float] = typer.Option(None, "--input-force", help="F_i (N): the forces are scaled to carry it."),
    fit_angles: Optional[bool] = typer.Option(None, "--fit-angles/--no-fit-angles", help="Fit each force's angle too."),
    out: Optional[Path] = typer.Option(None, "--out", help="HDF5 file of every frame's fit."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="PNG: measured, fitted and residual of the first frame."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace existing output files."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
):
    """Fit f = 2tKF/lambda of every contact by least squares and normalise the forces to F_i.
    Frames of a video (and successive images) warm-start from the frame before."""
    from granforce.config import load_config
    from granforce.config.build import refuse_unused_keys
    from granforce.experiments.photo.fit import fit_image
    from granforce.experiments.photo.images import iter_frames, kind_of

    cfg, text = load_config(config)
    source = str(config) if config is not None else "a --config file"
    refuse_unused_keys(cfg, "fit-photo", source)
    opt = _fit_options(cfg, contacts, surface_row, fit_angles, source)
    force = input_force if input_force is not None else cfg.photo.input_force_N
    if force is not None and not force > 0:
        raise UserError(f"--input-force {force}: must be > 0")
    for p in images:
        input_file(p, "image file")
        kind_of(p)
    out = check_new_output(out, overwrite)
    plot = check_new_output(plot, overwrite, figure=True)
    if out is not None and plot is not None and out.resolve() == plot.resolve():
        raise UserError(f"{out}: --out and --plot name the same file")

    sources, frames, fits, rows = [], [], [], []
    first_image = None
    prev = None
    for p in images:
        for k, img in iter_frames(p, cfg.photo.channel):
            if first_image is None:
                _check_geometry(opt, img.shape, str(p))
                first_image = img
            elif img.shape != first_image.shape:
                raise UserError(f"{p} frame {k}: {img.shape[1]} x {img.shape[0]} px, the first frame was "
                                f"{first_image.shape[1]} x {first_image.shape[0]}")
            t0 = time.perf_counter()
            fit = fit_image(img, opt, prev if cfg.photo.warm_start else None)
            seconds = time.perf_counter() - t0
            prev = fit
            sources.append(str(p))
            frames.append(k)
            fits.append(fit)
            rows.append(_frame_dict(str(p), k, fit, force, seconds))
    if not fits:
        raise UserError(f"{images[0]}: holds no frames")
    if out is not None:
        from granforce.io.photo_h5 import write_photo_fits

        write_photo_fits(out, sources, frames, fits, force, opt.surface, text)
    if plot is not None:
        from granforce.plots.photo import fit_panel

        fit_panel(plot, first_image, fits[0], opt, title=f"{sources[0]} frame {frames[0]}",
                  series=[f.params.f for f in fits])
    _report(rows, force, json_out)


def _fmt(v) -> str:
    return "n/a" if v is None else f"{v:.4f}"


def _report(rows, force, json_out: bool) -> None:
    if json_out:
        if len(rows) == 1:
            emit_json(rows[0])
        else:
            keys = rows[0].keys()
            emit_json({k: [r[k] for r in rows] for k in keys} | {"n_frames": len(rows)})
        return

    if len(rows) == 1:
        r = rows[0]
        t = Table(title=f"granforce fit-photo  {r['source']}")
        for col in ("contact", "column (px)", "f (px)", "F / F_i", "F (N)", "angle (deg)"):
            t.add_column(col, justify="right")
        for k in range(len(r["f"])):
            fn = "" if r["forces"] is None else f"{_fmt(r['forces'][k])} ± {_fmt(r['forces_err'][k])}"
            t.add_row(str(k + 1), f"{r['x'][k]:.2f}", f"{r['f'][k]:.2f} ± {r['f_err'][k]:.2f}",
                      f"{_fmt(r['fractions'][k])} ± {_fmt(r['fractions_err'][k])}", fn, f"{r['angles_deg'][k]:.2f}")
        out_console.print(t)
        status = "ok" if r["success"] else f"FAILED: {r['message']}"
        out_console.print(f"residual rms {r['residual_rms']:.4f} (of full scale), i0 {r['i0']:.3f}, background "
                          f"{r['background']:.3f}, {r['seconds']:.2f} s, {status}")
        return
    c = len(rows[0]["f"])
    t = Table(title=f"granforce fit-photo  {len(rows)} frames")
    t.add_column("source")
    t.add_column("frame", justify="right")
    for k in range(c):
        t.add_column(f"F{k + 1}" + (" (N)" if force is not None else " / F_i"), justify="right")
    t.add_column("rms", justify="right")
    t.add_column("status")
    for r in rows:
        vals = r["forces"] if force is not None else r["fractions"]
        t.add_row(Path(r["source"]).name, str(r["frame"]), *[_fmt(v) for v in vals], f"{r['residual_rms']:.4f}",
                  ("warm" if r["warm"] else "cold") if r["success"] else f"FAILED: {r['message']}")
    out_console.print(t)
