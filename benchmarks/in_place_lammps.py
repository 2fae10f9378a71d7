"""Switching in place with friction, granforce against LAMMPS, on the ordered pairs of the
paper's three Fig. 4 packings (issue 34, item 5).

Usage: python benchmarks/in_place_lammps.py [--pairs all|issue] [--steps S] [--load L] [--mu MU] [--mu-wall MW]
                                            [--every N] [--no-jump] [--sub-increments]

Defaults: every ordered pair, mu = 0.3, mu_wall = 0 (a redefined fix wall/gran loses its springs:
at mu_wall = 0.3 that alone puts LAMMPS 0.012-0.013 F_i off granforce's md steps at the end),
load 0.05 (A's ramp 0.005 to 0.05 in 10 steps), 10 stiffness steps. LAMMPS's step (tests/
lammps_in_place.py) is ramped, as the Instron stage ramps its load: the changing types' pair
coefficients (and wall fixes) re-issued every ``--every`` (10) md steps, linearly over 1,000 md
steps, then relaxed to 1e-8 F_i; beside it the old jump (the new coefficients at once, 1,000 md
steps, relaxed). granforce switches each pair three times: the quasi-static return map per step
(md where it fails; the default), md per step ramped as LAMMPS's (``step_solver="md"``,
``stiffness_ramp_every=every``), and md per step jumping (``stiffness_ramp_every=0``). Prints a
table, one row a pair, of O0 (F_o,3 / F_i) in place by each and by LAMMPS ramped, fresh
(granforce's ramp of B), the largest |F_o,p / F_i| differences at the end: the return map against
LAMMPS ramped, granforce md ramped against LAMMPS ramped, and (the jump) the return map and
granforce md jumping against LAMMPS jumping, LAMMPS ramped against LAMMPS jumping and LAMMPS's in
place against its fresh; then the CPU seconds. ``--sub-increments`` adds the check that the
sub-increments are fine enough: on Random 2 to Random 1 (the pair the protocols part most on),
LAMMPS and granforce md ramped every 10, 5 and 1 md steps, the end forces' largest change from
every 10. ``--no-jump`` skips the jump runs. Writes it all to runs/in_place_lammps/summary.json.
One core: numba one thread, OMP_NUM_THREADS=1.
"""
import argparse
import itertools
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")   # before LAMMPS's OpenMP runtime is loaded
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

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


def _gap(x, y) -> float:
    return float(np.abs(np.asarray(x) - np.asarray(y)).max())


def sub_increments(scene, friction, loads, load, steps, pair=("Random 2", "Random 1"), everies=(10, 5, 1)) -> dict:
    """LAMMPS and granforce md, each stiffness step ramped in sub-increments of ``everies`` md
    steps: the end forces of each, and their largest change from the first (coarsest)."""
    from tests.lammps_in_place import lammps_switch

    a, b = (FIG4[p] for p in pair)
    ends, ends_md, cpu = {}, {}, {}
    for every in everies:
        theirs = lammps_switch(scene, friction, a, b, loads, steps, fresh=False, every=every)
        md = switch_in_place_frictional(scene, friction, a, b, load, steps, step_solver="md",
                                        stiffness_ramp_every=every, fresh=False)
        ends[every], ends_md[every], cpu[every] = theirs["forces"][-1], md.forces_end, theirs["seconds"]
    ref = everies[0]
    return {"start": pair[0], "target": pair[1], "every": list(everies),
            "lammps_change": {str(e): _gap(ends[e], ends[ref]) for e in everies},
            "md_change": {str(e): _gap(ends_md[e], ends_md[ref]) for e in everies},
            "md_vs_lammps": {str(e): _gap(ends_md[e], ends[e]) for e in everies},
            "lammps_cpu_s": {str(e): cpu[e] for e in everies}}


