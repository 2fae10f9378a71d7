"""Welch et al. 2025's static gates, reproduced and searched at 2% of their budget (docs/gates.md).

For every gate (AND, OR, XOR, NAND) x condition (stiffness or size encoding; with its own genes
only, or with both), seeds 1-5 of AFPO and of the gradient design, 2,000 designs each, beside
their 30 seeds' final fitness (tests/data/welch2025/results.csv). Where their best is >= 5 (an
off-output at or near zero) the searches are also run on the margin.

    python benchmarks/gates_welch.py --out runs/gates_welch [--jobs 2] [--figure docs/img/gates_welch.png]

Run files are kept in --out; a rerun reads the finished ones (one JSON a run).
"""
from __future__ import annotations

import argparse
import csv
import json
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
THEIRS = ROOT / "tests" / "data" / "welch2025" / "results.csv"
GATES = ("AND", "OR", "XOR", "NAND")
CONDITIONS = (("stiffness", "stiffness"), ("stiffness", "both"), ("size", "size"), ("size", "both"))
PERFECT_FROM = 5.0   # their log ratio at or above this: an off-output at or near zero


def their_table() -> dict:
    """{(gate, encoding, genes): [30 values]}, genes 'stiffness', 'size' or 'both'."""
    out: dict = {}
    for r in csv.DictReader(THEIRS.open()):
        genes = "both" if r["stiffness"] == r["size"] == "True" else ("stiffness" if r["stiffness"] == "True" else "size")
        out.setdefault((r["gate"], r["encoding"], genes), []).append(float(r["fitness_gen_100"]))
    return out


def cell_config(gate: str, encoding: str, genes: str, measure: str) -> str:
    from granforce.config.load import read_yaml

    cfg = read_yaml((ROOT / "configs" / f"welch_{encoding}.yaml").read_text())
    if genes == "stiffness":
        cfg["design"]["expansion"] = 0.0
    elif genes == "size":
        cfg["design"]["stiffness"] = 10.0      # their fixed stiffness where it is no gene
    cfg["objectives"] = [o | {"measure": measure} for o in cfg["objectives"] if o["name"] == gate]
    return yaml.safe_dump(cfg, sort_keys=False)


def run_one(task) -> dict:
    gate, encoding, genes, measure, algorithm, seed, evaluations, out = task
    path = Path(out) / f"{gate}_{encoding}_{genes}_{measure}_{algorithm}_s{seed}.json"
    if path.exists():
        return json.loads(path.read_text())
    from granforce.config.load import parse_config
    from granforce.pipeline.gates import run_seed

    text = cell_config(gate, encoding, genes, measure)
    cfg = parse_config(text)
    start = time.perf_counter()
    summary = run_seed(cfg, text, seed, algorithm, gate, evaluations)
    summary.update(gate=gate, encoding=encoding, genes=genes, measure=measure, wall_s=time.perf_counter() - start)
    path.write_text(json.dumps(summary))
    return summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "gates_welch")
    ap.add_argument("--seeds", default="1-5")
    ap.add_argument("--evaluations", type=int, default=2000)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--algorithms", default="afpo,gradient")
    ap.add_argument("--figure", type=Path)
    args = ap.parse_args()
    lo, hi = (int(v) for v in args.seeds.split("-"))
    args.out.mkdir(parents=True, exist_ok=True)
    theirs = their_table()
    tasks = []
    for gate in GATES:
        for encoding, genes in CONDITIONS:
            measures = ["welch"] + (["margin"] if max(theirs[(gate, encoding, genes)]) >= PERFECT_FROM else [])
            for measure in measures:
                for algorithm in args.algorithms.split(","):
                    for seed in range(lo, hi + 1):
                        tasks.append((gate, encoding, genes, measure, algorithm, seed, args.evaluations, str(args.out)))
    with ProcessPoolExecutor(args.jobs) as pool:
        runs = list(pool.map(run_one, tasks))
    rows = summarise(runs, theirs)
    (args.out / "summary.json").write_text(json.dumps(rows, indent=1))
    print_table(rows)
    if args.figure:
        figure(runs, theirs, args.figure)


