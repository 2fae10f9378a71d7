"""granforce photo-synth: a synthetic photoelastic image (or loading-ramp video) from forces."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import numpy as np
import typer
from rich.table import Table

from granforce import __version__
from granforce.cli.app import app
from granforce.cli.common import check_new_output, emit_json, out_console, parse_float_list
from granforce.errors import UserError


def _check(cond: bool, message: str) -> None:
    if not cond:
        raise UserError(message)


@app.command("photo-synth")
def photo_synth_cmd(
    out: Path = typer.Argument(..., help="Output: .png or .tif image, or a video (.mp4, .avi, .gif, ...) of a loading ramp."),
    forces: str = typer.Option(..., "--forces", help="Contact forces, left to right (N), comma-separated."),
    px_per_newton: float = typer.Option(100.0, "--px-per-newton", help="Fringe constant 2tK/lambda in px per N: f = this x F."),
    angles: Optional[str] = typer.Option(None, "--angles", help="Force angles from the surface normal (degrees), one per contact; default 0."),
    contacts: Optional[str] = typer.Option(None, "--contacts", help="Contact columns (px); default: 110 px apart, centred."),
    surface_row: float = typer.Option(10.0, "--surface-row", help="Row of the boundary's surface; the material lies below it."),
    width: int = typer.Option(600, "--width", help="Image width (px)."),
    height: int = typer.Option(150, "--height", help="Image height (px)."),
    i0: float = typer.Option(0.8, "--i0", help="Fringe amplitude (the I0^2 of the intensity law), as a fraction of full scale."),
    background: float = typer.Option(0.05, "--background", help="Dark level, as a fraction of full scale."),
    noise: float = typer.Option(0.0, "--noise", help="Gaussian noise, standard deviation as a fraction of --i0."),
    blur: float = typer.Option(0.0, "--blur", help="Gaussian blur, standard deviation in px."),
    seed: int = typer.Option(0, "--seed", help="Seed of the noise."),
    bits: int = typer.Option(8, "--bits", help="8 or 16 bits per sample (videos are always 8-bit)."),
    rgb: bool = typer.Option(False, "--rgb", help="Write RGB with the signal in green (a 530 nm filter), a fifth of it in red and blue."),
    frames: int = typer.Option(1, "--frames", help="Video only: frames of a linear ramp up to --forces."),
    fps: float = typer.Option(10.0, "--fps", help="Video frame rate."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing output file."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
):
    """Render the Flamant model of the photoelastic boundary under point forces: pixel-integrated,
    then blurred, noisy and quantised like a camera image. The file carries its parameters as JSON."""
    from granforce.experiments.photo.images import kind_of, write_image, write_video
    from granforce.experiments.photo.model import PhotoParams
    from granforce.experiments.photo.synth import SynthSpec, default_contacts, synth_frames

    F = np.array(parse_float_list(forces, "--forces"))
    _check(F.size >= 1, f"--forces {forces!r}: give at least one force")
    _check(bool(np.all(np.isfinite(F)) and np.all(F >= 0)), f"--forces {forces!r}: forces must be finite and >= 0")
    c = F.size
    phi = np.deg2rad(parse_float_list(angles, "--angles", c)) if angles is not None else np.zeros(c)
    _check(bool(np.all(np.abs(phi) < np.pi / 2)), f"--angles {angles!r}: angles must lie strictly between -90 and 90 degrees")
    _check(8 <= width <= 20000 and 8 <= height <= 20000, f"--width {width} / --height {height}: between 8 and 20000 px")
    x = np.array(parse_float_list(contacts, "--contacts", c)) if contacts is not None else default_contacts(c, width)
    _check(bool(np.all((x >= 0) & (x <= width - 1))), f"contact columns {x.tolist()}: must lie inside the image (0..{width - 1})")
    _check(0 <= surface_row <= height - 3, f"--surface-row {surface_row}: must lie in 0..{height - 3}")
    _check(px_per_newton > 0, f"--px-per-newton {px_per_newton}: must be > 0")
    _check(i0 > 0 and 0 <= background < 1 and i0 + background <= 1.0 + 1e-12,
           f"--i0 {i0} / --background {background}: need i0 > 0, 0 <= background < 1 and i0 + background <= 1")
    _check(noise >= 0, f"--noise {noise}: must be >= 0")
    _check(blur >= 0, f"--blur {blur}: must be >= 0")
    _check(bits in (8, 16), f"--bits {bits}: choose 8 or 16")
    _check(frames >= 1, f"--frames {frames}: must be >= 1")
    _check(fps > 0, f"--fps {fps}: must be > 0")
    kind = kind_of(out)
    _check(kind == "video" or frames == 1, f"{out}: --frames {frames} needs a video output (.mp4, .avi, .gif, ...)")
    _check(not (kind == "image" and rgb and bits == 16 and out.suffix.lower() == ".png"),
           f"{out}: PNG cannot hold 16-bit RGB here; write a .tif or use --bits 8")
    out = check_new_output(out, overwrite)

    params = PhotoParams(F * px_per_newton, x, phi, i0, background)
    spec = SynthSpec(shape=(height, width), surface=surface_row, noise=noise, blur=blur, bits=8 if kind == "video" else bits,
                     seed=seed)
    images = synth_frames(params, spec, frames)
    meta = {
        "kind": "photo-synth", "granforce_version": __version__, "seed": seed,
        "forces_N": F.tolist(), "px_per_newton": px_per_newton, "f_px": params.f.tolist(),
        "angles_deg": np.rad2deg(phi).tolist(), "contacts_px": x.tolist(), "surface_row": surface_row,
        "i0": i0, "background": background, "noise": noise, "blur": blur, "bits": spec.bits,
        "supersample": spec.supersample, "frames": frames, "ramp": "frame k carries (k+1)/frames of the forces",
    }
    if kind == "video":
        write_video(out, images, fps, meta)
    else:
        write_image(out, images[0], bits, rgb, meta)
    if json_out:
        emit_json({"path": str(out), **meta})
        return
    _print(out, meta, width, height, rgb)


def _print(out: Path, meta: dict, width: int, height: int, rgb: bool) -> None:
    t = Table(title=f"granforce photo-synth  {out}")
    for col in ("contact", "column (px)", "F (N)", "f (px)", "angle (deg)", "first dark fringe (px)"):
        t.add_column(col, justify="right")
    for k, (x, F, f, angle) in enumerate(zip(meta["contacts_px"], meta["forces_N"], meta["f_px"], meta["angles_deg"])):
        t.add_row(str(k + 1), f"{x:.1f}", f"{F:.4g}", f"{f:.2f}", f"{angle:.1f}", f"{f / np.pi:.1f}")
    out_console.print(t)
    out_console.print(f"{width} x {height} px, surface row {meta['surface_row']:g}, noise {meta['noise']:g}, "
                      f"blur {meta['blur']:g} px, {meta['bits']}-bit{' RGB' if rgb else ''}, "
                      f"{meta['frames']} frame(s), seed {meta['seed']}")
