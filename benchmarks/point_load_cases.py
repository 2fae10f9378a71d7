"""The hard point-load cases of issue 14, by md (the paper's protocol) and by the default.

A press on one end disk of the top row (particle 19 or 20, 1-based) can slide a disk into the
gap a short row leaves at the side wall. For each case, N seeded random patterns: md's and
the default's largest disk displacement from the lattice (units of D), how many states are
flagged rearranged, how many converged, and the largest difference between the two
solvers' bottom forces (/ F_i) and states where both converged.
Usage: python benchmarks/point_load_cases.py [N] (default 30 patterns)."""
import json
import sys
import time

import numpy as np

import granforce

n = int(sys.argv[1]) if len(sys.argv) > 1 else 30
paper = granforce.paper_scene()
CASES = {  # name: (top, {0-based particle: (fx, fy)})
    "p19_0.004_over_0.001": (0.001, {18: (0.0, -0.004)}),
    "p20_0.002_over_0.001": (0.001, {19: (0.0, -0.002)}),
    "p20_0.002_over_0.002": (0.002, {19: (0.0, -0.002)}),
    "p19_0.002_over_0.002": (0.002, {18: (0.0, -0.002)}),
}
genomes = np.random.default_rng(30).integers(0, 2, (n, paper.n)).astype(np.uint8)


def moved(scene, q):
    d = (q[:, :2 * scene.n] - scene.q0[:2 * scene.n]).reshape(len(q), scene.n, 2)
    return np.hypot(d[..., 0], d[..., 1]).max(axis=1)


report = {"n": n, "seed": 30}
for name, (top, points) in CASES.items():
    scene = paper.with_loads(top, points)
    row = {"f_in": scene.f_in}
    results = {}
    for method in ("md", "newton"):
        t = time.perf_counter()
        r = granforce.solve(scene, genomes, granforce.SolverSettings(method=method))
        results[method] = r
        mv = moved(scene, r.q)
        row[method] = {"s": round(time.perf_counter() - t, 2), "converged": int(r.converged.sum()),
                       "rearranged": int(r.rearranged.sum()), "max_move_D": round(float(mv.max()), 3),
                       "max_move_not_rearranged_D": round(float(mv[~r.rearranged].max(initial=0)), 3),
                       "multistable": int(r.multistable.sum()), "decided_by_md": int(r.decided_by_md.sum())}
    md, dflt = results["md"], results["newton"]
    both = md.converged & dflt.converged
    row["both_converged"] = int(both.sum())
    row["same_flag"] = int(np.sum(md.rearranged == dflt.rearranged))
    row["max_force_diff"] = float(np.abs(md.forces[both] - dflt.forces[both]).max(initial=0))
    row["force_diff_over_1e-6"] = int(np.sum(np.abs(md.forces[both] - dflt.forces[both]).max(axis=1) > 1e-6))
    row["max_state_diff_D"] = float(np.abs(md.q[both] - dflt.q[both]).max(initial=0))
    report[name] = row
    print(name, json.dumps(row), flush=True)
print(json.dumps(report))
