"""Friction at the size of a lab's packing (issue 32, item 3): the 40-step Instron ramp at
mu = 0.3 on the 1,000-disk file of ``granforce pack --n 1000 --seed 1``, from 0.001 W to 0.04 W
(W the width), each step ramped over 1,000 md steps and relaxed to 1e-8 F_i, all disks soft.

Usage: python benchmarks/friction_pack.py [--no-lammps] [--slow-md F[,F...]] [--n N] [--steps S]
                                         [--in-place K]

Runs, one after the other on one core (numba one thread, OMP_NUM_THREADS=1):
- granforce's md ramp (granforce.dem.friction.ramp, ``solver="md"``);
- granforce's quasi-static ramp (``solver="quasistatic"``: one static increment a step, the
  return map carrying the springs, md where it does not converge);
- LAMMPS's ramp of the same model (tests/lammps_dem.py: pair granular hertz/mindlin, wall/gran
  walls, the free top wall a dummy atom), where LAMMPS is installed;
- with --slow-md F (or a list, 4,16), granforce's md ramp again with each step ramped over
  F x 1,000 md steps: how much md's own ending moves with its ramp's rate (the reference's own
  spread), each slower ramp against the 1,000-step one, the one before it and the quasi-static
  ramp;
- with --in-place K, instead of the ramps above: the frictional switch in place of this file
  (granforce.design.in_place_friction, 2 linear steps, the return map, md where it fails) from
  the end of its quasi-static ramp to K seeded patterns each of 1, 3, 10, 30 and 100 stiff
  disks, each one's CPU seconds and md steps (the issue-34 target: 0.5 s a pattern), after one
  untimed switch that compiles what the ramp did not; writes runs/friction_pack/in_place.json.

Prints one JSON object and writes it to runs/friction_pack/summary.json: per route its seconds
(CPU), md steps, converged steps and rearranged steps; the largest |F_o,p / F_i| difference of
any bottom disk at any step between md and LAMMPS and between the quasi-static ramp and md, and
the mean floor force. The targets: md against LAMMPS within 1e-3 F_i with the same
rearrangements; quasi-static within 2e-3 F_i of md in at most 2 s.
"""
import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")   # before LAMMPS's OpenMP runtime is loaded

import numba
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from granforce.dem.disks import disk_scene, read_disks  # noqa: E402
from granforce.dem.friction.ramp import frictional_ramp  # noqa: E402
from granforce.dem.laws.friction import Friction  # noqa: E402
from granforce.dem.pack import pack, write_packing  # noqa: E402

RAMP_STEPS = 1000
TOL = 1e-8


def _scene(n: int, seed: int):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "pack.csv"
        write_packing(path, pack(n, seed), seed, None)   # the file `granforce pack` writes
        disks = read_disks(path)
    return disk_scene(disks, disks.width)


def _route(ramp, seconds: float) -> dict:
    return {"seconds": round(seconds, 3), "md_steps": int(np.sum(ramp.steps)),
            "converged": int(np.sum(ramp.converged)), "rearranged": np.flatnonzero(ramp.rearranged).tolist()}


def _largest(a, b) -> float:
    both = a.converged & b.converged
    return float(np.max(np.abs(a.forces[both] - b.forces[both]))) if both.any() else float("nan")


