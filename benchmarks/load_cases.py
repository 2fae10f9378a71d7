"""What a load case costs: one solve of N genomes per case, on one core.

Solves N seeded random genomes with the default method under the paper's scene, under each
of the router's two cases (a press of 0.002 on particle 19 or 23 over a top load of 0.002),
and under both cases one after the other, R times each, interleaved so that drift on a
shared host hits all alike; with point loads it also runs the lanes off, to show what the
lanes are worth there. Prints medians (us per genome and case) and the ratio of the
two-case solve to the paper's one-case solve.
Usage: python benchmarks/load_cases.py [N] [R] (default 512 genomes, 5 repeats)."""
import json
import sys
import time

import numba
import numpy as np

import granforce

n = int(sys.argv[1]) if len(sys.argv) > 1 else 512
repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 5
numba.set_num_threads(1)
paper = granforce.paper_scene()
left = paper.with_loads(0.002, {18: (0.0, -0.002)})
right = paper.with_loads(0.002, {22: (0.0, -0.002)})
genomes = np.random.default_rng(1).integers(0, 2, (n, paper.n)).astype(np.uint8)
DEFAULT = granforce.SolverSettings()
NO_LANES = granforce.SolverSettings(lanes=False)
runs = {
    "paper": lambda: [granforce.solve(paper, genomes, DEFAULT)],
    "left": lambda: [granforce.solve(left, genomes, DEFAULT)],
    "right": lambda: [granforce.solve(right, genomes, DEFAULT)],
    "left_no_lanes": lambda: [granforce.solve(left, genomes, NO_LANES)],
    "two_cases": lambda: [granforce.solve(left, genomes, DEFAULT), granforce.solve(right, genomes, DEFAULT)],
}
for scene in (paper, left):
    granforce.solve(scene, genomes[:70], DEFAULT)  # compile, and warm the lanes
times = {name: [] for name in runs}
out = {}
for _ in range(repeats):
    for name, run in runs.items():
        t = time.perf_counter()
        out[name] = run()
        times[name].append((time.perf_counter() - t) / n * 1e6)
med = {name: float(np.median(v)) for name, v in times.items()}
report = {"n": n, "repeats": repeats, "threads": 1,
          "us_per_genome": {name: round(v, 1) for name, v in med.items()},
          "two_cases_over_paper": round(med["two_cases"] / med["paper"], 2),
          "two_cases_over_left_plus_right": round(med["two_cases"] / (med["left"] + med["right"]), 2),
          "lanes_speedup_with_points": round(med["left_no_lanes"] / med["left"], 2)}
for name in ("paper", "left", "right"):
    r = out[name][0]
    report[f"{name}_flags"] = {"converged": int(r.converged.sum()), "doubt": int(r.doubt.sum()),
                               "decided_by_md": int(r.decided_by_md.sum()), "rearranged": int(r.rearranged.sum())}
print(json.dumps(report))
