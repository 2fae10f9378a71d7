"""SIMD lanes against one genome at a time: the same bits, how much faster.

Solves N seeded random genomes of the paper's scene on one core, with the relaxations from the
touching lattice in lanes (the default) and without, for the default method and for FIRE, R
times each, interleaved so that drift on a shared host hits both alike. Prints medians, their
ratio, and whether every output array is bitwise the same.
Usage: python benchmarks/lanes.py [N] [R] (default 1024 genomes, 5 repeats)."""
import json
import sys
import time

import numba
import numpy as np

import granforce

n = int(sys.argv[1]) if len(sys.argv) > 1 else 1024
repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 5
numba.set_num_threads(1)
scene = granforce.paper_scene()
genomes = np.random.default_rng(1).integers(0, 2, (n, scene.n)).astype(np.uint8)
FIELDS = ("q", "forces", "alt_forces", "status", "residual", "iterations", "stable", "multistable", "doubt",
          "decided_by_md")
report = {"n": n, "repeats": repeats, "threads": 1}
for method in ("newton", "fire"):
    times = {True: [], False: []}
    results = {}
    for lanes in (True, False):
        granforce.solve(scene, genomes[:4], granforce.SolverSettings(method=method, lanes=lanes))
    for _ in range(repeats):
        for lanes in (True, False):
            t = time.perf_counter()
            results[lanes] = granforce.solve(scene, genomes, granforce.SolverSettings(method=method, lanes=lanes))
            times[lanes].append((time.perf_counter() - t) / n * 1e6)
    same = all(np.array_equal(getattr(results[True], f), getattr(results[False], f),
                              equal_nan=getattr(results[True], f).dtype.kind == "f") for f in FIELDS)
    on, off = float(np.median(times[True])), float(np.median(times[False]))
    report[method] = {"us_lanes": round(on, 1), "us_one_at_a_time": round(off, 1), "speedup": round(off / on, 2),
                      "bitwise_same": same}
print(json.dumps(report))
