"""Seconds per fit-photo image: 600 x 150 px, 5 contacts 110 px apart, 2% noise, 8-bit.
Cold starts (grid scan + least squares) on N random force patterns, then warm starts along a
loading ramp (the video path). Usage: python benchmarks/bench_fit_photo.py [N] (default 20)."""
import json
import sys
import time

import numpy as np

from granforce.experiments.photo import FitOptions, PhotoParams, SynthSpec, default_contacts, fit_image, synth_frames, synth_image

n = int(sys.argv[1]) if len(sys.argv) > 1 else 20
rng = np.random.default_rng(0)
x = default_contacts(5, 600)
opt = FitOptions(surface=10.0, contacts=tuple(x + rng.uniform(-2, 2, 5)))
fit_image(synth_image(PhotoParams([50.0] * 5, x, 0.0, 0.8, 0.05), SynthSpec()), opt)  # compile the kernel

cold, err = [], []
for k in range(n):
    frac = rng.dirichlet(np.ones(5))
    f = frac / frac.max() * rng.uniform(150, 400)
    img = synth_image(PhotoParams(f, x, 0.0, 0.8, 0.05), SynthSpec(noise=0.02, seed=k))
    t = time.perf_counter()
    fit = fit_image(img, opt)
    cold.append(time.perf_counter() - t)
    err.append(float(np.max(np.abs(fit.fractions - frac)) / frac.max()))

frames = synth_frames(PhotoParams([70.0, 130.0, 320.0, 100.0, 50.0], x, 0.0, 0.8, 0.05), SynthSpec(noise=0.02), 10)
warm, prev = [], None
for img in frames:
    t = time.perf_counter()
    prev = fit_image(img, opt, prev)
    warm.append(time.perf_counter() - t)

print(json.dumps({
    "images": n, "cold_median_s": float(np.median(cold)), "cold_max_s": float(np.max(cold)),
    "warm_median_s": float(np.median(warm[1:])), "warm_max_s": float(np.max(warm[1:])),
    "max_error_of_largest": float(np.max(err)), "median_error_of_largest": float(np.median(err)),
}))
