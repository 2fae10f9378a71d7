"""Gradient design at scale (issue 24, section 4; docs/design.md, "Gradient design at scale").

Two parts, on the lattices of benchmarks/scale.py (rows L, L-1, L, ..., load 0.002 L, so every
top disk carries 0.002 of the wall's load):

``compare``: ``--algorithm gradient`` against AFPO at equal evaluations on the 410-disk lattice
(L = 20, 21 rows), seeds SEEDS, budget B, AFPO with population P for B // P generations:
a shield of the central disk 206 (its largest contact force, minimised, as configs/shield.yaml)
and a router: a point press PRESS on the top row's left end (disk 391), the floor force under
the bottom row's right end (disk 20) maximised (configs/router.yaml's left case). Run files go
to OUT/compare/ (a rerun reads them); the table and the figure (granforce.plots.evolution, as
benchmarks/gradient_compare.py, whose run_case and summarise this reuses) are written there.

``success``: a success table in the manner of Rocks et al. (PNAS 2017). For each size, PAIRS
(source, target) pairs from numpy's default_rng(PAIR_SEED): the source a random top-row disk
pressed by PRESS on top of the wall's load, the target a random disk of the lower half (rows
0 .. R // 2 - 1, the floor row included). The objective: the target's largest contact force,
minimised. Success: best / all-soft value <= RATIO within SUCCESS_BUDGET evaluations. Pair i runs
the gradient design (and, with --afpo, AFPO at P = 10 for SUCCESS_BUDGET // 10 generations) with
seed i + 1. Each pair's row is appended to OUT/success_N.jsonl at once; a rerun skips the pairs
there.

``pack``: ``compare``'s two cases on a disordered packing, ``pack --n PACK_N --seed 1`` (written
once to OUT/pack/) at the load it was jammed under: a shield of the disk nearest the packing's
middle, and a router from a press on the top layer's leftmost disk to the floor force under the
rightmost bottom disk. Budget PACK_BUDGET, seeds PACK_SEEDS, AFPO at P = 10; both start from
random patterns, as on the lattice. On a file's scene md decides every solve (docs/scenes.md,
"Solvers"): 1-3 s a solve near the file's all-soft pattern, 5-8 s for a random one.

The press: PRESS = 0.002 (one top disk's share of the wall's load). A press as large as the
wall's load F_i itself (router.yaml's proportion), or F_i / 4, rearranges the 410-disk lattice:
md decides and a solve takes 6-15 s instead of 30-50 ms (measured here, 2026-12-23).

Usage: python benchmarks/design_scale.py [--parts compare,success,pack] [--out runs/design_scale]
       [--seeds 1-5] [--budget 400] [--population 20] [--figure PNG] [--sizes 105,410,1007] [--pairs 20]
       [--success-budget 100] [--afpo] [--ratio 0.5] [--pair-seed 24] [--press 0.002]
       [--pack-n 1000] [--pack-seeds 1] [--pack-budget 100] [--pack-figure PNG]

Time on the shared, loaded 2-core machine (one process, 2026-12-23): compare at B = 400, seeds
1-5, 13 minutes (40-50 s a shield run, 25-30 s a router run); success at 100 evaluations,
gradient and AFPO, 3 s a pair at 105 disks, 14 s at 410, 21 s at 1,007 (83 s before c67e3f5,
whose sparse Hessian for the adjoint gives the same pairs bit for bit; 23 s for pairs 21-50).
pack at B = 100: 10-17 minutes a run (two processes side by side, 20 runs for seeds 1-5).
``make design-scale`` (50 pairs at each size, pack seeds 1-5): about 6 hours on one core."""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from gradient_compare import HEADER, run_case, summarise  # noqa: E402

from granforce.config import parse_config  # noqa: E402
from granforce.pipeline.gradient_run import design  # noqa: E402
from granforce.config import problem_from_config  # noqa: E402
from granforce.pipeline.evolve import evolve  # noqa: E402
from granforce.pipeline.seeds import parse_seeds  # noqa: E402
from granforce.plots.evolution import best_against_evaluations, evaluations_figure  # noqa: E402
from granforce.design.evaluate import simulate_genomes  # noqa: E402

LATTICES = {105: (10, 11), 410: (20, 21), 1007: (31, 33)}   # N: (L, rows), benchmarks/scale.py


def lattice(n_disks: int) -> tuple[list, float]:
    L, R = LATTICES[n_disks]
    rows = [L if j % 2 == 0 else L - 1 for j in range(R)]
    assert sum(rows) == n_disks
    return rows, round(0.002 * L, 6)


def scene_text(rows: list, load: float) -> str:
    return f"scene:\n  rows: {rows}\n  k_ratio: 3.0\n  load: {load}\n"


