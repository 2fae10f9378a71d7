"""A search in place against a search of fresh packings, with friction (issue 34, item 3;
docs/switching.md, "In place as a protocol for design").

Usage: python benchmarks/in_place_search.py [--load L] [--mu MU] [--mu-wall MW] [--steps S]
       [--seeds 1,2,3] [--population P] [--generations G] [--start GENOME]

The paper's scene with Mindlin friction (defaults: mu = 0.3, mu_wall = 0, as the LAMMPS check of
benchmarks/in_place_lammps.py), loaded by configs/friction_ramp.yaml's Instron ramp: switched on
at 0.005 on the touching lattice, then 0.005 a step to ``--load`` (default 0.05, 10 stages), each
stage 1,000 md steps and relaxed to 1e-8 F_i. One objective, O0 = F_o,3 / F_i (the middle disk
of the bottom row, granforce.design.objectives.paper_objectives), maximised by AFPO
(population 20, 20 generations, seeds 1-3 by default):

* in place: `protocol: {in_place_from: C*, steps: 10}`, run by granforce.pipeline.evolve.evolve
  as `granforce evolve` runs it (its run file under runs/in_place_search/): every candidate
  switched in place from C*'s ramped state, 10 linear stiffness steps at the last load;
* fresh: the same AFPO (same seeds, population, generations, mutation rate) on each pattern's own
  ramp from the touching lattice (granforce.dem.friction.ramp.frictional_ramp), O0 at the last load.

And every pattern within ``--flips`` (default 2) flips of the start, valued both ways (276 at 2).
Then the best of each is valued the other way (the best in place assembled fresh, the best
fresh switched in place from C*). Writes runs/in_place_search/summary.json; prints a table.
"""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from granforce.genome import genome_to_str, parse_genome, resolve_named  # noqa: E402

OUT = ROOT / "runs" / "in_place_search"


def config_text(load: float, mu: float, mu_wall: float, steps: int, start: str, population: int,
                generations: int) -> str:
    """The config of the search in place: configs/friction_ramp.yaml's ramp (0.005 a step) to ``load``."""
    count = max(1, int(round(load / 0.005)))
    ramp = f"{{start: {load / count!r}, stop: {load!r}, count: {count}}}" if count > 1 else repr(load)
    return (f"# benchmarks/in_place_search.py: O0 searched in place from {start}\n"
            f"scene:\n  load: {ramp}\n  ramp_steps: 1000\n"
            f"  friction: {{mu: {mu!r}, mu_wall: {mu_wall!r}, tangential: mindlin, kt_ratio: 1.0}}\n"
            "solver: {method: md, tol: 1.0e-8}\n"
            "objectives:\n  - {name: O0, kind: force, particles: [3]}\n"
            f"protocol: {{in_place_from: '{start}', steps: {steps}}}\n"
            f"afpo: {{population: {population}, generations: {generations}, seed: 1}}\n")


class FreshStart:
    """InPlaceProblem's start, answering every pattern by its own ramp (the fresh protocol)."""

    def __init__(self, cfg):
        from granforce.config.build import base_scene

        self.scene, self.friction = base_scene(cfg), cfg.scene.friction.law()
        self.loads = np.asarray(cfg.scene.loads(), float)
        self.genome = "fresh"   # no pattern is the start
        self.ramp_steps, self.tol, self.max_steps = cfg.scene.ramp_steps, cfg.solver.tol, cfg.solver.max_steps

    def end_forces(self, genome):
        from granforce.dem.friction.ramp import frictional_ramp

        r = frictional_ramp(self.scene, genome_to_str(genome), self.friction, self.loads, self.ramp_steps, self.tol,
                            self.max_steps)
        return r.forces[-1].copy(), bool(r.converged.all())

    def describe(self):
        return {"protocol": "fresh"}


def run_afpo(prob, seed: int, population: int, generations: int, rate: float):
    """evolve's loop for a one-objective problem: generation 0 at random, then G - 1 steps."""
    rng = np.random.default_rng(seed)
    algo = prob.afpo(population, rng, rate)
    t = time.perf_counter()
    algo.initial(None)
    while algo.generation < generations - 1:
        algo.step()
    seconds = time.perf_counter() - t
    genomes, values, conv, _, _ = algo.cache.arrays()
    ok = conv & np.isfinite(values[:, 0])
    b = int(np.flatnonzero(ok)[np.argmax(values[ok, 0])])
    return {"best": genome_to_str(genomes[b]), "O0": float(values[b, 0]), "evaluations": int(len(genomes)),
            "excluded": int((~ok).sum()), "seconds": seconds}, genomes, values, ok


