"""Speed against error of the vibration scene (docs/vibration.md).

1. Cost, one core, in CPU seconds of this process (the machine is shared; wall time would
   count the neighbours' work too): a linear evaluation (static state from the lattice + four cases at one
   frequency) over seeded random designs, against md (the authors' protocol, 4 x 10,000
   steps) in the same run; the authors' pure-Python code takes about 20 s a design.
2. linear against md over the amplitude, A = 1e-5 .. 1e-2: the difference falls to the floor
   of the finite, discretised run, and grows where contacts open.
3. The gap to the published gains, |g - g_pub| / max(g_pub, 0.05), over both frequency sweeps
   and the poly output sweep at w = 20, for md, linear and verlet (linear response of md's
   own integrator).
Usage: python benchmarks/vibration.py [N_DESIGNS] [--plot FILE.png]; JSON on stdout."""
import csv
import json
import sys
import time
from pathlib import Path

import numba
import numpy as np

from granforce.vibration import Drives, linear_gains, md_gains, static_state, stiffness_tenths, vib_scene
from granforce.vibration.evaluate import LinearEvaluator
from granforce.vibration.md import DT_RATIO

numba.set_num_threads(1)
args = [a for a in sys.argv[1:] if not a.startswith("--")]
n_designs = int(args[0]) if args else 1000
plot = sys.argv[sys.argv.index("--plot") + 1] if "--plot" in sys.argv else None
GECCO = Path(__file__).resolve().parents[1].parent / "shared" / "reference" / "gecco2023"
CASES = ("g00", "g01", "g10", "g11")
scene = vib_scene()
dt = scene.diameter / DT_RATIO
t_start = time.perf_counter()


def rows(name):
    with open(GECCO / name) as fh:
        return list(csv.DictReader(fh))


designs = {}
for r in rows("configs.csv"):
    t = stiffness_tenths([float(v) for v in r["stiffness"].split()], 30)
    designs[r["name"]] = (t, Drives(3, int(r["input1"]), int(r["input2"])))


EVALUATE = LinearEvaluator(scene, [10.0], [27])


def evaluate_linear(t, drives):
    """What a search calls: one compiled call, static state included."""
    return EVALUATE(t, drives.indices())


# ---- 1. cost ----------------------------------------------------------------------------------
rng = np.random.default_rng(1)
T = rng.integers(10, 101, (n_designs, 30)).astype(np.int64)
ports = []
for _ in range(n_designs):
    a, b = rng.choice([i for i in range(30) if i not in (3, 27)], 2, replace=False)
    ports.append(Drives(3, int(a), int(b)))
evaluate_linear(T[0], ports[0])
lin_us = []
for rep in range(3):
    t0 = time.process_time()
    for t, d in zip(T, ports):
        evaluate_linear(t, d)
    lin_us.append((time.process_time() - t0) / n_designs * 1e6)
static_us = []
for rep in range(3):
    t0 = time.process_time()
    for t in T:
        static_state(scene, t)
    static_us.append((time.process_time() - t0) / n_designs * 1e6)
md_s = []
t1, d1 = designs["nand_s1"]
s1 = static_state(scene, t1)
md_gains(scene, s1, t1, d1, [10.0], [27])
for rep in range(5):
    t0 = time.process_time()
    md_gains(scene, static_state(scene, T[rep]), T[rep], ports[rep], [10.0], [27])
    md_s.append(time.process_time() - t0)
cost = {"linear_us_per_evaluation": float(np.median(lin_us)), "static_us": float(np.median(static_us)),
        "md_s_per_evaluation": float(np.median(md_s)),
        "md_over_linear": float(np.median(md_s) / (np.median(lin_us) * 1e-6)),
        "authors_20s_over_linear": float(20.0 / (np.median(lin_us) * 1e-6)), "designs": n_designs}

