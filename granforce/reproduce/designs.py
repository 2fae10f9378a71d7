"""The designs of docs/design.md (the paper's Fig. 1 and beyond), from the runs folder.

``python -m granforce.reproduce.designs runs`` (the ``design`` target of the Makefile) reads what the
design steps left there (the stored enumeration table, the enumerate and evolve JSON files),
solves the reference packings, and writes ``runs/design.json`` and the figures
``runs/fig_shield_network.png``, ``runs/fig_shield_front.png``.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from granforce.genome import NAMED_GENOMES
from granforce.reproduce.report import load_json

REFERENCES = {"all-soft": "0" * 23, "all-stiff": "1" * 23, "C*": NAMED_GENOMES["C*"]}


def next_patterns(table, spec, rows, count: int = 8) -> list[dict]:
    """The best ``count`` mirror-distinct patterns of a quantity over a stored enumeration."""
    from granforce.design.exhaustive import objective_values, genomes_of, mirror_indices
    from granforce.genome import genome_to_str

    values = objective_values(spec, table)
    score = np.where(np.isnan(values), np.inf, -values if spec.maximize else values)
    order = np.argsort(score, kind="stable")
    n = sum(rows)
    out, seen = [], set()
    for i in order:
        if len(out) == count:
            break
        m = int(mirror_indices(np.array([i]), rows)[0])
        if int(i) in seen or m in seen:
            continue
        seen.update((int(i), m))
        out.append({"genome": genome_to_str(genomes_of([i], n)[0]), "mirror": genome_to_str(genomes_of([m], n)[0]),
                    "value": float(values[i]), "soft": int(n - np.bitwise_count(np.int64(i)))})
    return out


def shield(folder: Path, config: Path) -> dict:
    """Fig. 1 made exact: the certified optimum of particle 12's largest contact force, the
    patterns after it, and how much it relieves particle 12 against reference packings."""
    from granforce.config import case_scenes, load_config, objective_specs, solver_settings
    from granforce.design.evaluate import simulate_genomes

    cfg, _ = load_config(config)
    spec = objective_specs(cfg)[0]
    cert = (load_json(folder, "enumerate_shield.json") or {}).get("optima", {}).get(spec.name)
    out = {"objective": spec.name, "certified": cert}
    genomes = dict(REFERENCES)
    best = cert["genome"] if cert else _best_found(folder, spec.name)
    if best:
        # without the enumeration, the best packing AFPO found (shield_power's seeds), marked so
        out["optimum_is"] = "certified" if cert else "best found by AFPO (shield_power seeds 1-3), not certified"
        genomes = {"optimum": best, **genomes}
    sim = simulate_genomes(case_scenes(cfg), list(genomes.values()), solver_settings(cfg), [spec], with_loads=True)
    values = {name: float(sim.objectives[r, 0]) for r, name in enumerate(genomes)}
    out["packings"] = {name: {"genome": g, spec.name: values[name], "converged": bool(sim.converged[r]),
                              "soft": g.count("0")} for r, (name, g) in enumerate(genomes.items())}
    if best:
        out["relief"] = {name: 1.0 - values["optimum"] / values[name] for name in REFERENCES}
    table_path = folder / "enumerate.h5"
    if table_path.is_file():
        from granforce.io.enumerate_h5 import read_forces

        table = read_forces(table_path, cfg.scene.rows)
        out["next"] = next_patterns(table, spec, cfg.scene.rows)
    out["_sim"] = sim
    out["_genomes"] = genomes
    return out


def _best_found(folder: Path, name: str):
    ev = load_json(folder, "evolve_shield_power.json") or {}
    runs = ev.get("runs", [ev] if "front" in ev else [])
    points = [p for r in runs for p in r.get("front", [])]
    return min(points, key=lambda p: p["objectives"][name])["genome"] if points else None


def shield_power(folder: Path) -> dict:
    """The exact front of (S12, soft count) and the AFPO fronts of seeds 1-3 over it."""
    exact = (load_json(folder, "enumerate_shield_power.json") or {}).get("front")
    ev = load_json(folder, "evolve_shield_power.json") or {}
    runs = ev.get("runs", [ev] if "front" in ev else [])
    out = {"exact": exact, "seeds": [{"seed": r["seed"], "front": r["front"], "hypervolume": r["hypervolume"]}
                                      for r in runs]}
    if exact:
        out["seeds"] = []
        hv_exact = shield_front_hypervolume(exact)
        out["hypervolume_exact"] = hv_exact
        for r in runs:
            out["seeds"].append({"seed": r["seed"], "front": r["front"], "hypervolume": r["hypervolume"],
                                 "ratio": r["hypervolume"] / hv_exact if hv_exact else None})
    return out


def router(folder: Path, config: Path) -> dict | None:
    """The router's exact front (`make router`), its most even design (the largest smaller of
    the two cases' forces), and the figures of both."""
    from granforce.config import case_scenes, load_config, objective_specs, solver_settings
    from granforce.plots.design import router_front_figure, router_network_figure
    from granforce.design.evaluate import simulate_genomes

    front = (load_json(folder, "enumerate_router.json") or {}).get("front")
    if not front:
        return None
    cfg, _ = load_config(config)
    specs = objective_specs(cfg)
    names = tuple(s.name for s in specs)
    balanced = max(front, key=lambda p: min(p["objectives"][n] for n in names))
    router_front_figure(folder / "fig_router_front.png", front, names, balanced)
    sim = simulate_genomes(case_scenes(cfg), [balanced["genome"]], solver_settings(cfg), specs, with_loads=True)
    router_network_figure(folder / "fig_router_network.png", sim, balanced["genome"])
    return {"front": front, "most_even": balanced,
            "most_even_converged": bool(sim.converged[0]), "most_even_rearranged": [bool(r.rearranged[0]) for r in sim.results]}