def neighbourhood(in_place, fresh, start: str, flips: int) -> dict:
    """Every pattern within ``flips`` flips of the start, valued in place and fresh: the best of
    each, and each best's value the other way."""
    import itertools

    base = parse_genome(start)
    genomes = [base.copy()]
    for m in range(1, flips + 1):
        for idx in itertools.combinations(range(base.size), m):
            g = base.copy()
            g[list(idx)] ^= 1
            genomes.append(g)
    genomes = np.array(genomes, np.uint8)
    out = {"flips": flips, "patterns": int(len(genomes))}
    values = {}
    for name, prob in (("in_place", in_place), ("fresh", fresh)):
        t = time.perf_counter()
        v, ok = prob.evaluator(genomes)
        values[name] = np.where(ok, v[:, 0], np.nan)
        out[f"seconds_{name}"] = time.perf_counter() - t
        out[f"excluded_{name}"] = int((~ok).sum())
    for name, other in (("in_place", "fresh"), ("fresh", "in_place")):
        b = int(np.nanargmax(values[name]))
        out[f"best_{name}"] = {"genome": genome_to_str(genomes[b]), "flips": int((genomes[b] != base).sum()),
                               "O0": float(values[name][b]), f"O0_{other}": float(values[other][b]),
                               "rank_" + other: int((values[other] > values[other][b]).sum()) + 1}
    both = np.isfinite(values["in_place"]) & np.isfinite(values["fresh"])
    d = values["in_place"][both] - values["fresh"][both]
    out["in_place_minus_fresh"] = {"mean": float(d.mean()), "min": float(d.min()), "max": float(d.max()),
                                   "same_within_1e-3": int((np.abs(d) < 1e-3).sum())}
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--load", type=float, default=0.05)
    ap.add_argument("--mu", type=float, default=0.3)
    ap.add_argument("--mu-wall", type=float, default=0.0)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--population", type=int, default=20)
    ap.add_argument("--generations", type=int, default=20)
    ap.add_argument("--start", default="C*")
    ap.add_argument("--flips", type=int, default=2, help="also value every pattern this many flips or fewer "
                    "from the start, both ways")
    ap.add_argument("--tag", default="")
    args = ap.parse_args()

    from granforce.config import load_config
    from granforce.config.build import objective_specs
    from granforce.design.problems.in_place import InPlaceProblem
    from granforce.pipeline.evolve import evolve

    OUT.mkdir(parents=True, exist_ok=True)
    text = config_text(args.load, args.mu, args.mu_wall, args.steps, args.start, args.population, args.generations)
    cfg_path = OUT / f"config{args.tag}.yaml"
    cfg_path.write_text(text)
    cfg, text = load_config(cfg_path)
    seeds = [int(s) for s in args.seeds.split(",")]
    start_bits = resolve_named(args.start) or args.start

    from granforce.config import problem_from_config

    t = time.perf_counter()
    in_place = problem_from_config(cfg, None, "evolve")   # C*'s ramp, once; the searches' values below
    start_seconds = time.perf_counter() - t
    fresh = InPlaceProblem(FreshStart(cfg), objective_specs(cfg), in_place.constraints, in_place.n)

    def value(prob, genome):
        v, ok = prob.evaluator(parse_genome(genome)[None, :])
        return float(v[0, 0]) if ok[0] else None

    runs = []
    for seed in seeds:
        s = evolve(cfg, text, seed, OUT / f"in_place{args.tag}_s{seed}.h5", overwrite=True)
        ip = {"best": s.best["genome"], "O0": s.best["objectives"]["O0"], "evaluations": s.evaluations,
              "excluded": s.excluded + s.not_converged, "seconds": s.seconds, "protocol": s.best.get("protocol")}
        fr, *_ = run_afpo(fresh, seed, args.population, args.generations, cfg.afpo.mutation_rate)
        ip["O0_fresh"] = value(fresh, ip["best"])
        fr["O0_in_place"] = value(in_place, fr["best"])
        runs.append({"seed": seed, "in_place": ip, "fresh": fr})
        print(f"seed {seed}: in place best {ip['best']} O0 {ip['O0']:.4f} (fresh {ip['O0_fresh']:.4f}), "
              f"{ip['evaluations']} evaluations in {ip['seconds']:.1f} s; fresh best {fr['best']} O0 {fr['O0']:.4f} "
              f"(in place {fr['O0_in_place']}), {fr['evaluations']} evaluations in {fr['seconds']:.1f} s", flush=True)

    near = neighbourhood(in_place, fresh, start_bits, args.flips)
    print(f"within {args.flips} flips of {args.start}: {near['patterns']} patterns; best in place {near['best_in_place']}; "
          f"best fresh {near['best_fresh']}", flush=True)
    best_ip = max(runs, key=lambda r: r["in_place"]["O0"])["in_place"]
    best_fr = max(runs, key=lambda r: r["fresh"]["O0"])["fresh"]
    start_v = {"in_place": value(in_place, start_bits), "fresh": value(fresh, start_bits)}
    summary = {
        "scene": "the paper's 23 disks, Mindlin friction", "mu": args.mu, "mu_wall": args.mu_wall,
        "ramp": [float(x) for x in cfg.scene.loads()], "load": args.load, "ramp_steps": 1000, "tol": 1e-8,
        "steps": args.steps, "start": args.start, "start_bits": start_bits, "population": args.population,
        "generations": args.generations, "seeds": seeds, "start_seconds": start_seconds,
        "start_O0": start_v, "runs": runs,
        "best_in_place": best_ip, "best_fresh": best_fr,
        "same_pattern": best_ip["best"] == best_fr["best"],
        "evaluations": {"in_place": sum(r["in_place"]["evaluations"] for r in runs),
                        "fresh": sum(r["fresh"]["evaluations"] for r in runs)},
        "seconds": {"in_place": sum(r["in_place"]["seconds"] for r in runs),
                    "fresh": sum(r["fresh"]["seconds"] for r in runs)},
        "neighbourhood": near,
        "command": "python " + " ".join(sys.argv),
    }
    (OUT / f"summary{args.tag}.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps({k: summary[k] for k in ("start_O0", "best_in_place", "best_fresh", "same_pattern",
                                               "evaluations", "seconds")}, indent=2))


if __name__ == "__main__":
    main()
