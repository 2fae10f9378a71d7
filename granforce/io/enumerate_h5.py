"""The HDF5 layout of ``granforce enumerate`` (docs/performance.md)."""
from __future__ import annotations

import numpy as np

from granforce.io.hdf5 import new_file, open_result, write_provenance

BIT_ORDER = "bit p (least significant first) of a pattern's index is genome character p, particle p+1; 1 = stiff"


def write_enumeration(path, enum, certificates, front, cfg, config_text: str, start: str | None) -> None:
    with new_file(path) as h5:
        write_provenance(h5, "enumerate", config_text, seed=None, bit_order=BIT_ORDER, rows=list(enum.rows),
                         solved=enum.solved, seconds=enum.seconds)
        h5.create_dataset("forces", data=enum.forces, chunks=(min(1 << 16, enum.forces.shape[0]), enum.forces.shape[1]), compression="gzip",
                          compression_opts=1, shuffle=True)
        h5.create_dataset("converged", data=enum.converged, compression="gzip", compression_opts=1)
        h5.create_dataset("flagged", data=enum.flagged, compression="gzip", compression_opts=1)
        h5.create_dataset("multistable", data=enum.multistable, compression="gzip", compression_opts=1)
        if enum.extra:
            x = h5.create_group("columns")
            x.attrs["meaning"] = ("contact_max_P / contact_sum_P: particle P's largest / summed contact force / F_i; "
                                  "wall_W_P: its force on wall W / F_i; NaN where not converged or not allowed")
            for key, values in enum.extra.items():
                x.create_dataset(key, data=values, chunks=(min(1 << 16, values.size),), compression="gzip",
                                 compression_opts=1, shuffle=True)
        if enum.feasible is not None:
            h5.create_dataset("allowed", data=enum.feasible, compression="gzip", compression_opts=1)
        h5.attrs["mirror_pairs_once"] = bool(enum.symmetric)
        g = h5.create_group("optima")
        for c in certificates:
            o = g.create_group(c.name)
            for key in ("value", "genome", "mirror", "ties", "candidates", "md_max_difference", "how"):
                o.attrs[key] = "" if getattr(c, key) is None else getattr(c, key)
        if front is not None:
            fr = h5.create_group("front")
            fr.create_dataset("genomes", data=np.array([[int(ch) for ch in p["genome"]] for p in front], np.uint8))
            fr.create_dataset("flips", data=np.array([p["flips"] for p in front], np.int64))
            fr.create_dataset("value", data=np.array([p["value"] for p in front], float))
            fr.attrs["start"] = start or ""


def read_forces(path, rows, constraints=None):
    """Forces (and stored columns) of a previous enumeration of the same scene, to certify
    other objectives; ``constraints`` restrict it to the patterns they allow."""
    from granforce.enumerate import Enumeration
    from granforce.errors import UserError

    with open_result(path) as h5:
        if h5.attrs.get("kind") != "enumerate":
            raise UserError(f"{path}: not an enumerate file (kind {h5.attrs.get('kind')!r})")
        if list(h5.attrs["rows"]) != list(rows):
            raise UserError(f"{path}: enumerates rows {list(h5.attrs['rows'])}, the config has {list(rows)}")
        extra = {k: v[()] for k, v in h5["columns"].items()} if "columns" in h5 else {}
        stored = h5["allowed"][()] if "allowed" in h5 else None
    feasible = stored
    if constraints is not None and not constraints.empty:
        mask = np.zeros(1 << sum(rows), bool)
        for idx in constraints.feasible_indices():
            mask[idx] = True
        if stored is not None and np.any(mask & ~stored):
            raise UserError(f"{path}: was enumerated under constraints that exclude patterns this config allows")
        feasible = mask
    with open_result(path) as h5:
        return Enumeration(tuple(rows), h5["forces"][()], h5["converged"][()], h5["flagged"][()],
                           h5["multistable"][()], int(h5.attrs["solved"]), float(h5.attrs["seconds"]), extra,
                           feasible, bool(h5.attrs.get("mirror_pairs_once", True)))
