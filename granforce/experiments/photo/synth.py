"""Synthetic photoelastic images: the forward model integrated over each pixel, then blur,
noise and quantisation, so that fits and experiment plans face what a camera delivers."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.experiments.photo.model import PhotoParams, render


@dataclass(frozen=True)
class SynthSpec:
    shape: tuple[int, int] = (150, 600)   # rows, cols
    surface: float = 10.0
    noise: float = 0.0                    # Gaussian noise, standard deviation as a fraction of i0
    blur: float = 0.0                     # Gaussian blur, standard deviation in px
    supersample: int = 4
    bits: int = 8
    seed: int = 0


def default_contacts(n: int, width: int, spacing: float = 110.0) -> np.ndarray:
    """n columns ``spacing`` apart, centred in an image ``width`` wide."""
    return width / 2.0 + spacing * (np.arange(n) - (n - 1) / 2.0)


def synth_image(params: PhotoParams, spec: SynthSpec, rng: np.random.Generator | None = None) -> np.ndarray:
    """A float image in [0, 1], already quantised to ``spec.bits`` (values k / (2^bits - 1))."""
    img = render(spec.shape, params, spec.surface, spec.supersample)
    if spec.blur > 0:
        from scipy.ndimage import gaussian_filter

        img = gaussian_filter(img, spec.blur, mode="nearest")
    if spec.noise > 0:
        rng = rng if rng is not None else np.random.default_rng(spec.seed)
        img = img + rng.normal(0.0, spec.noise * params.i0, img.shape)
    top = 2 ** spec.bits - 1
    return np.round(np.clip(img, 0.0, 1.0) * top) / top


def synth_frames(params: PhotoParams, spec: SynthSpec, n_frames: int) -> list[np.ndarray]:
    """A loading ramp: frame k carries the forces scaled by (k + 1) / n_frames. One generator
    for the whole ramp, so the noise differs between frames but the ramp is reproducible."""
    rng = np.random.default_rng(spec.seed)
    frames = []
    for k in range(n_frames):
        scale = (k + 1) / n_frames
        p = PhotoParams(params.f * scale, params.x, params.phi, params.i0, params.background)
        frames.append(synth_image(p, spec, rng))
    return frames
