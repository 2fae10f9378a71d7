"""The run file of a static gate search (docs/hdf5.md, "Static gate runs"), one per seed, written
whole through NAME.partial when the seed's run ends, so a killed run leaves no half file and
``--resume`` reruns only the seeds without one.

    /                attrs: kind "static gate run", seed, config (YAML), algorithm, objective,
                            evaluations, evaluations_to_best, provenance (granforce.io.hdf5)
    /genes/lower, /genes/upper, /genes/names       (g,) each gene's bounds and name (k3, e10)
    /archive/genes   (E, g) every design evaluated, in order (the E-th is evaluation E)
    /archive/values  (E, k) the objectives (NaN where infeasible), /archive/feasible (E,)
    /best            attrs: evaluation, objectives, perfect (JSON); datasets genes (g,), stiffness (n,),
                     expansion (n,), outputs (cases,), cases (cases,) names
"""
from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from granforce.io.hdf5 import new_file, write_provenance, write_strings

KIND = "static gate run"


def write_gate_run(path: str | Path, config_text: str, seed: int, algorithm: str, objective: str, names: list,
                   lower, upper, gene_names, genes, values, feasible, best: dict) -> None:
    with new_file(path) as h5:
        write_provenance(h5, KIND, config_text, seed, algorithm=algorithm, objective=objective,
                         evaluations=int(len(genes)), evaluations_to_best=int(best["evaluation"]))
        g = h5.create_group("genes")
        g.create_dataset("lower", data=np.asarray(lower, float))
        g.create_dataset("upper", data=np.asarray(upper, float))
        write_strings(g, "names", gene_names)
        a = h5.create_group("archive")
        a.create_dataset("genes", data=np.asarray(genes, float).reshape(len(genes), len(lower)), compression="gzip")
        a.create_dataset("values", data=np.asarray(values, float).reshape(len(genes), len(names)))
        a.create_dataset("feasible", data=np.asarray(feasible, bool))
        write_strings(a, "objectives", names)
        b = h5.create_group("best")
        b.attrs["evaluation"] = int(best["evaluation"])
        b.attrs["objectives"] = json.dumps(best["objectives"])
        b.attrs["perfect"] = json.dumps(best["perfect"])
        for key in ("genes", "stiffness", "expansion", "outputs"):
            b.create_dataset(key, data=np.asarray(best[key], float))
        write_strings(b, "cases", best["cases"])


def read_gate_run(path: str | Path) -> dict:
    """The summary a finished run file holds (what ``evolve --json`` reports of it)."""
    with h5py.File(path, "r") as h5:
        if h5.attrs.get("kind") != KIND:
            raise ValueError(f"{path}: not a static gate run file")
        b = h5["best"]
        return {"seed": int(h5.attrs["seed"]), "algorithm": str(h5.attrs["algorithm"]),
                "objective": str(h5.attrs["objective"]), "evaluations": int(h5.attrs["evaluations"]),
                "evaluations_to_best": int(h5.attrs["evaluations_to_best"]),
                "best": {"genes": b["genes"][()].tolist(), "stiffness": b["stiffness"][()].tolist(),
                         "expansion": b["expansion"][()].tolist(), "objectives": json.loads(b.attrs["objectives"]),
                         "perfect": json.loads(b.attrs["perfect"]),
                         "outputs": dict(zip([c.decode() if isinstance(c, bytes) else str(c) for c in b["cases"][()]],
                                             b["outputs"][()].tolist()))},
                "out": str(path)}