def shield_and_router(scene: str, load: float, centre: int, source: int, target: int, press: float,
                      tag: str) -> dict:
    """The two cases on a scene's text: the shield of ``centre`` (its largest contact force,
    minimised) and the router from a press on ``source`` to the floor force under ``target``."""
    return {
        f"S{centre}_{tag}": scene + f"objectives:\n  - {{name: S{centre}, kind: contact, particles: [{centre}], "
                                    "measure: max, sense: min}\n",
        f"F{target}_{tag}": scene + f"load_cases:\n  - {{name: press, top: {load!r}, points: {{{source}: [0, {-press}]}}}}\n"
                                    f"objectives:\n  - {{name: F{target}, kind: force, particles: [{target}], "
                                    "case: press, sense: max}\n",
    }


def compare_configs(press: float) -> dict:
    rows, load = lattice(410)
    R = len(rows)
    centre = sum(rows[: R // 2]) + rows[R // 2] // 2 + 1        # 206, the middle row's middle disk
    source = sum(rows) - rows[-1] + 1                              # 391, the top row's left end
    target = rows[0]                                               # 20, the bottom row's right end
    return shield_and_router(scene_text(rows, load), load, centre, source, target, press, "410")


def run_cases(cases: dict, out: Path, seeds, budget: int, population: int, label: str, figure: Path,
              only: str = "") -> list[str]:
    """Every case of ``cases`` (only those named in ``only``, by objective, where given) by AFPO
    and the gradient design, seeds ``seeds``: the table, OUT/compare.json and .md, the figure."""
    table, panels, payload = list(HEADER), [], {}
    for name, text in cases.items():
        objective = name.split("_")[0]
        if only and objective not in only.split(","):
            continue
        path = out / f"{name}.yaml"
        path.write_text(text)
        t0 = time.perf_counter()
        res = run_case(name, text, path, out, seeds, budget, population)
        secs = time.perf_counter() - t0
        table += summarise(name, res, None)
        panels.append({"title": f"{objective} ({label}): B = {budget:,}, AFPO P = {population}",
                       "optimum": None, "runs": res["curves"], "ylabel": objective})
        payload[name] = {"config": str(path), "rows": res["rows"], "seconds": secs}
        print("\n".join(table[-2:]), f"({secs:.0f} s)", flush=True)
    (out / "compare.json").write_text(json.dumps({"budget": budget, "population": population, "seeds": seeds,
                                                  "cases": payload}, indent=1))
    (out / "compare.md").write_text("\n".join(table) + "\n")
    evaluations_figure(figure, panels)
    return table


def compare(args) -> list[str]:
    out = args.out / "compare"
    out.mkdir(parents=True, exist_ok=True)
    return run_cases(compare_configs(args.press), out, parse_seeds(args.seeds), args.budget, args.population,
                     "410 disks", args.figure or out / "design_scale_410.png")


def pack_configs(out: Path, n: int, seed: int, press: float) -> dict:
    """The shield and the router of ``compare`` on a ``pack --n N --seed S`` file (written once to
    OUT) at the load it was jammed under: the disk nearest the packing's middle, and a press on
    the top layer's leftmost disk with the floor force under the rightmost bottom disk maximised."""
    from granforce.config import scene_from_config
    from granforce.dem.pack import pack, write_packing

    path = (out / f"pack{n}_s{seed}.csv").resolve()
    if not path.exists():
        write_packing(path, pack(n, seed), seed, None)
    note = next(line for line in path.read_text().splitlines() if "jammed under the top load" in line)
    load = float(note.split("top load ")[1].split()[0])
    base = f"scene:\n  disks: {path}\n  load: {load!r}\n"
    scene = scene_from_config(parse_config(base, str(path)))
    x, y = scene.q0[0:2 * scene.n:2], scene.q0[1:2 * scene.n:2]
    centre = int(np.argmin((x - scene.width / 2) ** 2 + (y - y.max() / 2) ** 2)) + 1
    top = np.flatnonzero(y + scene.radius > (y + scene.radius).max() - 1.0)
    source = int(top[np.argmin(x[top])]) + 1
    target = scene.n_bottom                        # the bottom disks come first, left to right
    return shield_and_router(base, load, centre, source, target, press, f"pack{n}")


def pack_compare(args) -> list[str]:
    """``compare`` on the pack scene: gradient against AFPO (P = 10) at PACK_BUDGET evaluations."""
    out = args.out / "pack"
    out.mkdir(parents=True, exist_ok=True)
    return run_cases(pack_configs(out, args.pack_n, 1, args.press), out, parse_seeds(args.pack_seeds),
                     args.pack_budget, 10, f"pack, {args.pack_n} disks", args.pack_figure or out / "design_pack.png",
                     args.pack_cases)


def pairs(rows: list, count: int, rng) -> list:
    n = sum(rows)
    top = np.arange(n - rows[-1] + 1, n + 1)
    lower = np.arange(1, sum(rows[: len(rows) // 2]) + 1)
    return [(int(rng.choice(top)), int(rng.choice(lower))) for _ in range(count)]


def success_config(rows: list, load: float, press: float, source: int, target: int) -> str:
    return (scene_text(rows, load)
            + f"load_cases:\n  - {{name: press, top: {load}, points: {{{source}: [0, {-press}]}}}}\n"
            + f"objectives:\n  - {{name: S{target}, kind: contact, particles: [{target}], measure: max, "
              "sense: min, case: press}\n")


def to_ratio(path: Path, soft: float, ratio: float):
    """(best / soft, the evaluations to best <= ratio * soft or None) from a run file."""
    e, b, _ = best_against_evaluations(path)
    hit = np.flatnonzero(b <= ratio * soft)
    return float(b[-1] / soft), (int(e[hit[0]]) if hit.size else None)


def success(args) -> list[str]:
    lines = [f"| N | pairs | budget | gradient: reached <= {args.ratio} | median evaluations to it | "
             "median best / all soft | AFPO: reached | AFPO's median best / all soft | seconds a pair |",
             "|---|---|---|---|---|---|---|---|---|"]
    tmp = args.out / "success_runs"
    tmp.mkdir(parents=True, exist_ok=True)
    for n_disks in (int(x) for x in args.sizes.split(",")):
        rows, load = lattice(n_disks)
        log = args.out / f"success_{n_disks}.jsonl"
        done = [json.loads(x) for x in log.read_text().splitlines()] if log.exists() else []
        for i, (source, target) in enumerate(pairs(rows, args.pairs, np.random.default_rng(args.pair_seed))):
            if i < len(done):
                continue
            t0 = time.perf_counter()
            text = success_config(rows, load, args.press, source, target)
            cfg = parse_config(text, f"pair {i}")
            prob = problem_from_config(cfg, None, "evolve")
            soft = float(simulate_genomes(prob.scenes, np.zeros((1, n_disks), np.uint8), prob.settings,
                                          prob.specs).objectives[0, 0])
            row = {"pair": i, "source": source, "target": target, "all_soft": soft}
            g = tmp / f"N{n_disks}_p{i}_gradient.h5"
            design(cfg, text, i + 1, g, args.success_budget, overwrite=True)
            row["gradient"], row["gradient_to_ratio"] = to_ratio(g, soft, args.ratio)
            if args.afpo:
                a = tmp / f"N{n_disks}_p{i}_afpo.h5"
                evolve(cfg, text, i + 1, a, population=10, generations=args.success_budget // 10, overwrite=True)
                row["afpo"], row["afpo_to_ratio"] = to_ratio(a, soft, args.ratio)
            row["seconds"] = time.perf_counter() - t0
            done.append(row)
            with log.open("a") as fh:
                fh.write(json.dumps(row) + "\n")
            print(n_disks, json.dumps(row), flush=True)
        gr = np.array([r["gradient"] for r in done])
        reach = [r["gradient_to_ratio"] for r in done if r["gradient_to_ratio"] is not None]
        af = np.array([r["afpo"] for r in done if "afpo" in r])
        lines.append(f"| {n_disks} | {len(done)} | {args.success_budget} | {(gr <= args.ratio).sum()}/{len(done)} | "
                     f"{int(np.median(reach)) if reach else '-'} | {np.median(gr):.3f} | "
                     + (f"{(af <= args.ratio).sum()}/{af.size} | {np.median(af):.3f} | " if af.size else "- | - | ")
                     + f"{np.mean([r['seconds'] for r in done]):.0f} |")
        print(lines[-1], flush=True)
    (args.out / "success.md").write_text("\n".join(lines) + "\n")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", default="compare,success")
    ap.add_argument("--out", type=Path, default=ROOT / "runs/design_scale")
    ap.add_argument("--seeds", default="1-5")
    ap.add_argument("--budget", type=int, default=400)
    ap.add_argument("--population", type=int, default=20)
    ap.add_argument("--press", type=float, default=0.002)
    ap.add_argument("--figure", type=Path, default=None, help="default OUT/compare/design_scale_410.png")
    ap.add_argument("--sizes", default="105,410,1007")
    ap.add_argument("--pairs", type=int, default=20)
    ap.add_argument("--success-budget", type=int, default=100)
    ap.add_argument("--afpo", action="store_true")
    ap.add_argument("--ratio", type=float, default=0.5)
    ap.add_argument("--pair-seed", type=int, default=24)
    ap.add_argument("--pack-n", type=int, default=1000)
    ap.add_argument("--pack-seeds", default="1")
    ap.add_argument("--pack-budget", type=int, default=100)
    ap.add_argument("--pack-figure", type=Path, default=None, help="default OUT/pack/design_pack.png")
    ap.add_argument("--pack-cases", default="", help="only these cases, by objective name (S495,F28)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    parts = args.parts.split(",")
    table = compare(args) if "compare" in parts else []
    lines = success(args) if "success" in parts else []
    packed = pack_compare(args) if "pack" in parts else []
    print("\n".join(table + [""] + lines + [""] + packed))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
