"""The default solver on a disordered ``pack`` scene (issue 24, sections 1 and 2; docs/scenes.md,
"Solvers").

Usage: python benchmarks/pack_scene.py [--n 1000] [--seed 1] [--patterns 3] [--flips 1,3,10,30,100,500]
                                       [--before] [--batch B] [--json FILE]

Makes ``granforce pack --n N --seed S`` in a temporary folder and solves it at the file's own
load: the pattern the file was jammed with (all soft), and PATTERNS seeded patterns
(numpy default_rng(S)) with each number of stiff disks in FLIPS. For every pattern:

- the static Newton alone from the file's state (granforce.dem.static.large.newton, then its
  stability): CPU time (one core) and whether it reached a stable state;
- the default (``method: newton``): on a file's scene it is that Newton and md from the file's
  state, the paper's protocol, which decides (large._md_decides: md, then the Newton's polish
  and stability). Its CPU time, whether it converged, and where md's state is not the static
  one (``doubt``, the static state kept as ``alt_forces``), the largest |difference| / F_i over
  the bottom disks;
- with --before, the default as it was before the scene's start was its file's state (Newton
  from the uniformly re-compressed file, then md wherever that failed), for the ratio;
- with --batch B, the wall time of one call on B patterns of half the disks stiff with one
  thread and with two (the large path solves a genome a thread), and whether both give the
  same bits.

Prints one JSON object and a markdown table. The machine is shared: quote ratios from one run.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numba
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import granforce.dem.static.large as large  # noqa: E402
from granforce.config import parse_config, scene_from_config  # noqa: E402
from granforce.dem.relax.protocol import precompressed, roundoff_floor  # noqa: E402
from granforce.dem.solve import SolverSettings, solve  # noqa: E402
from granforce.dem.status import CONVERGED  # noqa: E402
from granforce.dem.pack import pack, write_packing  # noqa: E402

TOL = 1e-8


def patterns(n: int, flips: list[int], count: int, seed: int) -> list[tuple[int, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = [(0, np.zeros(n, np.uint8))]
    for f in flips:
        for _ in range(count):
            g = np.zeros(n, np.uint8)
            g[rng.choice(n, f, replace=False)] = 1
            out.append((f, g))
    return out


def timed(fn):
    t = time.process_time()
    out = fn()
    return out, time.process_time() - t


def static_alone(scene, k, settings):
    """(stable, CPU seconds): the default's static Newton alone, from the default's start."""
    t = time.process_time()
    q = large.static_start(scene, k, scene.f_in)
    pk = large.SparsePacking(scene, k)
    floor = roundoff_floor(scene.f_in, k, scene.radius, scene.n_bottom, scene.width, scene.q0[-1])
    status, _, _ = large.newton(q, pk, max(settings.tol * scene.f_in, floor), settings.max_newton,
                                large.max_step(scene.q0))
    stable = status == CONVERGED and large.stability(q, pk)
    return bool(stable), time.process_time() - t


def batch_threads(scene, count: int, seed: int) -> dict:
    """Wall time of one solve call on ``count`` patterns, one thread and two (a genome a thread),
    alternated twice, the better of each; and whether the two gave the same bits."""
    rng = np.random.default_rng(seed + 100)
    genomes = (rng.random((count, scene.n)) < 0.5).astype(np.uint8)
    wall, results = {1: [], 2: []}, {}
    for threads in (1, 2, 1, 2):
        t = time.perf_counter()
        results[threads] = solve(scene, genomes, SolverSettings(tol=TOL, threads=threads))
        wall[threads].append(time.perf_counter() - t)
    numba.set_num_threads(1)
    same = all(np.array_equal(getattr(results[1], f), getattr(results[2], f), equal_nan=True)
               for f in ("q", "forces", "alt_forces", "status", "residual", "iterations"))
    return {"count": count, "wall": {t: min(w) for t, w in wall.items()}, "same_bits": bool(same)}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--patterns", type=int, default=3)
    ap.add_argument("--flips", default="1,3,10,30,100,500")
    ap.add_argument("--before", action="store_true")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--batch", type=int, default=0,
                    help="also time a batch of this many patterns of half the disks stiff, threads 1 and 2")
    args = ap.parse_args(argv)
    numba.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "pack.csv"
        p = pack(args.n, args.seed)
        write_packing(path, p, args.seed, None)
        text = f"scene:\n  disks: {path}\n  load: {p.load!r}\nsolver: {{tol: {TOL:.1e}}}\n"
        scene = scene_from_config(parse_config(text, "pack_scene"))
    settings = SolverSettings(tol=TOL, threads=1)
    solve(scene, np.zeros((1, scene.n), np.uint8), settings)   # compile
    rows = []
    for flips, g in patterns(scene.n, [int(x) for x in args.flips.split(",")], args.patterns, args.seed):
        r, cpu = timed(lambda: solve(scene, g[None], settings))
        stable, cpu_static = static_alone(scene, scene.stiffness(g).astype(float), settings)
        row = {"stiff": flips, "cpu": cpu, "converged": bool(r.converged[0]), "reason": r.reason(0),
               "doubt": bool(r.doubt[0]), "multistable": bool(r.multistable[0]),
               "difference": float(np.abs(r.forces[0] - r.alt_forces[0]).max()) if r.multistable[0] else None,
               "static_stable": stable, "static_cpu": cpu_static}
        if args.before:
            saved = large.static_start
            large.static_start = lambda sc, kk, f_in: precompressed(sc.q0, sc.radius, kk, f_in, sc.width,
                                                                   sc.n_bottom, 1.0)
            try:
                rb, row["before_cpu"] = timed(lambda: solve(scene, g[None], settings))
            finally:
                large.static_start = saved
            row["before_converged"] = bool(rb.converged[0])
        rows.append(row)
        print(json.dumps(row), flush=True)
    table = ["| stiff disks | patterns | static Newton alone: stable | its median CPU | default: converged | "
             "md's state not the static one | largest difference / F_i | default: median CPU |"
             + (" before: median CPU |" if args.before else ""),
             "|---|---|---|---|---|---|---|---|" + ("---|" if args.before else "")]
    for f in sorted({r["stiff"] for r in rows}):
        sel = [r for r in rows if r["stiff"] == f]
        diffs = [r["difference"] for r in sel if r["difference"] is not None]
        cells = [f"{f}", f"{len(sel)}", f"{sum(r['static_stable'] for r in sel)}/{len(sel)}",
                 f"{statistics.median(r['static_cpu'] for r in sel):.3g} s",
                 f"{sum(r['converged'] for r in sel)}/{len(sel)}", f"{sum(r['doubt'] for r in sel)}/{len(sel)}",
                 f"{max(diffs):.1e}" if diffs else "-", f"{statistics.median(r['cpu'] for r in sel):.3g} s"]
        if args.before:
            cells.append(f"{statistics.median(r['before_cpu'] for r in sel):.3g} s")
        table.append("| " + " | ".join(cells) + " |")
    out = {"n": scene.n, "seed": args.seed, "load": p.load, "tol": TOL, "rows": rows, "table": table}
    if args.batch:
        out["batch"] = batch_threads(scene, args.batch, args.seed)
        table.append(f"\nA batch of {args.batch} patterns (half the disks stiff) in one call: "
                     f"{out['batch']['wall'][1]:.1f} s wall on one thread, {out['batch']['wall'][2]:.1f} s on two "
                     f"({out['batch']['wall'][1] / out['batch']['wall'][2]:.2f}x), the same bits: "
                     f"{out['batch']['same_bits']}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    print("\n".join(table))
    return out


if __name__ == "__main__":
    main()
