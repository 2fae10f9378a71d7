"""A success table in the manner of Rocks et al. (PNAS 2017): for random (source, target) pairs
of a lattice, the fraction in which a design brings the target disk's largest contact force to
at most RATIO times its all-soft value within a budget of evaluations, for the gradient design
and for AFPO (docs/design.md, "Gradient design").

A pair: the source, a disk of the top row pressed by a point load of F_i / 4 on top of the wall's
load F_i (a press of F_i itself rearranges the lattice and takes a solve ~100 times as long); the
target, a disk off the top and bottom rows. Both are drawn from numpy's default_rng(SEED); pair i
runs both algorithms with seed i + 1, AFPO with population P for B // P generations. The lattices
are benchmarks/scale.py's (rows L, L-1, ..., load 0.002 L). Nothing is written but OUT.json.

Usage: python benchmarks/gradient_success.py [--sizes 105] [--pairs 50] [--budget 100]
       [--population 10] [--ratio 0.5] [--seed 1] [--out runs/gradient_success.json]"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from granforce.config import parse_config  # noqa: E402
from granforce.pipeline.gradient_run import design  # noqa: E402
from granforce.config import problem_from_config  # noqa: E402
from granforce.pipeline.evolve import evolve  # noqa: E402
from granforce.design.evaluate import simulate_genomes  # noqa: E402

# (L, R) of the lattices: N = ceil(R / 2) L + floor(R / 2) (L - 1)
LATTICES = {105: (10, 11), 410: (20, 21), 1007: (31, 33)}   # benchmarks/scale.py SIZES


def pairs(n_disks: int, rows: list, count: int, rng) -> list:
    top = list(range(n_disks - rows[-1] + 1, n_disks + 1))
    inner = list(range(rows[0] + 1, n_disks - rows[-1] + 1))
    return [(int(rng.choice(top)), int(rng.choice(inner))) for _ in range(count)]


def config_text(rows: list, load: float, source: int, target: int) -> str:
    return (f"scene:\n  rows: {rows}\n  k_ratio: 3.0\n  load: {load}\n"
            f"load_cases:\n  - {{name: press, top: {load}, points: {{{source}: [0, {-load / 4}]}}}}\n"
            f"objectives:\n  - {{name: S{target}, kind: contact, particles: [{target}], measure: max, "
            "sense: min, case: press}\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="105")
    ap.add_argument("--pairs", type=int, default=50)
    ap.add_argument("--budget", type=int, default=100)
    ap.add_argument("--population", type=int, default=10)
    ap.add_argument("--ratio", type=float, default=0.5)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=ROOT / "runs/gradient_success.json")
    args = ap.parse_args(argv)
    out = {"ratio": args.ratio, "budget": args.budget, "population": args.population, "sizes": {}}
    lines = ["| N | pairs | budget | gradient: reached | AFPO: reached | gradient's median best / all soft | "
             "AFPO's | seconds |", "|---|---|---|---|---|---|---|---|"]
    for n_disks in (int(x) for x in args.sizes.split(",")):
        L, R = LATTICES[n_disks]
        rows = [L if j % 2 == 0 else L - 1 for j in range(R)]
        assert sum(rows) == n_disks
        load = round(0.002 * L, 6)
        rng = np.random.default_rng(args.seed)
        t0 = time.perf_counter()
        results = []
        for i, (source, target) in enumerate(pairs(n_disks, rows, args.pairs, rng)):
            text = config_text(rows, load, source, target)
            cfg = parse_config(text, f"pair {i}")
            prob = problem_from_config(cfg, None, "evolve")
            soft = float(simulate_genomes(prob.scenes, np.zeros((1, n_disks), np.uint8), prob.settings,
                                          prob.specs).objectives[0, 0])
            g = design(cfg, text, i + 1, None, args.budget)
            a = evolve(cfg, text, i + 1, None, population=args.population,
                       generations=args.budget // args.population)
            name = f"S{target}"
            row = {"source": source, "target": target, "all_soft": soft,
                   "gradient": g.best["objectives"][name] / soft, "afpo": a.best["objectives"][name] / soft,
                   "gradient_evaluations": g.evaluations, "afpo_evaluations": a.evaluations}
            results.append(row)
            print(json.dumps(row), flush=True)
        secs = time.perf_counter() - t0
        gr = np.array([r["gradient"] for r in results])
        af = np.array([r["afpo"] for r in results])
        out["sizes"][n_disks] = {"pairs": results, "seconds": secs}
        lines.append(f"| {n_disks} | {len(results)} | {args.budget} | {(gr <= args.ratio).mean():.2f} | "
                     f"{(af <= args.ratio).mean():.2f} | {np.median(gr):.3f} | {np.median(af):.3f} | {secs:.0f} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
