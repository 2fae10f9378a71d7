"""Switching in place with friction, granforce against LAMMPS, on the ordered pairs of the
paper's three Fig. 4 packings (issue 34, item 5).

Usage: python benchmarks/in_place_lammps.py [--pairs all|issue] [--steps S] [--load L] [--mu MU] [--mu-wall MW]

Defaults: every ordered pair, mu = 0.3, mu_wall = 0 (a redefined fix wall/gran loses its springs:
at mu_wall = 0.3 that alone puts LAMMPS 0.012-0.013 F_i off granforce's md steps at the end),
load 0.05 (A's ramp 0.005 to 0.05 in 10 steps), 10 stiffness steps, each LAMMPS step the new pair
coefficients then 1,000 md steps and relaxed to 1e-8 F_i (tests/lammps_in_place.py). granforce
switches each pair twice: the quasi-static return map per step (md where it fails; the
default) and md per step (LAMMPS's protocol). Prints a table, one row a pair, of O0 (F_o,3 / F_i)
in place by granforce, by granforce's md steps and by LAMMPS, fresh (granforce's ramp of B), the
largest |F_o,p / F_i| differences: granforce (quasi-static) against LAMMPS, granforce md
against LAMMPS, and LAMMPS's in place against its fresh, and the CPU seconds of each switch
(A's ramp and the steps) and of LAMMPS's fresh ramp. Writes it all to
runs/in_place_lammps/summary.json. One core: numba one thread, OMP_NUM_THREADS=1.
"""
import argparse
import itertools
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")   # before LAMMPS's OpenMP runtime is loaded

import numba  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from granforce.dem.laws.friction import Friction  # noqa: E402
from granforce.dem.scene import paper_scene  # noqa: E402
from granforce.design.in_place_friction import default_loads, switch_in_place_frictional  # noqa: E402

FIG4 = {"C*": "00100011001010100110001", "Random 1": "10101110100011111101111",
        "Random 2": "11001010011110111110111"}   # tests/test_friction_lammps.py's _fig4_packings
OUT = ROOT / "runs" / "in_place_lammps" / "summary.json"


def _cpu(f, *args, **kw):
    c = time.process_time()
    out = f(*args, **kw)
    return out, time.process_time() - c


def main(pairs: str = "all", steps: int = 10, load: float = 0.05, mu: float = 0.3, mu_wall: float = 0.0) -> dict:
    numba.set_num_threads(1)
    scene, friction, loads = paper_scene(load), Friction(mu=mu, mu_wall=mu_wall), default_loads(load)
    try:
        from tests.lammps_in_place import lammps_switch
        from tests.lammps_dem import import_lammps

        import_lammps()
        missing = None
    except ImportError as e:
        missing = str(e)
    todo = [("C*", "Random 2")] if pairs == "issue" else list(itertools.permutations(FIG4, 2))
    switch_in_place_frictional(scene, friction, FIG4["C*"], FIG4["Random 1"], load, 2)   # compile
    rows = []
    for a, b in todo:
        ours, t_ours = _cpu(switch_in_place_frictional, scene, friction, FIG4[a], FIG4[b], load, steps)
        md, t_md = _cpu(switch_in_place_frictional, scene, friction, FIG4[a], FIG4[b], load, steps,
                        step_solver="md")
        row = {"start": a, "target": b, "O0_in_place": float(ours.forces_end[2]),
               "O0_in_place_md": float(md.forces_end[2]),
               "O0_fresh": float(ours.forces_fresh[2]), "forces_end": ours.forces_end.tolist(),
               "forces_end_md": md.forces_end.tolist(), "forces_fresh": ours.forces_fresh.tolist(),
               "in_place_vs_fresh": float(np.abs(ours.forces_end - ours.forces_fresh).max()),
               "qs_vs_md": float(np.abs(ours.forces_end - md.forces_end).max()),
               "md_steps": list(ours.md_steps), "rearranged": list(ours.rearranged),
               "slid": [list(s) for s in ours.slid],
               "same_state": ours.same_state, "max_difference": ours.max_difference,
               "cpu_s": t_ours, "cpu_md_s": t_md}
        if missing is None:
            theirs = lammps_switch(scene, friction, FIG4[a], FIG4[b], loads, steps)
            path = np.array([p.forces for p in ours.path])
            path_md = np.array([p.forces for p in md.path])
            row.update(
                O0_lammps=float(theirs["forces"][-1, 2]), O0_lammps_fresh=float(theirs["forces_fresh"][2]),
                lammps_converged=bool(theirs["converged"].all()), forces_lammps=theirs["forces"][-1].tolist(),
                vs_lammps=float(np.abs(ours.forces_end - theirs["forces"][-1]).max()),
                vs_lammps_md=float(np.abs(md.forces_end - theirs["forces"][-1]).max()),
                vs_lammps_path=float(np.abs(path - theirs["forces"]).max()),
                vs_lammps_md_path=float(np.abs(path_md - theirs["forces"]).max()),
                fresh_vs_lammps=float(np.abs(ours.forces_fresh - theirs["forces_fresh"]).max()),
                lammps_in_place_vs_fresh=float(np.abs(theirs["forces"][-1] - theirs["forces_fresh"]).max()),
                lammps_md_steps=int(theirs["md_steps"].sum()), lammps_cpu_s=theirs["seconds"],
                lammps_fresh_cpu_s=theirs["seconds_fresh"])
        rows.append(row)
    out = {"load": load, "loads": loads.tolist(), "steps": steps, "mu": mu, "mu_wall": mu_wall, "ramp_steps": 1000,
           "tol": 1e-8, "lammps": missing or "tests/lammps_in_place.py", "pairs": rows}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(out, indent=1))
    return out


def table(out: dict) -> str:
    head = (f"{'pair':<22}{'O0 gf':>8}{'gf md':>8}{'LAMMPS':>8}{'fresh':>8}{'gf-L':>9}{'gfmd-L':>9}"
            f"{'L ip-fr':>9}{'gf s':>7}{'gfmd s':>7}{'L s':>7}")
    lines = [head]
    for r in out["pairs"]:
        pair = f"{r['start']} -> {r['target']}"
        if "O0_lammps" in r:
            lam = (f"{r['O0_lammps']:8.4f}{r['O0_fresh']:8.4f}{r['vs_lammps']:9.1e}{r['vs_lammps_md']:9.1e}"
                   f"{r['lammps_in_place_vs_fresh']:9.4f}")
            t = f"{r['lammps_cpu_s']:7.2f}"
        else:
            lam, t = f"{'-':>8}{r['O0_fresh']:8.4f}{'-':>9}{'-':>9}{'-':>9}", f"{'-':>7}"
        lines.append(f"{pair:<22}{r['O0_in_place']:8.4f}{r['O0_in_place_md']:8.4f}{lam}{r['cpu_s']:7.2f}"
                     f"{r['cpu_md_s']:7.2f}{t}")
    return "\n".join(lines)


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pairs", choices=("all", "issue"), default="all")
    p.add_argument("--steps", type=int, default=10)
    p.add_argument("--load", type=float, default=0.05)
    p.add_argument("--mu", type=float, default=0.3)
    p.add_argument("--mu-wall", type=float, default=0.0)
    args = p.parse_args()
    result = main(args.pairs, args.steps, args.load, args.mu, args.mu_wall)
    print(table(result))
    print(f"LAMMPS: {result['lammps']}; written {OUT.relative_to(ROOT)}")
