"""Accuracy of fit-photo against noise and blur (the table in docs/experiments.md).
N random force patterns per cell (5 contacts, 600 x 150 px, the largest f 150-400 px, 8-bit),
start columns off by up to 2 px; error = max |F_c/F_i - truth| / largest truth, in percent.
Usage: python benchmarks/photo_accuracy.py [N] (default 8)."""
import sys

import numpy as np

from granforce.experiments.photo import FitOptions, PhotoParams, SynthSpec, default_contacts, fit_image, synth_image

n = int(sys.argv[1]) if len(sys.argv) > 1 else 8
x = default_contacts(5, 600)
noises = [0.0, 0.02, 0.05, 0.10]
blurs = [0.0, 0.5, 1.0, 2.0]
print("| noise (of I0) | " + " | ".join(f"blur {b:g} px" for b in blurs) + " |")
print("|---|" + "---|" * len(blurs))
for noise in noises:
    cells = []
    for blur in blurs:
        rng = np.random.default_rng(42)
        errs = []
        for k in range(n):
            frac = rng.dirichlet(np.ones(5))
            f = frac / frac.max() * rng.uniform(150, 400)
            img = synth_image(PhotoParams(f, x, 0.0, 0.8, 0.05), SynthSpec(noise=noise, blur=blur, seed=k))
            opt = FitOptions(surface=10.0, contacts=tuple(x + rng.uniform(-2, 2, 5)))
            fit = fit_image(img, opt)
            errs.append(100 * float(np.max(np.abs(fit.fractions - frac)) / frac.max()))
        cells.append(f"{np.median(errs):.2f} / {np.max(errs):.2f}")
    print(f"| {100 * noise:g}% | " + " | ".join(cells) + " |")
print(f"\nmedian / max over {n} patterns, in % of the largest force")
