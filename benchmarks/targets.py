"""The performance issue's targets against the parts of a default solve that cannot be skipped.

One core, N seeded random genomes of the paper's scene, every configuration R times,
interleaved so that drift on a shared host hits all alike. Timed through the public settings:

* ``hand-over``: FIRE from the touching lattice to the hand-over residual (SWITCH_TOL F_i),
  the dynamics that picks md's basin; no faithful solve found so far does less;
* ``answer``: the default without its second opinion (hand-over, Newton polish, stability);
* ``default``: the default solver, second opinions included;
* ``static``: Newton from the pre-compressed lattice, the cheapest solve there is (not
  faithful: it lands in another basin for 1 pattern in 3,300);
* ``fire``: FIRE to 1e-12 F_i, the yardstick of the 10x target.

It then says what each target needs: the per-solve time it allows, set against these
medians, and the speed-up over FIRE that any solver running the hand-over can reach at most
(FIRE's time over the hand-over's). Projections to 300,000 genomes and to the enumeration's
4,198,400 mirror-distinct patterns assume both cores run at the one-core rate.
Usage: python benchmarks/targets.py [N] [R] (default 1024 genomes, 5 repeats)."""
import json
import sys
import time

import numba
import numpy as np

import granforce
from granforce.dem.relax.protocol import SWITCH_TOL

n = int(sys.argv[1]) if len(sys.argv) > 1 else 1024
repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 5
numba.set_num_threads(1)
scene = granforce.paper_scene()
genomes = np.random.default_rng(1).integers(0, 2, (n, scene.n)).astype(np.uint8)
CONFIGS = {
    "hand-over": granforce.SolverSettings(method="fire", tol=SWITCH_TOL),
    "answer": granforce.SolverSettings(probe=False),
    "default": granforce.SolverSettings(),
    "static": granforce.SolverSettings(method="static"),
    "fire": granforce.SolverSettings(method="fire", tol=1e-12),
}
for settings in CONFIGS.values():  # compile
    granforce.solve(scene, genomes[:4], settings)
times = {name: [] for name in CONFIGS}
steps = {}
for _ in range(repeats):
    for name, settings in CONFIGS.items():
        t = time.perf_counter()
        result = granforce.solve(scene, genomes, settings)
        times[name].append((time.perf_counter() - t) / n * 1e6)
        steps[name] = float(np.median(result.iterations))
us = {name: float(np.median(t)) for name, t in times.items()}
CORES = 2
ENUMERATED = 4_198_400


def wall(per_solve_us, solves):
    return per_solve_us * solves / CORES / 1e6


report = {
    "n": n, "repeats": repeats, "threads": 1,
    "median_us": {name: round(v, 1) for name, v in us.items()},
    "median_steps": {"hand-over": steps["hand-over"], "fire": steps["fire"]},
    "targets": {
        "default <= 25 us a solve": {"needs_us": 25.0, "default_us": round(us["default"], 1),
                                     "hand_over_alone_us": round(us["hand-over"], 1),
                                     "static_alone_us": round(us["static"], 1)},
        ">= 10x faster than fire": {"default_speedup": round(us["fire"] / us["default"], 2),
                                    "at_most_with_hand_over": round(us["fire"] / us["hand-over"], 2)},
        "300,000 genomes well under 10 s": {"default_s": round(wall(us["default"], 300_000), 1),
                                            "answer_alone_s": round(wall(us["answer"], 300_000), 1),
                                            "hand_over_alone_s": round(wall(us["hand-over"], 300_000), 1)},
        "enumeration <= 180 s": {"needs_us": round(180 / ENUMERATED * CORES * 1e6, 1),
                                 "default_s": round(wall(us["default"], ENUMERATED)),
                                 "answer_alone_s": round(wall(us["answer"], ENUMERATED))},
    },
}
print(json.dumps(report, indent=1))