def main(argv=None) -> dict:
    args = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    args.add_argument("--n", type=int, default=1000)
    args.add_argument("--seed", type=int, default=1)
    args.add_argument("--steps", type=int, default=40)
    args.add_argument("--no-lammps", action="store_true")
    args.add_argument("--slow-md", default="")
    args.add_argument("--in-place", type=int, default=0)
    opts = args.parse_args(argv)
    numba.set_num_threads(1)
    scene = _scene(opts.n, opts.seed)
    loads = np.linspace(0.001, 0.04, opts.steps) * scene.width
    genome = "0" * scene.n
    friction = Friction(mu=0.3, mu_wall=0.3)
    if opts.in_place:
        return _in_place(scene, friction, loads, opts.in_place, opts.seed)
    frictional_ramp(scene, genome, friction, loads[:2], 10, TOL)   # compile before timing
    frictional_ramp(scene, genome, friction, loads[:3], 10, TOL, solver="quasistatic")
    out = {"n": scene.n, "width": scene.width, "loads": [float(loads[0]), float(loads[-1]), len(loads)],
           "ramp_steps": RAMP_STEPS, "tol": TOL, "mu": 0.3}
    ramps = {}
    for solver in ("md", "quasistatic"):
        t = time.process_time()
        ramps[solver] = frictional_ramp(scene, genome, friction, loads, RAMP_STEPS, TOL, solver=solver)
        out[solver] = _route(ramps[solver], time.process_time() - t)
    md = ramps["md"]
    qs = ramps["quasistatic"]
    out["quasistatic"]["newton_iterations"] = int(np.sum(qs.iterations))
    out["quasistatic_vs_md_per_step"] = np.round(np.nanmax(np.abs(qs.forces - md.forces), axis=1), 6).tolist()
    before, previous = md, 1
    for factor in (int(f) for f in opts.slow_md.split(",") if f):
        t = time.process_time()
        slow = frictional_ramp(scene, genome, friction, loads, factor * RAMP_STEPS, TOL)
        out[f"md_ramp_x{factor}"] = _route(slow, time.process_time() - t)
        out[f"md_vs_md_ramp_x{factor}"] = _largest(md, slow)
        if previous != 1:
            out[f"md_ramp_x{previous}_vs_md_ramp_x{factor}"] = _largest(before, slow)
        out[f"quasistatic_vs_md_ramp_x{factor}"] = _largest(qs, slow)
        out[f"quasistatic_vs_md_ramp_x{factor}_median_step"] = float(np.nanmedian(
            np.nanmax(np.abs(qs.forces - slow.forces), axis=1)))
        before, previous = slow, factor
    out["mean_floor_force"] = float(np.nanmean(md.forces[md.converged]))
    out["quasistatic_vs_md"] = _largest(ramps["quasistatic"], md)
    out["md_cpu_over_quasistatic"] = out["md"]["seconds"] / max(out["quasistatic"]["seconds"], 1e-9)
    if opts.no_lammps:
        out["lammps"] = "not run (--no-lammps)"
    else:
        try:
            from tests.lammps_dem import import_lammps, lammps_ramp

            import_lammps()
        except ImportError as exc:
            out["lammps"] = f"not installed: {exc}"
        else:
            ramp = lammps_ramp(scene, genome, friction, loads, RAMP_STEPS, TOL)
            out["lammps"] = _route(ramp, ramp.seconds)
            out["md_vs_lammps"] = _largest(md, ramp)
            out["same_rearrangements"] = bool(np.array_equal(md.rearranged, ramp.rearranged))
            out["lammps_cpu_over_quasistatic"] = ramp.seconds / max(out["quasistatic"]["seconds"], 1e-9)
    folder = ROOT / "runs" / "friction_pack"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "summary.json").write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))
    return out


def _in_place(scene, friction, loads, count: int, seed: int) -> dict:
    from granforce.design.in_place_friction import ramped_state, switch_in_place_frictional

    n = scene.n
    t = time.process_time()
    start, status = ramped_state(scene, friction, "0" * n, float(loads[-1]), loads, RAMP_STEPS, TOL,
                                 ramp_solver="quasistatic")
    out = {"n": n, "load": float(loads[-1]), "start_seconds": round(time.process_time() - t, 3),
           "start_status": int(status), "switches": []}
    # the switch's own kernels compile on its first call (a second each): not a switch's cost
    warm = np.zeros(n, int)
    warm[0] = 1
    switch_in_place_frictional(scene, friction, "0" * n, "".join(map(str, warm)), float(loads[-1]), 2, loads,
                               RAMP_STEPS, TOL, start=start, fresh=False)
    rng = np.random.default_rng(seed + 200)
    for stiff in (1, 3, 10, 30, 100):
        for _ in range(count):
            g = np.zeros(n, int)
            g[rng.choice(n, stiff, replace=False)] = 1
            t = time.process_time()
            sw = switch_in_place_frictional(scene, friction, "0" * n, "".join(map(str, g)), float(loads[-1]), 2,
                                            loads, RAMP_STEPS, TOL, start=start, fresh=False)
            out["switches"].append({"stiff": stiff, "seconds": round(time.process_time() - t, 3),
                                    "md_steps": int(sum(s.md_steps for s in sw.path)),
                                    "took_md": [s.step for s in sw.path if s.md],
                                    "converged": bool(all(s.converged for s in sw.path))})
            print(json.dumps(out["switches"][-1]), flush=True)
    secs = [s["seconds"] for s in out["switches"]]
    out["median_seconds"] = float(np.median(secs))
    folder = ROOT / "runs" / "friction_pack"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "in_place.json").write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
