"""Which relaxer reaches md's basin? An exhaustive cross-check over every mirror-distinct
pattern of the paper's scene.

Solves all 2^23 patterns (mirror pairs once) with the default, FIRE alone (the default with
its second opinion switched off), the static Newton and the gradient flow; runs md from the
touching lattice to 1e-11 F_i wherever one of them disagrees with the default; and counts,
for each, the patterns where it is not in md's basin. A pattern where all four agree and md
does not is out of its reach. About 15 minutes on 2 cores.
Usage: python benchmarks/basin_audit.py [--stride S] [--out runs/basin_audit.json]
(--stride 64 samples every 64th pattern for a quick look).
"""
import argparse
import json
import time

import numpy as np

import granforce
from granforce.design.exhaustive import canonical_indices, genomes_of
from granforce.genome import genome_to_str

DISTINCT = 1e-8  # bottom-force difference (over F_i) that makes two states different

parser = argparse.ArgumentParser()
parser.add_argument("--stride", type=int, default=1)
parser.add_argument("--out", default="runs/basin_audit.json")
args = parser.parse_args()

scene = granforce.paper_scene()
idx = canonical_indices(scene.n, scene.rows)[:: args.stride]
methods = {"default": granforce.SolverSettings(), "fire": granforce.SolverSettings(probe=False), "static": granforce.SolverSettings(method="static"),
           "flow": granforce.SolverSettings(method="flow")}
forces = {m: np.full((idx.size, scene.n_bottom), np.nan) for m in methods}
t0 = time.perf_counter()
chunk = 1 << 15
for start in range(0, idx.size, chunk):
    g = genomes_of(idx[start:start + chunk], scene.n)
    for name, settings in methods.items():
        r = granforce.solve(scene, g, settings)
        forces[name][start:start + chunk] = np.where(r.converged[:, None], r.forces, np.nan)
    print(f"{min(start + chunk, idx.size)}/{idx.size} patterns, {time.perf_counter() - t0:.0f} s", flush=True)


def differs(a, b):
    return ~(np.abs(a - b).max(axis=1) <= DISTINCT)  # NaN (not converged) counts as different


suspects = np.flatnonzero(differs(forces["fire"], forces["default"]) | differs(forces["static"], forces["default"])
                          | differs(forces["flow"], forces["default"]))
md = granforce.solve(scene, genomes_of(idx[suspects], scene.n), granforce.SolverSettings(method="md", tol=1e-11))
md_forces = np.where(md.converged[:, None], md.forces, np.nan)
report = {"patterns": int(idx.size), "stride": args.stride, "suspects_md_checked": int(suspects.size),
          "md_not_converged": int((~md.converged).sum()), "seconds": time.perf_counter() - t0}
for name in methods:
    wrong = md.converged & differs(forces[name][suspects], md_forces)
    report[f"{name}_not_in_md_basin"] = int(wrong.sum())
default_wrong = md.converged & differs(forces["default"][suspects], md_forces)
report["default_misses"] = [
    {"genome": genome_to_str(genomes_of(idx[[suspects[i]]], scene.n)[0]),
     "static_sees_md": bool(~differs(forces["static"][suspects[[i]]], md_forces[[i]])[0]),
     "flow_sees_md": bool(~differs(forces["flow"][suspects[[i]]], md_forces[[i]])[0])}
    for i in np.flatnonzero(default_wrong)]
print(json.dumps({k: v for k, v in report.items() if k != "default_misses"}, indent=1))
with open(args.out, "w") as fh:
    json.dump(report, fh, indent=1)