def shield_front_hypervolume(front, names=("S12", "soft"), reference=(1.0, 24.0)) -> float:
    """Area a (S12 down, soft count down) front dominates up to ``reference`` (docs/afpo.md)."""
    from granforce.search.pareto import hypervolume_2d

    s = np.array([p["objectives"][names[0]] for p in front], float)
    c = np.array([p["objectives"][names[1]] for p in front], float)
    return hypervolume_2d(s, -c, reference[0], -reference[1])


def main(argv: list[str]) -> int:
    folder = Path(argv[0] if argv else "runs")
    root = Path(__file__).resolve().parents[2]
    result = {}
    sh = shield(folder, root / "configs" / "shield.yaml")
    sim, genomes = sh.pop("_sim"), sh.pop("_genomes")
    result["shield"] = sh
    result["shield_damaged"] = (load_json(folder, "enumerate_shield_damaged.json") or {}).get("optima")
    damaged_table = folder / "enumerate_shield_damaged.h5"
    if result["shield_damaged"] and damaged_table.is_file():
        from granforce.config import check_satisfiable, load_config, objective_specs
        from granforce.io.enumerate_h5 import read_forces

        cfg, _ = load_config(root / "configs" / "shield_damaged.yaml")
        table = read_forces(damaged_table, cfg.scene.rows, check_satisfiable(cfg))
        result["shield_damaged_next"] = next_patterns(table, objective_specs(cfg)[0], cfg.scene.rows)
    result["shield_power"] = shield_power(folder)
    result["router"] = router(folder, root / "configs" / "router.yaml")
    from granforce.plots.design import shield_front_figure, shield_network_figure

    if "optimum" in genomes:
        shield_network_figure(folder / "fig_shield_network.png", sim, list(genomes), sh)
    if result["shield_power"].get("exact") or result["shield_power"].get("seeds"):
        shield_front_figure(folder / "fig_shield_front.png", result["shield_power"])
    (folder / "design.json").write_text(json.dumps(result, indent=1) + "\n")
    print(f"{folder / 'design.json'} written")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