def main(pairs: str = "all", steps: int = 10, load: float = 0.05, mu: float = 0.3, mu_wall: float = 0.0,
         every: int = 10, jump: bool = True, check_sub_increments: bool = False) -> dict:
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
                        step_solver="md", stiffness_ramp_every=every)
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
        if jump:
            md_jump, t_jump = _cpu(switch_in_place_frictional, scene, friction, FIG4[a], FIG4[b], load, steps,
                                   step_solver="md", fresh=False)
            row.update(O0_in_place_md_jump=float(md_jump.forces_end[2]), forces_end_md_jump=md_jump.forces_end.tolist(),
                       qs_vs_md_jump=_gap(ours.forces_end, md_jump.forces_end), cpu_md_jump_s=t_jump)
        if missing is None:
            theirs = lammps_switch(scene, friction, FIG4[a], FIG4[b], loads, steps, every=every)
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
            if jump:
                old = lammps_switch(scene, friction, FIG4[a], FIG4[b], loads, steps, fresh=False, every=0)
                path_jump = np.array([p.forces for p in md_jump.path])
                row.update(
                    O0_lammps_jump=float(old["forces"][-1, 2]), lammps_jump_converged=bool(old["converged"].all()),
                    forces_lammps_jump=old["forces"][-1].tolist(),
                    vs_lammps_jump=_gap(ours.forces_end, old["forces"][-1]),
                    vs_lammps_md_jump=_gap(md_jump.forces_end, old["forces"][-1]),
                    vs_lammps_md_jump_path=_gap(path_jump, old["forces"]),
                    lammps_ramped_vs_jump=_gap(theirs["forces"][-1], old["forces"][-1]),
                    lammps_jump_cpu_s=old["seconds"])
        rows.append(row)
    out = {"load": load, "loads": loads.tolist(), "steps": steps, "mu": mu, "mu_wall": mu_wall, "ramp_steps": 1000,
           "every": every, "protocol": (f"each stiffness step ramped linearly over 1,000 md steps in sub-increments of "
                                        f"{every} md steps, relaxed to 1e-8 F_i" if every else
                                        "each stiffness step a jump, 1,000 md steps, relaxed to 1e-8 F_i"),
           "tol": 1e-8, "lammps": missing or "tests/lammps_in_place.py", "pairs": rows}
    if check_sub_increments and missing is None:
        out["sub_increments"] = sub_increments(scene, friction, loads, load, steps)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(out, indent=1))
    return out


def table(out: dict) -> str:
    """gf: the return map (the default); md: granforce md ramped; L: LAMMPS ramped; the jump's
    columns (J) beside: gf - LJ, mdJ - LJ (granforce md jumping), L - LJ."""
    def f(r, key, fmt, width):
        return f"{r[key]:{width}{fmt}}" if key in r else f"{'-':>{width}}"

    cols = [("O0 gf", "O0_in_place", ".4f", 8), ("O0 md", "O0_in_place_md", ".4f", 8), ("O0 L", "O0_lammps", ".4f", 8),
            ("fresh", "O0_fresh", ".4f", 8), ("gf-L", "vs_lammps", ".1e", 9), ("md-L", "vs_lammps_md", ".1e", 9),
            ("gf-LJ", "vs_lammps_jump", ".1e", 9), ("mdJ-LJ", "vs_lammps_md_jump", ".1e", 9),
            ("L-LJ", "lammps_ramped_vs_jump", ".1e", 9), ("L ip-fr", "lammps_in_place_vs_fresh", ".4f", 9),
            ("gf s", "cpu_s", ".2f", 7), ("md s", "cpu_md_s", ".2f", 7), ("L s", "lammps_cpu_s", ".2f", 7),
            ("LJ s", "lammps_jump_cpu_s", ".2f", 7)]
    lines = [f"{'pair':<22}" + "".join(f"{h:>{w}}" for h, _, _, w in cols)]
    for r in out["pairs"]:
        lines.append(f"{r['start'] + ' -> ' + r['target']:<22}" + "".join(f(r, k, fm, w) for _, k, fm, w in cols))
    sub = out.get("sub_increments")
    if sub:
        lines.append(f"sub-increments, {sub['start']} -> {sub['target']}: end forces' largest change from every "
                     f"{sub['every'][0]} md steps")
        for e in sub["every"][1:]:
            lines.append(f"  every {e}: LAMMPS {sub['lammps_change'][str(e)]:.1e}, granforce md "
                         f"{sub['md_change'][str(e)]:.1e} (md - LAMMPS {sub['md_vs_lammps'][str(e)]:.1e}, "
                         f"LAMMPS {sub['lammps_cpu_s'][str(e)]:.1f} s)")
    return "\n".join(lines)


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--pairs", choices=("all", "issue"), default="all")
    p.add_argument("--steps", type=int, default=10)
    p.add_argument("--load", type=float, default=0.05)
    p.add_argument("--mu", type=float, default=0.3)
    p.add_argument("--mu-wall", type=float, default=0.0)
    p.add_argument("--every", type=int, default=10, help="md steps per sub-increment of a step's ramp (0: the jump)")
    p.add_argument("--no-jump", action="store_true", help="skip the jump protocol's runs")
    p.add_argument("--sub-increments", action="store_true", help="check every 10 against every 5 and 1 md steps")
    args = p.parse_args()
    result = main(args.pairs, args.steps, args.load, args.mu, args.mu_wall, args.every, not args.no_jump,
                  args.sub_increments)
    print(table(result))
    print(f"LAMMPS: {result['lammps']}; written {OUT.relative_to(ROOT)}")
