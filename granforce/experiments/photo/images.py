"""Reading photoelastic images and videos as grey frames in [0, 1], and writing synthetic ones.

PNG and TIFF, 8 or 16 bit, grey or RGB(A); RGB uses one channel, green by default, because the
paper images through a 530 nm (green) filter. Videos (and animated GIFs) are read frame by frame
through imageio (its ffmpeg plugin, from the ``video`` extra), so a long video never sits in
memory whole.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Iterator

import numpy as np

from granforce.errors import UserError
from granforce.inputs import input_file

IMAGE_SUFFIXES = {".png", ".tif", ".tiff"}
VIDEO_SUFFIXES = {".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".gif"}
CHANNELS = {"red": 0, "green": 1, "blue": 2}


def kind_of(path: Path) -> str:
    s = path.suffix.lower()
    if s in IMAGE_SUFFIXES:
        return "image"
    if s in VIDEO_SUFFIXES:
        return "video"
    raise UserError(f"{path}: unknown image type {s or '(no suffix)'!r}; use PNG or TIFF images, or a video "
                    f"({', '.join(sorted(VIDEO_SUFFIXES))})")


def to_grey(frame: np.ndarray, channel: str = "green", source: str = "image") -> np.ndarray:
    """Floats in [0, 1]: integers are divided by their type's maximum; RGB(A) gives one channel
    (``channel``: red, green, blue) or the mean of the colour channels (``grey``)."""
    a = np.asarray(frame)
    if a.ndim == 3 and a.shape[2] in (3, 4):
        a = a[..., :3].mean(axis=2) if channel == "grey" else a[..., CHANNELS[channel]]
    elif a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    if a.ndim != 2:
        raise UserError(f"{source}: expected a grey or RGB image, got an array of shape {a.shape}")
    if a.dtype == bool:
        return a.astype(float)
    if np.issubdtype(a.dtype, np.integer):
        return a.astype(float) / float(np.iinfo(a.dtype).max)
    if np.issubdtype(a.dtype, np.floating):
        return a.astype(float)
    raise UserError(f"{source}: unsupported pixel type {a.dtype}")


def _require_ffmpeg(path: Path) -> None:
    if path.suffix.lower() == ".gif":
        return
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise UserError(f"{path}: reading videos needs imageio-ffmpeg: pip install 'granforce[video]'") from None


def iter_frames(path: str | Path, channel: str = "green") -> Iterator[tuple[int, np.ndarray]]:
    """(frame number, grey image) of a still image (one frame) or of every frame of a video."""
    import imageio.v3 as iio

    p = input_file(path, "image file")
    kind = kind_of(p)
    if kind == "image":
        try:
            frame = iio.imread(p)
        except Exception as exc:
            raise UserError(f"{p}: cannot read the image ({type(exc).__name__}: {exc})") from None
        if frame.ndim == 3 and frame.shape[2] not in (1, 3, 4):
            frame = frame[0]  # a multi-page TIFF: its first page
        yield 0, to_grey(frame, channel, str(p))
        return
    _require_ffmpeg(p)
    plugin = None if p.suffix.lower() == ".gif" else "FFMPEG"
    try:
        frames = iio.imiter(p, plugin=plugin) if plugin else iio.imiter(p)
        for k, frame in enumerate(frames):
            yield k, to_grey(frame, channel, f"{p} frame {k}")
    except UserError:
        raise
    except Exception as exc:
        raise UserError(f"{p}: cannot read the video ({type(exc).__name__}: {exc})") from None


def _quantise(img: np.ndarray, bits: int) -> np.ndarray:
    top = 2 ** bits - 1
    return np.round(np.clip(img, 0.0, 1.0) * top).astype(np.uint8 if bits == 8 else np.uint16)


def as_rgb(img: np.ndarray) -> np.ndarray:
    """A colour frame as a camera behind a green filter records it: the signal in green, a
    fifth of it in red and blue."""
    return np.stack([0.2 * img, img, 0.2 * img], axis=-1)


def write_image(path: str | Path, img: np.ndarray, bits: int = 8, rgb: bool = False, metadata: dict | None = None) -> None:
    """PNG (8/16-bit grey, 8-bit RGB) or TIFF; ``metadata`` goes into a PNG text chunk or the
    TIFF description as JSON, so a synthetic image carries its own ground truth and seed."""
    p = Path(path)
    text = json.dumps(metadata or {})
    data = _quantise(as_rgb(img) if rgb else img, bits)
    tmp = p.with_name(p.name + ".partial" + p.suffix)
    if p.suffix.lower() == ".png":
        from PIL import Image, PngImagePlugin

        if rgb and bits == 16:
            raise UserError(f"{p}: PNG cannot hold 16-bit RGB here; write a .tif or use --bits 8")
        info = PngImagePlugin.PngInfo()
        info.add_text("granforce", text)
        im = Image.fromarray(data)
        im.save(tmp, format="PNG", pnginfo=info)
    else:
        import tifffile

        tifffile.imwrite(tmp, data, description=text, photometric="rgb" if rgb else "minisblack")
    tmp.replace(p)


def write_video(path: str | Path, frames: list[np.ndarray], fps: float = 10.0, metadata: dict | None = None) -> None:
    """Grey frames as an 8-bit video (as RGB frames: the codec's colour conversion keeps grey)."""
    import imageio.v3 as iio

    p = Path(path)
    _require_ffmpeg(p)
    tmp = p.with_name(p.name + ".partial" + p.suffix)
    stack = np.stack([_quantise(np.repeat(f[..., None], 3, axis=2), 8) for f in frames])
    h, w = stack.shape[1:3]
    if p.suffix.lower() != ".gif" and (h % 2 or w % 2):
        raise UserError(f"{p}: video frames need an even width and height, got {w} x {h}")
    try:
        if p.suffix.lower() == ".gif":
            iio.imwrite(tmp, stack, duration=1000.0 / fps, loop=0)
        else:
            iio.imwrite(tmp, stack, plugin="FFMPEG", fps=fps, macro_block_size=1, quality=10,
                        output_params=["-metadata", "comment=" + json.dumps(metadata or {})])
    except Exception:
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(p)


def read_metadata(path: str | Path) -> dict:
    """The JSON that ``write_image`` stored, or {} when there is none."""
    p = Path(path)
    try:
        if p.suffix.lower() == ".png":
            from PIL import Image

            with Image.open(p) as im:
                return json.loads(im.text.get("granforce", "{}"))
        if p.suffix.lower() in (".tif", ".tiff"):
            import tifffile

            with tifffile.TiffFile(p) as tf:
                return json.loads(tf.pages[0].description or "{}")
    except (OSError, ValueError):
        return {}
    return {}