# ---- 2. amplitude -----------------------------------------------------------------------------
amps = np.logspace(-5, -2, 13)
amp_rows = []
for name, w in (("nand_s1", 10.0), ("poly", 10.0), ("poly", 20.0), ("nand_s3", 30.0)):
    t, d = designs[name]
    s = static_state(scene, t)
    outs = [27]
    g_lin = linear_gains(scene, s, t, d, [w], outs)[0, 0]
    g_ver = linear_gains(scene, s, t, d, [w], outs, dt=dt)[0, 0]
    for A in amps:
        g_md, opened = md_gains(scene, s, t, d, [w], outs, amplitude=A, with_opened=True)
        g_md = g_md[0, 0]
        amp_rows.append({"design": name, "omega": w, "amplitude": float(A),
                         "linear": float(np.abs(g_md - g_lin).max() / np.abs(g_md).max()),
                         "verlet": float(np.abs(g_md - g_ver).max() / np.abs(g_md).max()),
                         "contacts_opened": int(opened.max())})

# ---- 3. gap to the published gains ----------------------------------------------------------------
pub = []
for f in ("frequency_sweep.csv", "output_sweep.csv"):
    for r in rows(f):
        if f == "output_sweep.csv" and not (r["config"] == "poly" and float(r["omega"]) == 20.0):
            continue
        pub.append((r["config"], float(r["omega"]), int(r["output"]), np.array([float(r[c]) for c in CASES])))
gaps = {"md": [], "linear": [], "verlet": []}
where = []
for name in sorted({p[0] for p in pub}):
    t, d = designs[name]
    s = static_state(scene, t)
    mine = [p for p in pub if p[0] == name]
    for w in sorted({p[1] for p in mine}):
        sel = [p for p in mine if p[1] == w]
        outs = [p[2] for p in sel]
        g = {"md": md_gains(scene, s, t, d, [w], outs)[0], "linear": linear_gains(scene, s, t, d, [w], outs)[0],
             "verlet": linear_gains(scene, s, t, d, [w], outs, dt=dt)[0]}
        for j, p in enumerate(sel):
            for m in gaps:
                gaps[m].append(np.abs(g[m][j] - p[3]) / np.maximum(p[3], 0.05))
            where.append((name, w, p[2], float(gaps["linear"][-1].max())))
stats = {m: {"median": float(np.median(np.concatenate(v))), "p90": float(np.percentile(np.concatenate(v), 90)),
             "max": float(np.concatenate(v).max()), "values": int(np.concatenate(v).size)} for m, v in gaps.items()}
worst = sorted(where, key=lambda x: -x[3])[:8]

report = {"cost": cost, "amplitude": amp_rows, "published_gap": stats,
          "linear_worst": [{"design": a, "omega": b, "output": c + 1, "gap": e} for a, b, c, e in worst],
          "seconds": time.perf_counter() - t_start, "numba_threads": 1}
print(json.dumps(report, indent=1))

if plot:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    ax = axes[0]
    for key in sorted({(r["design"], r["omega"]) for r in amp_rows}):
        sel = [r for r in amp_rows if (r["design"], r["omega"]) == key]
        A = [r["amplitude"] for r in sel]
        line, = ax.loglog(A, [r["linear"] for r in sel], "-o", ms=3, label=f"{key[0]} w={key[1]:g}: linear")
        ax.loglog(A, [r["verlet"] for r in sel], "--s", ms=3, color=line.get_color(), label="  verlet")
        for r in sel:
            if r["contacts_opened"]:
                ax.plot(r["amplitude"], r["verlet"], "kx", ms=7)
    ax.axvline(1e-3, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("drive amplitude A")
    ax.set_ylabel("max |g_md - g_model| / max g_md")
    ax.set_title("md against the linear models (x: a contact opens)", fontsize=9)
    ax.legend(fontsize=6, ncol=2)
    ax = axes[1]
    for m, style in (("md", "o"), ("linear", "s"), ("verlet", "^")):
        v = np.sort(np.concatenate(gaps[m]))
        ax.loglog(v, np.linspace(0, 1, v.size), style, ms=2, label=m)
    ax.set_xlabel("|g - g_published| / max(g_published, 0.05)")
    ax.set_ylabel("fraction of the published gains")
    ax.set_title(f"gap to the published gains ({stats['md']['values']} values)", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(plot, dpi=130)
