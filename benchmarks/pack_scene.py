"""The default solver on a disordered ``pack`` scene (issue 24, sections 1 and 2; docs/scenes.md,
"Solvers").

Usage: python benchmarks/pack_scene.py [--n 1000] [--seed 1] [--patterns 3] [--flips 1,3,10,30,100,500]
                                       [--before] [--batch B] [--in-place K] [--in-place-flips 1,3,10,30,100]
                                       [--json FILE]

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
  same bits;
- with --in-place K, K seeded patterns (numpy default_rng(S + 200), K / 5 each of 1, 3, 10, 30
  and 100 stiff disks; --in-place-flips to change them) solved two ways: the file's packing
  switched to the pattern in place (granforce.dem.static.continuation, from the start state
  computed once, its CPU time given apart), and today's default (md decides) beside it. For
  each: CPU time, the steps the continuation took, whether md took a step, and the largest
  |difference| / F_i of its floor forces from the same switch made in 50 equal steps (each a
  fresh sparse Newton from the one before; None where a step of those fails to converge).
  Beside it, the same switch with a step that changed the contact network halved
  (``events=False``, the rule before the event-located steps): its CPU time, its tries, and the
  largest difference of the two ends' floor forces.

Also writes the JSON to runs/pack_scene/summary.json.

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
from granforce.dem.static import continuation  # noqa: E402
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


def fifty_steps(scene, start, k_to, tol_abs, steps=50):
    """The slow path's floor forces: ``steps`` equal stiffness steps, each a fresh sparse Newton
    from the step before; None where a step does not converge to a stable state."""
    q = start.q.copy()
    for s in range(1, steps + 1):
        k = k_to if s == steps else start.k + (k_to - start.k) * (s / steps)
        pk = large.SparsePacking(scene, k)
        status, _, _ = large.newton(q, pk, tol_abs, 200, large.max_step(scene.q0))
        if status != CONVERGED or not large.stability(q, pk):
            return None
    return continuation.floor_forces(scene, k_to, q)


def in_place(scene, count: int, flips: list[int], seed: int, settings) -> dict:
    """The in-place protocol against today's default on the same patterns (module doc)."""
    start, cpu_start = timed(lambda: continuation.file_start(scene, tol=TOL))
    rng = np.random.default_rng(seed + 200)
    rows = []
    for c in range(count):
        f = flips[c * len(flips) // count]
        g = np.zeros(scene.n, np.uint8)
        g[rng.choice(scene.n, f, replace=False)] = 1
        k = scene.stiffness(g).astype(float)
        r, cpu = timed(lambda: continuation.switch_file_state(scene, start, k))
        halved, cpu_halved = timed(lambda: continuation.switch_file_state(scene, start, k, events=False))
        d, cpu_default = timed(lambda: solve(scene, g[None], settings))
        slow = fifty_steps(scene, start, k, continuation.tolerance(scene, k, TOL))
        row = {"stiff": f, "cpu": cpu, "converged": r.converged, "steps": r.steps, "tries": r.tries,
               "depth": r.depth, "md": r.md, "md_steps": r.md_steps, "iterations": r.iterations,
               "changed": r.changed, "halving_cpu": cpu_halved, "halving_tries": halved.tries, "halving_md": halved.md,
               "vs_halving": float(np.abs(r.forces - halved.forces).max()),
               "vs_50_steps": None if slow is None else float(np.abs(r.forces - slow).max()),
               "default_cpu": cpu_default, "default_converged": bool(d.converged[0]),
               "vs_default": float(np.abs(r.forces - d.forces[0]).max())}
        rows.append(row)
        print(json.dumps({"in_place": row}), flush=True)
    newton_only = [r["cpu"] for r in rows if not r["md"]]
    diffs = [r["vs_50_steps"] for r in rows if r["vs_50_steps"] is not None]
    return {
        "patterns": count, "flips": flips, "start_cpu": cpu_start, "start_residual": start.residual,
        "median_cpu": statistics.median(r["cpu"] for r in rows),
        "median_cpu_without_md": statistics.median(newton_only) if newton_only else None,
        "halving_median_cpu": statistics.median(r["halving_cpu"] for r in rows),
        "same_state_as_halving": sum(r["vs_halving"] <= 1e-6 for r in rows),
        "default_median_cpu": statistics.median(r["default_cpu"] for r in rows),
        "one_step": sum(r["steps"] == 1 and not r["md"] for r in rows) / count,
        "split": sum(r["steps"] > 1 for r in rows) / count,
        "md": sum(r["md"] for r in rows) / count,
        "max_vs_50_steps": max(diffs) if diffs else None, "compared_50_steps": len(diffs),
        "rows": rows,
    }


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
    ap.add_argument("--in-place", type=int, default=0,
                    help="also solve this many patterns in place (granforce.dem.static.continuation) beside the default")
    ap.add_argument("--in-place-flips", default="1,3,10,30,100")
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
    if args.in_place:
        ip = out["in_place"] = in_place(scene, args.in_place, [int(x) for x in args.in_place_flips.split(",")],
                                        args.seed, settings)
        table.append("\n| in place: stiff disks | patterns | one solve | split | md took a step | median CPU | "
                     "default (md decides): median CPU | largest difference from 50 steps / F_i |")
        table.append("|---|---|---|---|---|---|---|---|")
        for f in ip["flips"]:
            sel = [r for r in ip["rows"] if r["stiff"] == f]
            if not sel:
                continue
            diffs = [r["vs_50_steps"] for r in sel if r["vs_50_steps"] is not None]
            table.append(f"| {f} | {len(sel)} | {sum(r['steps'] == 1 and not r['md'] for r in sel)} | "
                         f"{sum(r['steps'] > 1 for r in sel)} | {sum(r['md'] for r in sel)} | "
                         f"{statistics.median(r['cpu'] for r in sel):.3g} s | "
                         f"{statistics.median(r['default_cpu'] for r in sel):.3g} s | "
                         + (f"{max(diffs):.1e} ({len(diffs)}/{len(sel)})" if diffs else "-") + " |")
        table.append(f"\nIn place, all {ip['patterns']}: median {ip['median_cpu']:.3g} s a solve "
                     f"(start state once: {ip['start_cpu']:.3g} s), default {ip['default_median_cpu']:.3g} s; "
                     f"halving the steps that change the network: median {ip['halving_median_cpu']:.3g} s, "
                     f"the same end state (1e-6 F_i) on {ip['same_state_as_halving']} of {ip['patterns']}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    summary = ROOT / "runs" / "pack_scene" / "summary.json"
    summary.parent.mkdir(parents=True, exist_ok=True)
    summary.write_text(json.dumps(out, indent=1))
    print("\n".join(table))
    return out


if __name__ == "__main__":
    main()
