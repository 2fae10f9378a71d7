"""granforce's composed solver beside Welch et al.'s own FIRE on their static-gate scene
(docs/gates.md, "Reproduced"): random designs of both genes, every input case of the size
encoding, the states' largest position and output differences and the time of a solve.

Their code is not part of granforce: point --their-code at a folder holding their
MD_functions.py (github.com/piperwelch/static_logic_gates, evolve_logic_gates/), e.g.

    git -C MIRROR show HEAD:evolve_logic_gates/MD_functions.py > /tmp/welch_code/MD_functions.py
    python benchmarks/welch_fire.py --their-code /tmp/welch_code --designs 50
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--their-code", type=Path, required=True)
    ap.add_argument("--designs", type=int, default=50)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    sys.path.insert(0, str(args.their_code))
    from MD_functions import FIRE_VL, ForceWall   # their solver, imported at run time

    from granforce.config import load_config
    from granforce.config.composed import static_gate_problem

    cfg, _ = load_config(ROOT / "configs" / "welch_size.yaml")
    problem = static_gate_problem(cfg)
    problem.outcomes(problem.space.sample(np.random.default_rng(0), 1)[0])   # compiled before timing
    rng = np.random.default_rng(args.seed)
    ours_t, theirs_t, dq, dF = [], [], [], []
    for genes in problem.space.sample(rng, args.designs):
        k, e = problem.space.decode(genes)
        for case in problem.cases:
            scene, kc = problem.case_scene_and_k(case, k, e)
            t0 = time.perf_counter()
            from granforce.dem.composed.static import static_state

            state = static_state(scene, kc)
            t1 = time.perf_counter()
            x, y = scene.positions[0::2].copy(), scene.positions[1::2].copy()
            D = 2.0 * scene.radius
            FIRE_VL(scene.n, x, y, D.copy(), scene.width, scene.height, kc.copy())
            t2 = time.perf_counter()
            _, fy = ForceWall(scene.n, x, y, D, scene.width, scene.height, kc)
            ours_t.append(t1 - t0)
            theirs_t.append(t2 - t1)
            dq.append(max(np.abs(state.q[0::2] - x).max(), np.abs(state.q[1::2] - y).max()))
            dF.append(abs(state.wall_forces(2)[1] - abs(fy[1])))
    print(f"{len(dq)} solves ({args.designs} designs x {len(problem.cases)} cases)")
    print(f"largest position difference {max(dq):.2e} D, largest output difference {max(dF):.2e} k_soft D")
    print(f"median time a solve: granforce {1e3 * statistics.median(ours_t):.2f} ms, "
          f"theirs {1e3 * statistics.median(theirs_t):.1f} ms, "
          f"ratio {statistics.median(theirs_t) / statistics.median(ours_t):.0f}x")


if __name__ == "__main__":
    main()
