"""The HDF5 layout of ``granforce enumerate`` (docs/performance.md)."""
from __future__ import annotations

import json

import numpy as np

from granforce.io.hdf5 import new_file, open_result, write_provenance

BIT_ORDER = "bit p (least significant first) of a pattern's index is genome character p, particle p+1; 1 = stiff"


def write_enumeration(path, enum, certificates, front, cfg, config_text: str, start: str | None) -> None:
    with new_file(path) as h5:
        write_provenance(h5, "enumerate", config_text, seed=None, bit_order=BIT_ORDER, rows=list(enum.rows),
                         solved=enum.solved, seconds=enum.seconds)
        # the floats stored plain: gzip made the 2^23 table 18% smaller (332 against 403 MB) but took
        # 9.2 s to write against 0.6 s, and every search that reads the table paid 0.6 s more
        h5.create_dataset("forces", data=enum.forces)
        h5.create_dataset("converged", data=enum.converged, compression="gzip", compression_opts=1)
        h5.create_dataset("flagged", data=enum.flagged, compression="gzip", compression_opts=1)
        h5.create_dataset("multistable", data=enum.multistable, compression="gzip", compression_opts=1)
        if enum.extra:
            x = h5.create_group("columns")
            x.attrs["meaning"] = ("contact_max_P / contact_sum_P: particle P's largest / summed contact force / F_i; "
                                  "wall_W_P: its force on wall W / F_i; NaN where not converged or not allowed")
            for key, values in enum.extra.items():
                x.create_dataset(key, data=values)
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
            if front and "flips" in front[0]:
                fr.create_dataset("flips", data=np.array([p["flips"] for p in front], np.int64))
                fr.create_dataset("value", data=np.array([p["value"] for p in front], float))
            names = list(front[0]["objectives"]) if front else []
            # every front, flips or not: its objectives in the config's order (docs/performance.md)
            fr.create_dataset("objectives", data=np.array([[p["objectives"][k] for k in names] for p in front],
                                                          float).reshape(len(front), len(names)))
            fr.attrs["objective_names"] = json.dumps(names)
            fr.attrs["start"] = start or ""


def read_forces(path, rows, constraints=None):
    """Forces (and stored columns) of a previous enumeration of the same scene, to certify
    other objectives; ``constraints`` restrict it to the patterns they allow."""
    from granforce.design.exhaustive import Enumeration
    from granforce.errors import UserError

    with open_result(path) as h5:
        if h5.attrs.get("kind") != "enumerate":
            raise UserError(f"{path}: not an enumerate file (kind {h5.attrs.get('kind')!r})")
        if list(h5.attrs["rows"]) != list(rows):
            raise UserError(f"{path}: enumerates rows {list(h5.attrs['rows'])}, the config has {list(rows)}")
        extra = {k: v[()] for k, v in h5["columns"].items()} if "columns" in h5 else {}
        stored = h5["allowed"][()] if "allowed" in h5 else None
    feasible = None
    if constraints is not None and not constraints.empty:
        feasible = np.zeros(1 << sum(rows), bool)
        for idx in constraints.feasible_indices():
            feasible[idx] = True
    if stored is not None and (feasible is None or np.any(feasible & ~stored)):
        raise UserError(f"{path}: was enumerated under constraints that exclude patterns this config allows")
    with open_result(path) as h5:
        return Enumeration(tuple(rows), h5["forces"][()], h5["converged"][()], h5["flagged"][()],
                           h5["multistable"][()], int(h5.attrs["solved"]), float(h5.attrs["seconds"]), extra,
                           feasible, bool(h5.attrs.get("mirror_pairs_once", True)))


def table_summary(path) -> dict:
    """The patterns an enumerate file holds, and the solves and solving time of the run that made it."""
    with open_result(path) as h5:
        patterns = int(h5["allowed"][()].sum()) if "allowed" in h5 else int(h5["converged"].shape[0])
        return {"patterns": patterns, "solved": int(h5.attrs["solved"]), "seconds": float(h5.attrs["seconds"])}


def read_table(path, cfg, constraints=None):
    """The table of an enumerate file, for a search that reads each genome's forces from it
    instead of solving (refused as :func:`check_table` refuses)."""
    check_table(path, cfg)
    return read_forces(path, cfg.scene.rows, constraints)


def check_table(path, cfg) -> None:
    """Refuse an enumerate file that was not enumerated on this config's scene with its solver
    settings, or one that lacks a column the config's objectives read: only then is every value
    read from it the one a solve would give. (Reads the file's attributes, not its table.)"""
    from dataclasses import replace
    from pathlib import Path

    from granforce.config import bound_specs, case_scenes, objective_specs, parse_config, solver_settings
    from granforce.errors import UserError

    from granforce.design.exhaustive import column_key

    if not Path(path).is_file():
        raise UserError(f"--forces {path}: {'is a folder, not a file' if Path(path).is_dir() else 'no such file'}")
    with open_result(path) as h5:
        kind = h5.attrs.get("kind")
        text = h5.attrs.get("config_yaml", "")
        stored_columns = set(h5["columns"]) if "columns" in h5 else set()
    if kind != "enumerate":
        raise UserError(f"--forces {path}: not an enumerate file (kind {kind!r})")
    if cfg.scene.is_vibration:
        raise UserError(f"--forces {path}: a table of soft/stiff patterns; this config is a vibration scene")
    for q in objective_specs(cfg) + [b[0] for b in bound_specs(cfg)]:
        missing = [column_key(q, p) for p in q.particles if q.needs_loads and column_key(q, p) not in stored_columns]
        if missing:
            raise UserError(f"--forces {path}: holds no column {missing[0]} for objective {q.name!r} (its table keeps "
                            "the bottom-wall forces and the columns its own config's objectives read)")
    try:
        stored = parse_config(text, f"{path} (its config)")
    except UserError as exc:
        raise UserError(f"--forces {path}: its stored config does not load ({exc})") from None
    if cfg.load_cases or len(case_scenes(cfg)) != 1:
        raise UserError(f"--forces {path}: a table holds one load case; the config has load_cases")
    if stored.load_cases or not case_scenes(stored)[0].same_as(case_scenes(cfg)[0]):
        raise UserError(f"--forces {path}: enumerated on another scene than the config's "
                        "(key 'scene': rows, k_ratio, load and point loads must be the same)")
    mine, theirs = replace(solver_settings(cfg), threads=None), replace(solver_settings(stored), threads=None)
    if mine != theirs:
        raise UserError(f"--forces {path}: enumerated with other solver settings than the config's "
                        f"(key 'solver': {theirs} there, {mine} here)")
