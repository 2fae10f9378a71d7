"""Gradient design against AFPO at equal evaluations (docs/design.md, "Gradient design").

For each case and seed, AFPO runs with population P for B // P generations (its evaluations are
the patterns it solves, at most B) and the gradient design with a budget of B evaluations (its
solves and its adjoints). Both write their run files to OUT/; every number printed is read back
from those files (granforce.plots.evolution.best_against_evaluations), so a rerun of the same
command gives the same numbers. Reported per case, over seeds:

* the best value each reaches within B, and how many seeds reach the certified optimum;
* the evaluations each needs to reach AFPO's final value of that seed (the gradient's "-" where
  it never does), and the evaluations to its own final best (``evaluations_to_best``).

The paper's scene (23 disks): O0 (feasibility.yaml), O1 (case1.yaml), O2 (case2.yaml) and S12
(shield.yaml), whose optima are certified by the 2^23 enumeration (granforce/reproduce/data). ``--large``
adds a lattice of 410 disks (rows 20, 19, ..., 21 rows, load 0.002 L as benchmarks/scale.py):
a shield of its central disk and a router to its bottom-left disk, with small budgets, as each
solve there takes a good fraction of a second on one core.

Usage: python benchmarks/gradient_compare.py [--out runs/gradient_compare] [--budget 2000]
       [--population 50] [--seeds 1-5] [--figure docs/img/gradient_compare.png] [--large]
       [--large-budget 200] [--large-population 20] [--large-seeds 1-5] [--paper-budget]

``--paper-budget`` also runs AFPO at each config's own P x G (the paper's: 50 x 250 for O0,
100 x 500 for the others) and reports the evaluations it needs for the certified optimum.
``make gradient-compare`` runs it all (about 15 minutes on the shared machine)."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from granforce.config import parse_config  # noqa: E402
from granforce.pipeline.gradient_run import design  # noqa: E402
from granforce.pipeline.evolve import evolve  # noqa: E402
from granforce.pipeline.seeds import parse_seeds  # noqa: E402
from granforce.plots.evolution import best_against_evaluations, evaluations_figure  # noqa: E402

CERT = json.loads((ROOT / "granforce/reproduce/data/certified_enumeration.json").read_text())["optima"]
DESIGN = json.loads((ROOT / "granforce/reproduce/data/certified_design.json").read_text())
PAPER = {"O0": ("feasibility", CERT["O0"]["value"]), "O1": ("case1", CERT["O1"]["value"]),
         "O2": ("case2", CERT["O2"]["value"]), "S12": ("shield", DESIGN["shield"]["S12"]["value"])}
# the certified values carry the solver's round-off; a value within this of one is that optimum
SAME = 1e-9


def large_configs() -> dict:
    """The 410-disk lattice's two objectives as config texts (no certified optimum there)."""
    L, R = 20, 21
    rows = [L if j % 2 == 0 else L - 1 for j in range(R)]
    centre = sum(rows[: R // 2]) + rows[R // 2] // 2 + 1       # the middle disk of the middle row
    scene = f"scene:\n  rows: {rows}\n  k_ratio: 3.0\n  load: {0.002 * L}\n"
    return {
        f"S{centre}_410": scene + f"objectives:\n  - {{name: S{centre}, kind: contact, particles: [{centre}], "
                                  "measure: max, sense: min}\n",
        "F1_410": scene + "objectives:\n  - {name: F1, kind: force, particles: [1]}\n",
    }


def run_case(name: str, text: str, config_path: Path, out: Path, seeds, budget: int, population: int) -> dict:
    cfg = parse_config(text, str(config_path))
    rows = []
    curves = {"afpo": [], "gradient": []}
    for s in seeds:
        files = {a: out / f"{name}_{a}_s{s}.h5" for a in curves}
        if not files["afpo"].exists():
            evolve(cfg, text, s, files["afpo"], population=population, generations=budget // population)
        if not files["gradient"].exists():
            design(cfg, text, s, files["gradient"], budget)
        c = {a: best_against_evaluations(p) for a, p in files.items()}
        maximize = c["afpo"][2]
        final = float(c["afpo"][1][-1])

        def reach(e, b, v):
            hit = np.flatnonzero(b >= v - SAME if maximize else b <= v + SAME)
            return int(e[hit[0]]) if hit.size else None

        row = {"seed": s}
        for a, (e, b, _) in c.items():
            curves[a].append((e, b))
            row[a] = {"best": float(b[-1]), "evaluations": int(e[-1]), "to_best": reach(e, b, float(b[-1])),
                      "to_afpo_final": reach(e, b, final)}
        rows.append(row)
    return {"rows": rows, "curves": curves, "maximize": maximize}


def summarise(name: str, result: dict, optimum) -> list[str]:
    def fmt(x):
        return "-" if x is None else f"{x:,}"

    lines = []
    for a in ("afpo", "gradient"):
        rs = [r[a] for r in result["rows"]]
        best = [r["best"] for r in rs]
        at_opt = "" if optimum is None else sum(abs(b - optimum) < SAME for b in best)
        to_final = [r["to_afpo_final"] for r in rs]
        med = [x for x in to_final if x is not None]
        lines.append(f"| {name} | {a} | {fmt(max(r['evaluations'] for r in rs))} | "
                     f"{min(best) if not result['maximize'] else max(best):.6f} / "
                     f"{np.median(best):.6f} / {(max(best) if not result['maximize'] else min(best)):.6f} | "
                     f"{at_opt}{'' if optimum is None else '/' + str(len(rs))} | "
                     f"{' '.join(fmt(x) for x in to_final)} | "
                     f"{fmt(int(np.median(med))) if len(med) == len(rs) else '-'} | "
                     f"{' '.join(fmt(r['to_best']) for r in rs)} |")
    return lines


HEADER = ["| case | algorithm | evaluations (max over seeds) | best value: best / median / worst seed | "
          "seeds at the certified optimum | evaluations to AFPO's final value, seed by seed | median | "
          "evaluations to its own final best |",
          "|---|---|---|---|---|---|---|---|"]


def paper_budget(out: Path, seeds, payload: dict) -> list[str]:
    """AFPO at the configs' own budgets (the paper's P x G): the evaluations it needs for the
    certified optimum, beside the gradient's at B."""
    lines = ["", "| case | AFPO P x G | seeds at the certified optimum | evaluations to it, seed by seed | "
                 "gradient's, seed by seed (budget B) |", "|---|---|---|---|---|"]
    for name, (config, optimum) in PAPER.items():
        path = ROOT / f"configs/{config}.yaml"
        text = path.read_text()
        cfg = parse_config(text, str(path))
        reached = []
        for s in seeds:
            f = out / f"{name}_afpo_paper_s{s}.h5"
            if not f.exists():
                evolve(cfg, text, s, f)
            e, b, big = best_against_evaluations(f)
            hit = np.flatnonzero(b >= optimum - SAME if big else b <= optimum + SAME)
            reached.append(int(e[hit[0]]) if hit.size else None)
        grad = [r["gradient"]["to_best"] if abs(r["gradient"]["best"] - optimum) < SAME else None
                for r in payload[name]["rows"]]
        payload[name]["afpo_paper_budget"] = {"population": cfg.afpo.population, "generations": cfg.afpo.generations,
                                              "to_optimum": reached}
        lines.append(f"| {name} | {cfg.afpo.population} x {cfg.afpo.generations} | "
                     f"{sum(x is not None for x in reached)}/{len(seeds)} | "
                     f"{' '.join('-' if x is None else f'{x:,}' for x in reached)} | "
                     f"{' '.join('-' if x is None else f'{x:,}' for x in grad)} |")
        print(lines[-1], flush=True)
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "runs/gradient_compare")
    ap.add_argument("--budget", type=int, default=2000)
    ap.add_argument("--population", type=int, default=50)
    ap.add_argument("--seeds", default="1-5")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs/img/gradient_compare.png")
    ap.add_argument("--large", action="store_true")
    ap.add_argument("--paper-budget", action="store_true")
    ap.add_argument("--large-budget", type=int, default=200)
    ap.add_argument("--large-population", type=int, default=20)
    ap.add_argument("--large-seeds", default="1-5")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    seeds = parse_seeds(args.seeds)
    table, panels, payload = list(HEADER), [], {}
    for name, (config, optimum) in PAPER.items():
        path = ROOT / f"configs/{config}.yaml"
        res = run_case(name, path.read_text(), path, args.out, seeds, args.budget, args.population)
        table += summarise(name, res, optimum)
        panels.append({"title": f"{name} ({config}.yaml, 23 disks): B = {args.budget:,}, AFPO P = {args.population}",
                       "optimum": optimum, "runs": res["curves"], "ylabel": name})
        payload[name] = {"config": f"configs/{config}.yaml", "optimum": optimum, "rows": res["rows"]}
        print("\n".join(table[-2:]), flush=True)
    paper = paper_budget(args.out, seeds, payload) if args.paper_budget else []
    if args.large:
        for name, text in large_configs().items():
            path = args.out / f"{name}.yaml"
            path.write_text(text)
            res = run_case(name, text, path, args.out, parse_seeds(args.large_seeds), args.large_budget,
                           args.large_population)
            table += summarise(name, res, None)
            panels.append({"title": f"{name.split('_')[0]} (410 disks): B = {args.large_budget:,}, "
                                    f"AFPO P = {args.large_population}", "optimum": None, "runs": res["curves"],
                           "ylabel": name.split("_")[0]})
            payload[name] = {"config": str(path), "optimum": None, "rows": res["rows"]}
            print("\n".join(table[-2:]), flush=True)
    (args.out / "compare.json").write_text(json.dumps(
        {"budget": args.budget, "population": args.population, "seeds": seeds, "cases": payload}, indent=1))
    table += paper           # a table of its own, after the one of equal budgets
    (args.out / "compare.md").write_text("\n".join(table) + "\n")
    if args.figure:
        evaluations_figure(args.figure, panels)
    print("\n".join(table))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
