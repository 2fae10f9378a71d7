"""The HDF5 layout of ``granforce enumerate`` on a friction scene (kind ``enumerate-friction``,
docs/performance.md "Friction scenes"): one row per allowed pattern, its objectives as its
relaxation valued them, and the optima."""
from __future__ import annotations

import json

import numpy as np

from granforce.design.problems.plain import EXCLUDED_REASONS
from granforce.io.hdf5 import new_file, write_provenance

KIND = "enumerate-friction"


def write_friction_enumeration(path, indices: np.ndarray, genomes: np.ndarray, rows, names: list, certificates,
                               front, config_text: str, settings_json: str) -> None:
    with new_file(path) as h5:
        write_provenance(h5, KIND, config_text, seed=None, solver=settings_json, seconds=rows.seconds,
                         main_table="index,genomes,values,reason")
        h5.create_dataset("index", data=indices.astype(np.int64))
        h5.create_dataset("genomes", data=genomes.astype(np.uint8), compression="gzip", compression_opts=1)
        v = h5.create_dataset("values", data=rows.values)
        v.attrs["names"] = json.dumps(list(names))
        r = h5.create_dataset("reason", data=rows.reason)
        r.attrs["codes"] = json.dumps({"0": "a value", **{str(c): why for c, why in EXCLUDED_REASONS.items()}})
        g = h5.create_group("optima")
        for c in certificates:
            o = g.create_group(c.name)
            for key in ("value", "genome", "ties", "candidates", "md_max_difference", "how"):
                value = getattr(c, key)
                o.attrs[key] = np.nan if value is None else value
        if front is not None:
            fr = h5.create_group("front")
            fr.create_dataset("genomes", data=np.array([[int(ch) for ch in p["genome"]] for p in front], np.uint8))
            fr.create_dataset("objectives", data=np.array([[p["objectives"][k] for k in names] for p in front],
                                                          float).reshape(len(front), len(names)))
            fr.attrs["objective_names"] = json.dumps(list(names))
