"""What the contact report costs beside the solve (docs/design.md, "What a solved state reports").

Solves N seeded random patterns of the paper's scene with the default solver, then computes
their contact report (granforce.dem.geometry.network.particle_loads: every particle's largest and summed
contact force, every wall's force per particle) from the solved states, R times each, on one
core. Prints the medians in us per genome and the report's share of the solve.
Usage: python benchmarks/contact_report.py [N] [R] (default 2000 genomes, 5 repeats)."""
import json
import sys
import time

import numba
import numpy as np

import granforce
from granforce.dem.geometry.network import particle_loads

n = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 5
numba.set_num_threads(1)
scene = granforce.paper_scene()
genomes = np.random.default_rng(1).integers(0, 2, (n, scene.n)).astype(np.uint8)
r = granforce.solve(scene, genomes[:70])   # compile both
particle_loads(scene, genomes[:70], r.q)
solve_us, report_us = [], []
for _ in range(repeats):
    t = time.perf_counter()
    r = granforce.solve(scene, genomes)
    solve_us.append((time.perf_counter() - t) / n * 1e6)
    t = time.perf_counter()
    particle_loads(scene, genomes, r.q)
    report_us.append((time.perf_counter() - t) / n * 1e6)
solve_med, report_med = float(np.median(solve_us)), float(np.median(report_us))
print(json.dumps({"n": n, "repeats": repeats, "threads": 1, "solve_us_per_genome": round(solve_med, 1),
                  "report_us_per_genome": round(report_med, 2),
                  "report_over_solve": round(report_med / solve_med, 4)}))