def summarise(runs: list, theirs: dict) -> list:
    rows = []
    for gate in GATES:
        for encoding, genes in CONDITIONS:
            them = theirs[(gate, encoding, genes)]
            row = {"gate": gate, "encoding": encoding, "genes": genes, "their_best": max(them),
                   "their_median": statistics.median(them), "their_seeds": len(them)}
            for r in runs:
                if (r["gate"], r["encoding"], r["genes"]) != (gate, encoding, genes):
                    continue
                key = f"{r['algorithm']}_{r['measure']}"
                entry = row.setdefault(key, {"welch": [], "margin": [], "perfect": [], "to_best": [], "seconds": [],
                                             "to_their_best": [], "to_their_median": []})
                best = r["best"]["objectives"]
                entry["welch"].append(best[gate] if r["measure"] == "welch" else None)
                entry["margin"].append(_margin(r, gate))
                entry["perfect"].append(_perfect(r, gate))
                entry["to_best"].append(r["evaluations_to_best"])
                entry["seconds"].append(round(r["wall_s"], 1))
                if r["measure"] == "welch":
                    for name, target in (("to_their_best", row["their_best"]), ("to_their_median", row["their_median"])):
                        hit = [e for e, v in r["improvements"] if v >= target]
                        entry[name].append(hit[0] if hit else None)
            for key in ("afpo_welch", "gradient_welch"):
                e = row.get(key)
                if e:
                    values = [v for v in e["welch"] if v is not None]
                    e["best"] = max(values)
                    e["median"] = statistics.median(values)
                    e["at_their_median"] = sum(v >= row["their_median"] for v in values)
                    # equal to their best within the solves' resolution counts as reaching it
                    e["reaches_their_best"] = e["best"] >= row["their_best"] - 1e-9
            rows.append(row)
    return rows


def _perfect(run: dict, gate: str) -> bool:
    """Every off-output zero within the solve's resolution (granforce.pipeline.gates.perfect_gate:
    1e-12 of max k times the mean diameter), every on-output above it."""
    import numpy as np

    from granforce.design.gate_measures import truth_table

    cases = ("00", "01", "10", "11")
    out = np.abs([run["best"]["outputs"][c] for c in cases])
    k_max = max(run["best"]["stiffness"] + ([10.0] if run["encoding"] == "stiffness" else []))
    diameter = 1.0 + float(np.mean(run["best"]["expansion"]))
    zero = 1e-12 * k_max * diameter
    on = truth_table(gate, cases) == 1
    return bool(np.all(out[~on] <= zero) and np.all(out[on] > zero))


def _margin(run: dict, gate: str) -> float:
    """The margin of a run's best design (from its outputs), whatever it was searched on."""
    from granforce.design.gate_measures import gate_value, truth_table
    import numpy as np

    cases = ("00", "01", "10", "11")
    out = np.array([run["best"]["outputs"][c] for c in cases])
    return float(gate_value("margin", truth_table(gate, cases), out))


def print_table(rows: list) -> None:
    print("| gate | encoding | genes | their best | their median | AFPO best | AFPO median | >= their median | "
          "gradient best | gradient median | >= their median |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        a, g = r.get("afpo_welch", {}), r.get("gradient_welch", {})
        print(f"| {r['gate']} | {r['encoding']} | {r['genes']} | {r['their_best']:.4f} | {r['their_median']:.4f} | "
              f"{a.get('best', float('nan')):.4f} | {a.get('median', float('nan')):.4f} | {a.get('at_their_median', '-')}/5 | "
              f"{g.get('best', float('nan')):.4f} | {g.get('median', float('nan')):.4f} | {g.get('at_their_median', '-')}/5 |")


def figure(runs: list, theirs: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(len(GATES), len(CONDITIONS), figsize=(13, 11), squeeze=False)
    for i, gate in enumerate(GATES):
        for j, (encoding, genes) in enumerate(CONDITIONS):
            ax = axes[i][j]
            them = theirs[(gate, encoding, genes)]
            groups = [("Welch et al.\n30 seeds, 100k", them)]
            for algorithm in ("afpo", "gradient"):
                vals = [r["best"]["objectives"][gate] for r in runs
                        if (r["gate"], r["encoding"], r["genes"], r["measure"], r["algorithm"])
                        == (gate, encoding, genes, "welch", algorithm)]
                groups.append((f"granforce {algorithm}\n5 seeds, 2k", vals))
            for x, (label, vals) in enumerate(groups):
                jitter = np.random.default_rng(x).uniform(-0.15, 0.15, len(vals))
                ax.plot(np.full(len(vals), x) + jitter, vals, "o", ms=4, alpha=0.7)
                if vals:
                    ax.hlines(statistics.median(vals), x - 0.3, x + 0.3, colors="k", lw=1)
            ax.set_xticks(range(len(groups)), [g[0] for g in groups], fontsize=7)
            ax.set_title(f"{gate}, {encoding} encoding, {genes} genes", fontsize=9)
            ax.set_ylabel("log ratio (welch)", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
