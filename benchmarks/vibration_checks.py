"""Two claims of docs/vibration.md that are not timings, checked on one core (about 1 minute).

1. static: on N seeded random designs (the same draw as benchmarks/vibration.py), the default
   static state (FIRE to a hand-over at max |F| = 1, then Newton to 1e-11) against the state
   FIRE alone reaches at the authors' 1e-11 (hand-over at the tolerance: Newton only checks
   stability), and against hand-overs of 0.1 and 1e-4: the largest position difference (in the
   scene's lengths, d0 = 0.1) and the FIRE steps, summed over the designs, against the default's;
   and the default states' residuals, max |F|.
2. dt: md against the continuous linear response and against `verlet` (the linear steady state of
   md's own integrator) as md's time step halves, D/40, D/80, D/160, with the steps doubled so
   that the run lasts as long and its FFT window and frequency bins stay the same; amplitude 1e-4,
   where the response is linear (docs/vibration.md, Speed against error). The difference to
   `linear` is the integrator's first-order error: it halves with dt.
Usage: python benchmarks/vibration_checks.py [N_DESIGNS]; JSON on stdout."""
import csv
import json
import sys
import time
from pathlib import Path

import numba
import numpy as np

from granforce.vibration import Drives, linear_gains, md_gains, static_state, stiffness_tenths, vib_scene
from granforce.vibration.md import DT_RATIO, STEPS
from granforce.vibration.static import TOL

numba.set_num_threads(1)
n_designs = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
GECCO = Path(__file__).resolve().parents[1].parent / "shared" / "reference" / "gecco2023"
scene = vib_scene()
t_start = time.perf_counter()

# ---- 1. static states -------------------------------------------------------------------------
rng = np.random.default_rng(1)
T = rng.integers(10, 101, (n_designs, 30)).astype(np.int64)
default = [static_state(scene, t) for t in T]
residuals = np.array([s.residual for s in default])
static = {"designs": n_designs, "converged": int(sum(s.converged for s in default)),
          "residual_median": float(np.median(residuals)), "residual_max": float(residuals.max()),
          "default_fire_steps": int(sum(s.fire_steps for s in default))}
for name, handover in (("fire_to_tolerance", TOL), ("handover_0.1", 0.1), ("handover_1e-4", 1e-4)):
    other = [static_state(scene, t, handover=handover) for t in T]
    both = [(a, b) for a, b in zip(default, other) if a.converged and b.converged]
    static[name] = {"converged": int(sum(s.converged for s in other)),
                    "max_position_difference": float(max(np.abs(a.q - b.q).max() for a, b in both)),
                    "fire_steps_over_default": round(sum(s.fire_steps for s in other) / static["default_fire_steps"], 2),
                    "newton_steps": int(sum(s.newton_steps for s in other))}

# ---- 2. md's time step ------------------------------------------------------------------------
designs = {}
with open(GECCO / "configs.csv") as fh:
    for r in csv.DictReader(fh):
        designs[r["name"]] = (stiffness_tenths([float(v) for v in r["stiffness"].split()], 30),
                              Drives(3, int(r["input1"]), int(r["input2"])))
AMPLITUDE = 1e-4
dt_rows = []
for name, w in (("nand_s1", 10.0), ("poly", 10.0), ("poly", 20.0), ("nand_s3", 30.0)):
    t, d = designs[name]
    s = static_state(scene, t)
    g_lin = linear_gains(scene, s, t, d, [w], [27])[0, 0]
    row = {"design": name, "omega": w}
    for ratio in (DT_RATIO, 2 * DT_RATIO, 4 * DT_RATIO):
        dt = scene.diameter / ratio
        g_md = md_gains(scene, s, t, d, [w], [27], amplitude=AMPLITUDE, steps=STEPS * ratio // DT_RATIO, dt=dt)[0, 0]
        g_ver = linear_gains(scene, s, t, d, [w], [27], dt=dt)[0, 0]
        scale = np.abs(g_md).max()
        row[f"D/{ratio}"] = {"md_vs_linear": float(np.abs(g_md - g_lin).max() / scale),
                             "md_vs_verlet": float(np.abs(g_md - g_ver).max() / scale)}
    first, second, third = (row[f"D/{r}"]["md_vs_linear"] for r in (DT_RATIO, 2 * DT_RATIO, 4 * DT_RATIO))
    row["linear_ratio_per_halving"] = [round(first / second, 2), round(second / third, 2)]
    dt_rows.append(row)

print(json.dumps({"static": static, "dt": {"amplitude": AMPLITUDE, "rows": dt_rows},
                  "seconds": round(time.perf_counter() - t_start, 1), "numba_threads": 1}, indent=1))
