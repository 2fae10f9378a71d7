"""Cost against size (issue 24, section 1): granforce's relaxers on lattices of 23 to 1,007 disks
(4,001 with --big, 15,939 with --huge: the default alone), beside LAMMPS's md and LAMMPS's FIRE of
the same scenes in the same run where LAMMPS is installed.

Usage: python benchmarks/scale.py [--big] [--huge] [--patterns P] [--seed S] [--json FILE]

The scene is the issue's: rows L, L-1, L, ... (R rows, long rows first and last), a top-wall load
of 0.002 L, seeded random patterns (numpy default_rng(S + N)), tol 1e-8 F_i. Each solve is one
genome per call of granforce.solve (threads=1, numba one thread), timed by time.process_time, so
the numbers are CPU seconds of one core; the median over patterns is quoted.

For every size: the default ("newton"), "fire" and "static" on every pattern, "md" on a sample
(the first M patterns), and LAMMPS's md (tests/lammps_dem.py with mu = 0, one load step from the
touching lattice, its fix halt at granforce md's own tolerance) and LAMMPS's FIRE
(tests/lammps_dem.py's LammpsFire: ``min_style fire``, ``minimize`` to granforce FIRE's own stop,
max(tol F_i, the round-off floor) on the largest force component, on the Hertz energy as
``pair_style table`` and ``fix wall/table``, the top wall a dummy atom; LAMMPS_FIRE_NOTE) on
smaller samples of the same patterns, each LAMMPS FIRE solve cut off after LAMMPS_FIRE_TIMEOUT_S
of wall time. "agree" is the largest |forces - md forces| / F_i over the bottom disks; a pattern's
default state counts as md's where it is at most 1e-6.

Prints one JSON object and then the markdown tables of docs/performance.md. The machine is
shared: quote ratios from one run, not times across runs.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")   # before LAMMPS's OpenMP runtime is loaded
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # and CHOLMOD's BLAS (granforce.dem.linalg.sparse_ldl)

import numba
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import granforce  # noqa: E402
from granforce.dem.laws.friction import Friction  # noqa: E402
from granforce.dem.relax.protocol import roundoff_floor  # noqa: E402
from granforce.dem.scene import lattice_scene  # noqa: E402
from granforce.genome import parse_genome  # noqa: E402

TOL = 1e-8
SAME = 1e-6   # forces / F_i: closer than this to md is md's state
MAX_STEPS = 2_000_000
# (long row L, rows R, patterns, md sample, LAMMPS md sample, LAMMPS FIRE sample). The samples
# shrink with N so that a default run stays within about 6 minutes on two shared cores: md is 5x
# the default's cost and LAMMPS's md 10x granforce's; LAMMPS's FIRE is 2-3x granforce's FIRE
# (docs/performance.md). The LAMMPS FIRE sample is within the md sample, so that each of its
# states has md's beside it.
SIZES = [(5, 5, 20, 20, 5, 5), (10, 11, 10, 10, 3, 3), (20, 21, 6, 6, 2, 2), (31, 33, 4, 3, 1, 1)]
BIG = (64, 63, 4, 2, 0, 1)   # LAMMPS's md of 4,001 disks did not end in 600 s (the table)
# 15,939 disks: the default only. FIRE's and md's step counts grow like N^1.15 (a few minutes a
# solve here) and the band's Newton as N^2: none of them is a reference at this size. Nor is
# LAMMPS's FIRE: at its growth from 1,007 to 4,001 disks (N^2.3) it would take about 1,100 s a
# solve, past LAMMPS_FIRE_TIMEOUT_S, with no granforce FIRE or md state to check it against.
HUGE = (127, 126, 3, 0, 0, 0)
LAMMPS_FIRE_TIMEOUT_S = 600   # wall seconds: a LAMMPS FIRE solve that has not ended is reported so
METHODS = ("newton", "fire", "md", "static")
HUGE_METHODS = ("newton",)


def scene_for(L: int, R: int):
    rows = tuple(L if j % 2 == 0 else L - 1 for j in range(R))
    return lattice_scene(rows=rows, load=0.002 * L)


def solve_one(scene, genome: str, method: str):
    settings = granforce.SolverSettings(method=method, tol=TOL, threads=1)
    t = time.process_time()
    r = granforce.solve(scene, [genome], settings)
    return time.process_time() - t, r


def lammps_md(scene, genome: str):
    """LAMMPS's md of the scene from the touching lattice, the load switched on at once: CPU
    seconds of the run (set-up excluded), converged, steps, the floor forces / F_i."""
    from tests.lammps_dem import LammpsScene

    g = parse_genome(genome, scene.n)
    k = scene.stiffness(g).astype(float)
    # granforce's md stops at max(tol F_i, 4 x the round-off floor): the same stop here
    floor = roundoff_floor(scene.f_in, k, scene.radius, scene.n_bottom, scene.width, scene.q0[-1])
    tol_abs = max(max(TOL * scene.f_in, floor), 4.0 * floor)
    model = LammpsScene(scene, genome, Friction(mu=0.0, mu_wall=0.0))
    try:
        t = time.process_time()
        status, steps, res = model.stage(scene.load, 0, tol_abs, MAX_STEPS)
        cpu = time.process_time() - t
        forces = model.floor_forces() / scene.f_in
    finally:
        model.close()
    return cpu, res < tol_abs, steps, forces


def lammps_fire(scene, genome: str):
    """LAMMPS's FIRE of the scene from the touching lattice (tests/lammps_dem.py's LammpsFire) to
    granforce FIRE's own stop: CPU seconds of the minimize (set-up excluded), converged, FIRE
    iterations, the floor forces / F_i."""
    from tests.lammps_dem import lammps_fire as run

    r = run(scene, genome, tol=TOL, timeout_s=LAMMPS_FIRE_TIMEOUT_S)
    return r["seconds"], r["converged"], r["steps"], r["forces"]


def _max_abs(a, b) -> float:
    d = np.abs(np.asarray(a, float) - np.asarray(b, float))
    return float(np.max(d)) if np.all(np.isfinite(d)) else math.inf


def measure(L, R, n_pat, n_md, n_lmp, n_fire, seed, lammps_ok, methods=METHODS) -> dict:
    scene = scene_for(L, R)
    n = scene.n
    rng = np.random.default_rng(seed + n)
    patterns = ["".join(map(str, row)) for row in rng.integers(0, 2, size=(n_pat, n))]
    entry = {"N": n, "rows": [L, R], "load": scene.load, "patterns": n_pat, "methods": {}}
    results = {}
    for method in methods:
        todo = patterns[:n_md] if method == "md" else patterns
        cpu, rows = [], []
        for p in todo:
            c, r = solve_one(scene, p, method)
            cpu.append(c)
            rows.append(r)
        results[method] = rows
        entry["methods"][method] = {
            "median_cpu_s": statistics.median(cpu), "n": len(todo),
            "converged": int(sum(bool(r.converged[0]) for r in rows)),
            "doubt": int(sum(bool(r.doubt[0]) for r in rows)),
            "multistable": int(sum(bool(r.multistable[0]) for r in rows)),
            "decided_by_md": int(sum(bool(r.decided_by_md[0]) for r in rows)),
            "rearranged": int(sum(bool(r.rearranged[0]) for r in rows)),
            "median_iterations": statistics.median(float(r.iterations[0]) for r in rows)}
    md = [r.forces[0] for r in results.get("md", [])]
    for method in [m for m in ("newton", "fire", "static") if m in methods]:
        diffs = [_max_abs(results[method][i].forces[0], md[i]) for i in range(len(md))]
        doubts = [bool(results[method][i].doubt[0]) for i in range(len(md))]
        same = [d <= SAME for d in diffs]
        entry["methods"][method]["vs_md"] = {
            "sample": len(md), "same_state": int(sum(same)), "max_abs_diff": max(diffs) if diffs else None,
            # the aim: no doubt where md agrees
            "doubt_where_md_agrees": int(sum(s and d for s, d in zip(same, doubts))),
            "doubt_where_md_differs": int(sum((not s) and d for s, d in zip(same, doubts)))}
    for method in METHODS:
        entry["methods"].setdefault(method, None)
    if lammps_ok is not True:
        entry["lammps_md"] = lammps_ok
    elif n_lmp == 0:
        entry["lammps_md"] = "not run at this size (the issue's run did not end in 600 s)"
    else:
        cpu, conv, steps, diffs = [], 0, [], []
        gf_md = entry["methods"]["md"]
        for i, p in enumerate(patterns[:n_lmp]):
            c, ok, s, f = lammps_md(scene, p)
            cpu.append(c)
            conv += int(ok)
            steps.append(s)
            diffs.append(_max_abs(f, md[i]))
        entry["lammps_md"] = {
            "median_cpu_s": statistics.median(cpu), "n": n_lmp, "converged": conv,
            "median_steps": statistics.median(steps),
            "granforce_md_median_steps": gf_md["median_iterations"],
            "max_abs_diff_vs_granforce_md": max(diffs),
            "median_cpu_over_granforce_md": statistics.median(cpu) / gf_md["median_cpu_s"]}
    n_fire = min(n_fire, len(md))
    if lammps_ok is not True:
        entry["lammps_fire"] = lammps_ok
    elif n_fire == 0:
        entry["lammps_fire"] = "not run at this size"
    else:
        cpu, conv, steps, diffs, diffs_fire = [], 0, [], [], []
        gf_fire = entry["methods"]["fire"]
        for i, p in enumerate(patterns[:n_fire]):
            c, ok, s, f = lammps_fire(scene, p)
            cpu.append(c)
            conv += int(ok)
            steps.append(s)
            diffs.append(_max_abs(f, md[i]) if ok else math.inf)
            diffs_fire.append(_max_abs(f, results["fire"][i].forces[0]) if ok else math.inf)
        entry["lammps_fire"] = {
            "median_cpu_s": statistics.median(cpu), "n": n_fire, "converged": conv,
            "timeout_s": LAMMPS_FIRE_TIMEOUT_S, "median_steps": statistics.median(steps),
            "granforce_fire_median_steps": gf_fire["median_iterations"],
            "max_abs_diff_vs_granforce_md": max(diffs), "max_abs_diff_vs_granforce_fire": max(diffs_fire),
            "median_cpu_over_granforce_fire": statistics.median(cpu) / gf_fire["median_cpu_s"],
            "median_cpu_over_granforce_default": statistics.median(cpu) / entry["methods"]["newton"]["median_cpu_s"]}
    return entry


LAMMPS_FIRE_NOTE = ("tests/lammps_dem.py LammpsFire: min_style fire (LAMMPS's FIRE 2.0 defaults, granforce's "
                    "parameters; dt0 granforce's, min_modify norm inf), minimize to granforce FIRE's stop "
                    "max(tol F_i, round-off floor) from the touching lattice; the frictionless Hertz energy as "
                    "pair_style table spline (0.4 k_eff sqrt(R_eff) d^2.5 per soft/stiff type pair, 20,001 points "
                    "in r^2) and fix wall/table spline (0.4 k_i sqrt(R_i) d^2.5) on the side walls, floor and "
                    "top face; the top wall a dummy atom whose y the wall/table yhi face follows (v_ytop), pushed "
                    "up by the walls' reaction and down by the load (fix addforce, its energy load * Y counted). "
                    "LAMMPS's energy and forces equal granforce's to 2e-17 and 6e-13 F_i on the 23-disk scene "
                    "(tests/test_lammps_fire.py); the floor forces are Hertz's at LAMMPS's positions")


# the targets: median CPU seconds of one default solve, one core, 1e-8 F_i
TARGETS = {1007: 0.05, 4001: 0.3, 15939: 2.0}
TARGET_GROWTH = 1.5   # exponent from 1,007 to 16,000 disks


def targets(entries) -> dict:
    t = {e["N"]: e["methods"]["newton"]["median_cpu_s"] for e in entries}
    out = {f"{n:,}": {"target_s": lim, "median_s": t.get(n), "met": t[n] <= lim if n in t else None}
           for n, lim in TARGETS.items()}
    if 1007 in t and 15939 in t:
        g = math.log(t[15939] / t[1007]) / math.log(15939 / 1007)
        out["growth 1,007-15,939"] = {"target": TARGET_GROWTH, "exponent": g, "met": g <= TARGET_GROWTH}
    return out


def growth(entries, method) -> dict:
    out = {}
    pts = [(e["N"], e["methods"][method]["median_cpu_s"]) for e in entries
           if e["N"] >= 105 and e["methods"][method] is not None]
    for (n0, t0), (n1, t1) in zip(pts, pts[1:]):
        out[f"{n0}-{n1}"] = math.log(t1 / t0) / math.log(n1 / n0)
    if len(pts) > 2:
        out[f"{pts[0][0]}-{pts[-1][0]}"] = math.log(pts[-1][1] / pts[0][1]) / math.log(pts[-1][0] / pts[0][0])
    return out


def _t(s) -> str:
    if s is None:
        return "not run"
    return f"{s * 1e3:.3g} ms" if s < 1 else f"{s:.3g} s"


def tables(out) -> str:
    lines = ["| N | granforce default | granforce FIRE | granforce md | LAMMPS md (same protocol) | LAMMPS FIRE "
             "| plain static Newton |", "|---|---|---|---|---|---|---|"]
    for e in out["sizes"]:
        m = e["methods"]
        lmp = e["lammps_md"]
        lmp_s = f"{_t(lmp['median_cpu_s'])} ({lmp['n']})" if isinstance(lmp, dict) else "not run"
        fire = e.get("lammps_fire")
        if isinstance(fire, dict):
            fire_s = f"{_t(fire['median_cpu_s'])} ({fire['n']})"
            if fire["converged"] < fire["n"]:
                fire_s += f", {fire['n'] - fire['converged']} not ended in {fire['timeout_s']} s"
        else:
            fire_s = "not run"
        cpu = {k: (v["median_cpu_s"] if v else None) for k, v in m.items()}
        md_n = f" ({m['md']['n']})" if m["md"] else ""
        lines.append(f"| {e['N']:,} | {_t(cpu['newton'])} | {_t(cpu['fire'])} "
                     f"| {_t(cpu['md'])}{md_n} | {lmp_s} | {fire_s} | {_t(cpu['static'])} |")
    lines += ["", "| N | LAMMPS FIRE sample | converged | median FIRE steps, LAMMPS / granforce "
              "| max \\|LAMMPS FIRE - granforce md\\| | max \\|LAMMPS FIRE - granforce FIRE\\| "
              "| LAMMPS FIRE / granforce FIRE CPU | LAMMPS FIRE / granforce default CPU |",
              "|---|---|---|---|---|---|---|---|"]
    for e in out["sizes"]:
        fire = e.get("lammps_fire")
        if not isinstance(fire, dict):
            continue
        lines.append(f"| {e['N']:,} | {fire['n']} | {fire['converged']} "
                     f"| {fire['median_steps']:,.0f} / {fire['granforce_fire_median_steps']:,.0f} "
                     f"| {fire['max_abs_diff_vs_granforce_md']:.1e} | {fire['max_abs_diff_vs_granforce_fire']:.1e} "
                     f"| {fire['median_cpu_over_granforce_fire']:.1f}x | {fire['median_cpu_over_granforce_default']:.3g}x |")
    lines += ["", "| N | patterns | default converged | default `doubt` | md sample | default = md (<= 1e-6 F_i) "
              "| doubt where md agrees | max \\|default - md\\| | FIRE = md | static = md "
              "| LAMMPS md vs granforce md | LAMMPS / granforce md CPU |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for e in out["sizes"]:
        m = e["methods"]
        d, v = m["newton"], m["newton"]["vs_md"]
        lmp = e["lammps_md"]
        if not v["sample"]:
            lines.append(f"| {e['N']:,} | {e['patterns']} | {d['converged']} | {d['doubt']} | 0 | - | - | - | - | - "
                         "| - | - |")
            continue
        agree = f"{lmp['max_abs_diff_vs_granforce_md']:.1e}" if isinstance(lmp, dict) else "-"
        ratio = f"{lmp['median_cpu_over_granforce_md']:.1f}x" if isinstance(lmp, dict) else "-"
        lines.append(f"| {e['N']:,} | {e['patterns']} | {d['converged']} | {d['doubt']} | {v['sample']} "
                     f"| {v['same_state']} | {v['doubt_where_md_agrees']} | {v['max_abs_diff']:.1e} "
                     f"| {m['fire']['vs_md']['same_state']} | {m['static']['vs_md']['same_state']} "
                     f"| {agree} | {ratio} |")
    return "\n".join(lines)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--big", action="store_true", help="add 4,001 disks (several minutes more)")
    ap.add_argument("--huge", action="store_true", help="add 15,939 disks, the default only (a minute more)")
    ap.add_argument("--patterns", type=int, default=None, help="patterns per size (default: per size)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None, help="also write the JSON object here")
    a = ap.parse_args(argv)
    numba.set_num_threads(1)
    sizes = SIZES + ([BIG] if a.big else []) + ([HUGE] if a.huge else [])
    if a.patterns is not None:
        sizes = [(L, R, a.patterns, min(md, a.patterns), min(lm, a.patterns), min(fi, a.patterns))
                 for L, R, _, md, lm, fi in sizes]
    methods = [HUGE_METHODS if (L, R) == HUGE[:2] else METHODS for L, R, *_ in sizes]
    try:
        from tests.lammps_dem import import_lammps

        import_lammps()
        lammps_ok = True
    except ImportError as e:
        lammps_ok = f"not run: {e}"
    # compile every path (the cell grid above 64 disks included) before anything is timed
    warm = scene_for(10, 11)
    for method in METHODS:
        solve_one(warm, "0" * warm.n, method)
    t0 = time.perf_counter()
    out = {"tol": TOL, "same_state_within": SAME, "seed": a.seed, "cpu": "time.process_time, one thread",
           "machine": f"{os.cpu_count()} cores, shared", "lammps": "tests/lammps_dem.py, mu = 0" if lammps_ok is True
           else lammps_ok, "lammps_fire": LAMMPS_FIRE_NOTE if lammps_ok is True else lammps_ok, "sizes": []}
    for (L, R, n_pat, n_md, n_lmp, n_fire), ms in zip(sizes, methods):
        out["sizes"].append(measure(L, R, n_pat, n_md, n_lmp, n_fire, a.seed, lammps_ok, ms))
        print(f"# N = {out['sizes'][-1]['N']} done, {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    out["growth_exponent"] = {m: growth(out["sizes"], m) for m in METHODS}
    out["targets"] = targets(out["sizes"])
    out["wall_s"] = time.perf_counter() - t0
    text = json.dumps(out, indent=1)
    if a.json:
        a.json.write_text(text + "\n")
    print(text)
    print()
    print(tables(out))
    print()
    for name, t in out["targets"].items():
        if "exponent" in t:
            print(f"target: {name} N^{t['exponent']:.2f} (at most N^{t['target']}): {'met' if t['met'] else 'NOT met'}")
        elif t["median_s"] is not None:
            print(f"target: {name} disks {_t(t['median_s'])} (at most {_t(t['target_s'])}): {'met' if t['met'] else 'NOT met'}")
    return out


if __name__ == "__main__":
    main()
