"""The Instron ramp of the friction issue on the paper's three Fig. 4 packings, with and without
friction: where each first rearranges, the slope of F_o,3 against F_i over 0.08-0.2, and the wall
time of each ramp (one core; median of REPEATS).

Usage: python benchmarks/friction_ramp.py [REPEATS]   (default 3)

Prints one JSON object: per packing and mu, the slope, the first rearranged load, the top wall's
travel from 4 to 10 N in mm (the config's units), md steps and the median seconds of one ramp.

Each ramp is also run with ``ramp_solver: quasistatic`` (granforce.dem.friction.qs_ramp: every step after
the first one static increment, md where it does not converge), and each entry gains
"quasistatic": its slope, first rearranged load, the steps the increment gave, its largest
|F_o,p / F_i| difference from md's ramp over the steps both converged, its median CPU seconds, and
"md_cpu_over_quasistatic" and "lammps_cpu_over_quasistatic".

Where LAMMPS is installed (pip install 'granforce[lammps]'), each ramp is also run once by
LAMMPS's model of the same scene (tests/lammps_dem.py), and each entry gains "lammps": its
slope, first rearranged load, md steps, the CPU seconds of its runs and of the whole call (the
script's set-up included), and "lammps_cpu_over_granforce", LAMMPS's run CPU time over the median
CPU time of granforce's ramp. Both run on one core (numba one thread, OMP_NUM_THREADS=1), one
after the other in this process; "lammps" says why not where it is absent.
"""
import csv
import json
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")   # before LAMMPS's OpenMP runtime is loaded

import numba

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from granforce.config import load_config, scene_from_config  # noqa: E402
from granforce.dem.laws.friction import Friction  # noqa: E402
from granforce.dem.friction.ramp import frictional_ramp  # noqa: E402

EXPERIMENTS = ROOT.parent / "shared" / "reference" / "experiments" / "fig4_configs.csv"


def main(repeats: int = 3) -> dict:
    numba.set_num_threads(1)
    cfg, _ = load_config(ROOT / "configs" / "friction_ramp.yaml")
    scene = scene_from_config(cfg)
    loads = cfg.scene.loads()
    units = cfg.scene.units
    lo_N, hi_N = 4.0, 10.0
    packings = list(csv.DictReader(open(EXPERIMENTS)))
    out = {"loads": [float(loads[0]), float(loads[-1]), len(loads)], "ramp_steps": cfg.scene.ramp_steps,
           "tol": cfg.solver.tol, "packings": []}
    frictional_ramp(scene, packings[0]["genome"].strip(), Friction(), loads[:2], 10, cfg.solver.tol)   # compile
    frictional_ramp(scene, packings[0]["genome"].strip(), Friction(), loads[:3], 10, cfg.solver.tol,
                    solver="quasistatic")
    try:
        from tests.lammps_dem import import_lammps, lammps_ramp

        import_lammps()
        lammps_missing = None
    except ImportError as e:
        lammps_missing = str(e)
    out["lammps"] = lammps_missing or "tests/lammps_dem.py, one run per ramp"
    for pk in packings:
        genome = pk["genome"].strip()
        for mu in (0.0, cfg.scene.friction.mu):
            friction = Friction(mu=mu, mu_wall=mu, tangential=cfg.scene.friction.tangential,
                                kt_ratio=cfg.scene.friction.kt_ratio)
            times, cpu = [], []
            for _ in range(repeats):
                t, c = time.perf_counter(), time.process_time()
                ramp = frictional_ramp(scene, genome, friction, loads, cfg.scene.ramp_steps, cfg.solver.tol,
                                       cfg.solver.max_steps)
                times.append(time.perf_counter() - t)
                cpu.append(time.process_time() - c)
            fi_N = units.force_N(loads)
            inside = ramp.converged & (fi_N >= lo_N) & (fi_N <= hi_N)
            travel = (ramp.top[inside][0] - ramp.top[inside][-1]) * units.diameter_mm if inside.any() else None
            out["packings"].append({
                "name": pk["name"], "genome": genome, "mu": mu, "O0_exp_paper": float(pk["O0_exp_paper"]),
                "converged": int(ramp.converged.sum()), "first_rearranged": ramp.first_rearranged,
                "slope_0.08_0.2": ramp.slope(2, 0.08, 0.2), "at_0.01": float(ramp.forces[1, 2]),
                "top_travel_4_10N_mm": travel, "md_steps": int(ramp.steps.sum()),
                "median_s": statistics.median(times), "median_cpu_s": statistics.median(cpu)})
            q_cpu = []
            for _ in range(repeats):
                c = time.process_time()
                quasi = frictional_ramp(scene, genome, friction, loads, cfg.scene.ramp_steps, cfg.solver.tol,
                                        cfg.solver.max_steps, solver="quasistatic")
                q_cpu.append(time.process_time() - c)
            both = ramp.converged & quasi.converged
            out["packings"][-1]["quasistatic"] = {
                "converged": int(quasi.converged.sum()), "first_rearranged": quasi.first_rearranged,
                "slope_0.08_0.2": quasi.slope(2, 0.08, 0.2), "steps_by_increment": int(quasi.quasistatic.sum()),
                "md_steps": int(quasi.steps.sum()),
                "max_force_gap_to_md": float(abs(ramp.forces[both] - quasi.forces[both]).max()) if both.any() else None,
                "median_cpu_s": statistics.median(q_cpu)}
            out["packings"][-1]["md_cpu_over_quasistatic"] = statistics.median(cpu) / statistics.median(q_cpu)
            if lammps_missing is None:
                c = time.process_time()
                theirs = lammps_ramp(scene, genome, friction, loads, cfg.scene.ramp_steps, cfg.solver.tol,
                                     cfg.solver.max_steps)
                whole = time.process_time() - c
                both = ramp.converged & theirs.converged
                out["packings"][-1]["lammps"] = {
                    "converged": int(theirs.converged.sum()), "first_rearranged": theirs.first_rearranged,
                    "slope_0.08_0.2": theirs.slope(2, 0.08, 0.2), "md_steps": int(theirs.steps.sum()),
                    "max_force_gap": float(abs(ramp.forces[both] - theirs.forces[both]).max()) if both.any() else None,
                    "cpu_s": theirs.seconds, "call_cpu_s": whole}
                out["packings"][-1]["lammps_cpu_over_granforce"] = theirs.seconds / statistics.median(cpu)
                out["packings"][-1]["lammps_cpu_over_quasistatic"] = theirs.seconds / statistics.median(q_cpu)
                out["packings"][-1]["quasistatic"]["max_force_gap_to_lammps"] = (
                    float(abs(quasi.forces[theirs.converged & quasi.converged]
                              - theirs.forces[theirs.converged & quasi.converged]).max())
                    if (theirs.converged & quasi.converged).any() else None)
    return out


if __name__ == "__main__":
    print(json.dumps(main(int(sys.argv[1]) if len(sys.argv) > 1 else 3), indent=1))
