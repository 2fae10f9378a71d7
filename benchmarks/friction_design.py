"""Is C* still the best pattern for what the experiment measures? (the friction issue, section 5;
docs/experiments.md, "Design under friction")

Reads the run files of ``make friction-design`` (AFPO on configs/friction_slope.yaml, seeds 1-3
at the paper's budget, and on configs/friction_slope_worst.yaml, the worst over 20 draws of 2%
polydispersity at P = G = 20, both on quasi-static ramps) and values, by md's ramps (the
reference), C*, each seed's best, and the TOP best distinct patterns of each slope seed's final
population:
- the slope of F_o,3 against F_i over 0.08-0.2 at mu = 0.3 (the search's objective);
- its worst over 20 seeded draws of 1% and of 2% polydispersity (``over: worst``, the
  experiments' "< 2%"; configs/friction_ensemble_1pct.yaml's draws).
A pattern whose md ramp rearranges inside 0.08-0.2, or does not converge, has no value (None).

Usage: python benchmarks/friction_design.py [RUNS_DIR] [--top 3] [--out FILE.json]

Prints a markdown table and writes the rows as JSON (default RUNS_DIR/design_check.json).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from granforce.config import load_config  # noqa: E402
from granforce.config import friction_problem  # noqa: E402

C_STAR = "00100011001010100110001"
SEEDS = (1, 2, 3)


def problem(polydispersity: float | None):
    """configs/friction_slope.yaml on md's ramps; with ``polydispersity``, over 20 draws, worst."""
    cfg = yaml.safe_load((ROOT / "configs" / "friction_slope.yaml").read_text())
    cfg["scene"]["ramp_solver"] = "md"
    if polydispersity is not None:
        cfg["scene"]["polydispersity"] = polydispersity
        cfg["scene"]["ensemble"] = {"size": 20}
        cfg["objectives"][0]["over"] = "worst"
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "case.yaml"
        path.write_text(yaml.safe_dump(cfg))
        loaded, _ = load_config(path)
    return friction_problem(loaded)


def candidates(runs: Path, top: int) -> list[tuple[str, str, float | None]]:
    """(label, genome, the search's value) for C*, each seed's best and the slope seeds' top
    patterns (a worst-case run file that is not there is skipped)."""
    out = [("C*", C_STAR, None)]
    for seed in SEEDS:
        path = runs / f"worst_{seed}.h5"
        if path.exists():
            with h5py.File(path) as h5:
                out.append((f"worst 2% seed {seed} best", h5["best"].attrs["genome"], float(h5["best/objectives"][0])))
    for seed in SEEDS:
        with h5py.File(runs / f"slope_{seed}.h5") as h5:
            best = h5["best"].attrs["genome"]
            out.append((f"seed {seed} best", best, float(h5["best/objectives"][0])))
            genomes = h5["population/genomes"][-1]
            values = h5["population/objectives"][-1][:, 0]
        order = np.argsort(-np.nan_to_num(values, nan=-np.inf), kind="stable")
        seen = {best}
        for r in order:
            text = "".join(map(str, genomes[r]))
            if text in seen or not np.isfinite(values[r]):
                continue
            seen.add(text)
            out.append((f"seed {seed} #{len(seen)}", text, float(values[r])))
            if len(seen) > top:
                break
    return out


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="?", default=str(ROOT / "runs" / "friction"))
    ap.add_argument("--top", type=int, default=3)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    runs = Path(args.runs)
    problems = {"md": problem(None), "worst 1%": problem(0.01), "worst 2%": problem(0.02)}
    rows, done = [], set()
    t0 = time.perf_counter()
    for label, genome, searched in candidates(runs, args.top):
        if genome in done:
            continue
        done.add(genome)
        g = np.array([list(map(int, genome))], np.uint8)
        row = {"pattern": label, "genome": genome, "search (quasi-static)": searched}
        for name, prob in problems.items():
            values, ok = prob.evaluator(g)
            row[name] = float(values[0, 0]) if ok[0] else None
        rows.append(row)
        print(f"{label}: {row}  ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    cols = ["pattern", "genome", "search (quasi-static)", "md", "worst 1%", "worst 2%"]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for row in rows:
        print("| " + " | ".join(v if isinstance(v, str) else "-" if v is None else f"{v:.4f}"
                                for v in (row[c] for c in cols)) + " |")
    out = Path(args.out) if args.out else runs / "design_check.json"
    out.write_text(json.dumps(rows, indent=1))
    return rows


if __name__ == "__main__":
    main()
