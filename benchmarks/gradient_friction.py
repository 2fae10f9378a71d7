"""The gradient design with friction against the certified optimum and AFPO (docs/design.md,
"With friction").

A 12-disk file (granforce pack --n 12 --seed 1, tests/test_composed_friction_search.py's P12) in a
box closed 0.02 D, Hertz contacts, Mindlin friction at mu = 0.3, the floor force of bottom disk 2
maximised. `enumerate` relaxes all 4,096 patterns along their own paths and certifies the best;
then, for each seed, `evolve --algorithm gradient` with a budget of B evaluations (the sticking
tangent's dO/dk ranks its flips, granforce.design.friction.gradient) and AFPO with population P for
B // P generations. Reported: the certified optimum and its CPU seconds, each run's best value,
whether it is the optimum, and the evaluations to it.

Usage: python benchmarks/gradient_friction.py [--budget 100] [--population 10] [--seeds 1-5]
Prints one JSON object and a markdown table; about 40 s on one core (11 processes, each importing granforce).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.test_composed_friction_search import P12  # noqa: E402

CONFIG = """scene:
  disks: p12.csv
  contact: hertz
  boundary: {{x: walls, top: fixed, compression: 0.02}}
  friction: {{mu: 0.3}}
solver: {{tol: 1.0e-10}}
afpo: {{population: {population}, generations: {generations}, seed: 1}}
objectives:
  - {{name: F, kind: force, particles: [2]}}
"""


def _json(args, cwd) -> dict:
    out = subprocess.run([sys.executable, "-m", "granforce", *args, "--json"], cwd=cwd, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=int, default=100)
    ap.add_argument("--population", type=int, default=10)
    ap.add_argument("--seeds", default="1-5")
    a = ap.parse_args()
    lo, hi = (int(x) for x in a.seeds.split("-"))
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "p12.csv").write_text(P12)
        (Path(tmp) / "box.yaml").write_text(CONFIG.format(population=a.population,
                                                          generations=a.budget // a.population))
        enum = _json(["enumerate", "box.yaml"], tmp)
        best = enum["optimum"]["value"]
        rows = []
        for seed in range(lo, hi + 1):
            g = _json(["evolve", "box.yaml", "--algorithm", "gradient", "--evaluations", str(a.budget),
                       "--seed", str(seed)], tmp)
            f = _json(["evolve", "box.yaml", "--seed", str(seed)], tmp)
            for name, run in (("gradient", g), ("afpo", f)):
                value = run["best"]["objectives"]["F"]
                rows.append({"seed": seed, "algorithm": name, "best": value, "evaluations": run["evaluations"],
                             "at_optimum": abs(value - best) <= 1e-12 * best,
                             "evaluations_to_best": run["evaluations_to_best"]})
    out = {"patterns": enum["patterns"], "optimum": enum["optimum"], "enumerate_seconds": enum["seconds"],
           "runs": rows}
    print(json.dumps(out))
    print(f"\ncertified optimum {best:.10g} ({enum['optimum']['genome']}), {enum['patterns']:,} patterns "
          f"relaxed in {enum['seconds']:.1f} s\n")
    print("| algorithm | seed | evaluations | best F / (k_soft D^2) | at the optimum | evaluations to its best |")
    print("|---|---|---|---|---|---|")
    for r in sorted(rows, key=lambda r: (r["algorithm"] != "gradient", r["seed"])):
        print(f"| {r['algorithm']} | {r['seed']} | {r['evaluations']} | {r['best']:.10g} | "
              f"{'yes' if r['at_optimum'] else 'no'} | {r['evaluations_to_best']} |")


if __name__ == "__main__":
    main()
