"""The flips fronts that ``topsis`` and ``switch`` read (of a run file, or of a switch file),
and the HDF5 layout of ``granforce switch --out`` (documented in docs/hdf5.md): the plan, the
TOPSIS ranking, and the fronts it was drawn from in the run-file layout, so that the file can
be given to ``topsis`` and ``switch --run`` again."""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from granforce.errors import UserError
from granforce.genome import flips as hamming, genome_to_str, parse_genome
from granforce.io.hdf5 import new_file, open_result, write_provenance, write_strings
from granforce.io.run_h5 import FRONT_GROUPS

FRESH_SEARCH = "none: a fresh search in this command (budget in population, generations)"
# the fronts of two objectives without a flips one
PARETO_GROUPS = {"archive": "pareto_archive", "final": "pareto_final"}


@dataclass(frozen=True, eq=False)
class RunFront:
    path: Path
    which: str
    genomes: list[str]
    flips: np.ndarray
    values: np.ndarray
    force_objective: str
    flips_objective: str
    start: str
    seed: int | None
    config_yaml: str


def attr_text(value) -> str:
    """An HDF5 string attribute as text (h5py gives bytes for some)."""
    return value.decode() if isinstance(value, bytes) else str(value)


def load_front(path: str | Path, which: str = "archive") -> RunFront:
    """Read a front (``front_archive`` or ``front_final``) of a bi-objective run file, checking it."""
    if which not in FRONT_GROUPS:
        raise UserError(f"--front {which!r}: choose one of {', '.join(FRONT_GROUPS)}")
    p = Path(path)
    name = FRONT_GROUPS[which]
    with open_result(p) as h5:
        if name not in h5:
            raise UserError(_no_front(p, h5, which))
        grp = h5[name]
        for key in ("genomes", "flips", "value"):
            if key not in grp:
                raise UserError(f"{p}: front '{name}' lacks the dataset '{key}'")
        for key in ("force_objective", "flips_objective", "start"):
            if key not in grp.attrs:
                raise UserError(f"{p}: front '{name}' lacks the attribute '{key}'")
        genomes = np.asarray(grp["genomes"][()])
        flips = np.asarray(grp["flips"][()])
        values = np.asarray(grp["value"][()], dtype=float)
        force_name = attr_text(grp.attrs["force_objective"])
        flips_name = attr_text(grp.attrs["flips_objective"])
        start_text = attr_text(grp.attrs["start"])
        seed = int(h5.attrs["seed"]) if "seed" in h5.attrs and int(h5.attrs["seed"]) >= 0 else None
        config_yaml = attr_text(h5.attrs.get("config_yaml", ""))
    if genomes.ndim != 2 or genomes.shape[0] == 0:
        raise UserError(f"{p}: front '{name}' is empty (genomes has shape {genomes.shape})")
    k, n = genomes.shape
    if flips.shape != (k,) or values.shape != (k,):
        raise UserError(f"{p}: front '{name}': genomes {genomes.shape}, flips {flips.shape} and value {values.shape} "
                        "do not match")
    if not np.all((genomes == 0) | (genomes == 1)):
        raise UserError(f"{p}: front '{name}': genomes must hold only 0 and 1")
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise UserError(f"{p}: front '{name}': value[{bad[0]}] is {values[bad[0]]}, not a finite number")
    start = parse_genome(start_text, n, what=f"{p}: front '{name}' attribute start")
    if not np.array_equal(hamming(genomes, start[None, :]), flips):
        raise UserError(f"{p}: front '{name}': flips do not match the genomes' distances from the start {start_text}")
    return RunFront(p, which, [genome_to_str(g) for g in genomes], flips.astype(np.int64), values, force_name,
                    flips_name, genome_to_str(start), seed, config_yaml)


def _no_front(path: Path, h5, which: str) -> str:
    """Why a file gives no ``which`` front: it has the other one, or it has none of either kind
    (a flips front, or the front of any two objectives)."""
    other = [k for k in FRONT_GROUPS if k != which and (FRONT_GROUPS[k] in h5 or PARETO_GROUPS[k] in h5)]
    if other:
        return f"{path}: holds no {which} front; it has the {other[0]} front (--front {other[0]})"
    return (f"{path}: holds no front '{FRONT_GROUPS[which]}' or '{PARETO_GROUPS[which]}' (write one with "
            "`granforce evolve` on a config with two objectives)")


NAMED_TARGET = "none: the target named by --to"
# the in-place path's table (granforce info --csv): one row a step of the first switch
IN_PLACE_TABLE = "in_place/step,in_place/fraction,in_place/time_s,in_place/forces,in_place/converged,in_place/residual"


def write_in_place(h5, m: dict) -> None:
    """The switch in place (``switch --in-place --json``'s ``in_place`` object) as the group
    ``in_place`` (docs/hdf5.md): one row a step of the first switch, its verdict, and the
    cycles' legs as JSON."""
    g = h5.create_group("in_place")
    for key in ("steps", "schedule", "same_state", "max_difference", "fresh_status"):
        g.attrs[key] = m[key]
    for key in ("modulus", "cycles", "drift", "friction", "load", "slid"):
        if key in m:
            g.attrs[key] = json.dumps(m[key])
    path = m["path"]
    g.create_dataset("step", data=np.array([p["step"] for p in path], np.int64))
    g.create_dataset("fraction", data=np.array([p["fraction"] for p in path], float))
    g.create_dataset("time_s", data=np.array([np.nan if p.get("time_s") is None else p["time_s"] for p in path]))
    if all(p.get("molten") is not None for p in path):
        g.create_dataset("molten", data=np.array([p["molten"] for p in path], float))
    g.create_dataset("forces", data=np.array([p["forces"] for p in path], float))
    g.create_dataset("converged", data=np.array([p["converged"] for p in path], bool))
    g.create_dataset("residual", data=np.array([p["residual"] for p in path], float))
    g.create_dataset("changed", data=np.array([p["changed"] for p in path], bool))
    g.create_dataset("forces_end", data=np.asarray(m["forces_end"], float))
    g.create_dataset("forces_fresh", data=np.asarray(m["forces_fresh"], float))
    for key in ("rearranged", "split", "failed", "md_steps"):
        if key in m:
            g.create_dataset(key, data=np.asarray(m[key], np.int64))


def write_in_place_only(path, payload: dict, config_text: str) -> None:
    """A friction scene's ``switch --in-place --out``: no plan or search (docs/switching.md),
    the start, the target and the switch in place."""
    with new_file(path) as h5:
        write_provenance(h5, "switch", config_text, None, source_run=NAMED_TARGET, main_table=IN_PLACE_TABLE)
        h5.attrs["from"], h5.attrs["to"] = payload["start"], payload["target"]
        write_in_place(h5, payload["in_place"])


def write_plan(h5, payload: dict) -> None:
    """The ``plan`` group of a switch file (docs/hdf5.md), from the plan as ``switch --json``
    prints it; a friction scene's plan adds its objectives before and after and its friction."""
    g = h5.create_group("plan")
    # with --to there is no ranking: no normalisation and no score ("" and NaN)
    for key in ("from", "to", "objective", "normalize"):
        g.attrs[key] = "" if payload.get(key) is None else payload[key]
    for key in ("score", "value_before", "value_after"):
        g.attrs[key] = np.nan if payload.get(key) is None else float(payload[key])
    # the heat model's answer (docs/thermal.md); NaN where no schedule makes the switch
    for key in ("energy_J", "duration_s", "molten_s", "solidified_s", "holding_W_before", "holding_W_after"):
        g.attrs[key] = np.nan if payload[key] is None else float(payload[key])
    g.attrs["thermal_feasible"] = bool(payload["thermal_feasible"])
    g.attrs["thermal_reason"] = payload["thermal_reason"]
    g.attrs["schedule"] = json.dumps(payload["schedule"])
    g.attrs["peak_stiff_C"] = json.dumps(payload["peak_stiff_C"])
    g.attrs["weights"] = np.asarray(payload.get("weights"), float)
    g.create_dataset("heat", data=np.asarray(payload["heat"], np.int64))
    g.create_dataset("cool", data=np.asarray(payload["cool"], np.int64))
    g.create_dataset("forces_before", data=np.asarray(payload["forces_before"]))
    g.create_dataset("forces_after", data=np.asarray(payload["forces_after"]))
    for key in ("objectives_before", "objectives_after", "friction"):
        if key in payload:
            g.attrs[key] = json.dumps(payload[key])


def write_friction_plan(path, payload: dict, config_text: str) -> None:
    """A friction scene's ``switch --out`` (the plan, not in place): its ``plan`` group, and the
    TOPSIS pick's origin where one picked the target."""
    with new_file(path) as h5:
        source = NAMED_TARGET if payload.get("weights") is None else (payload.get("run") or FRESH_SEARCH)
        write_provenance(h5, "switch", config_text, payload.get("seed"), source_run=source)
        write_plan(h5, payload)


def write_switch(path, payload: dict, ranking, fronts: dict, config_text: str, seed) -> None:
    """``payload``: the plan as ``switch --json`` prints it; ``ranking``: the
    :class:`granforce.search.topsis.FrontRanking`, None where --to named the target; ``fronts``:
    ``{"archive"|"final": front}``. With --in-place, its path too (``payload["in_place"]``)."""
    with new_file(path) as h5:
        budget = {k: int(payload[k]) for k in ("population", "generations") if payload.get(k) is not None}
        source = NAMED_TARGET if ranking is None else (payload["run"] or FRESH_SEARCH)
        table = {"main_table": IN_PLACE_TABLE} if ranking is None and "in_place" in payload else {}
        write_provenance(h5, "switch", config_text, seed, source_run=source, **budget, **table)
        write_plan(h5, payload)
        if "in_place" in payload:
            write_in_place(h5, payload["in_place"])
        if ranking is None:
            return
        r = h5.create_group("ranking")
        order = ranking.result.order
        write_strings(r, "genomes", [ranking.genomes[i] for i in order])
        r.create_dataset("flips", data=ranking.flips[order])
        r.create_dataset("value", data=ranking.values[order])
        r.create_dataset("score", data=ranking.result.scores[order])
        for which, front in fronts.items():
            f = h5.create_group(FRONT_GROUPS[which])
            f.create_dataset("genomes", data=np.stack([parse_genome(x) for x in front.genomes]))
            f.create_dataset("flips", data=np.asarray(front.flips, np.int64))
            f.create_dataset("value", data=np.asarray(front.values, float))
            f.attrs["force_objective"] = front.force_objective
            f.attrs["flips_objective"] = front.flips_objective
            f.attrs["start"] = front.start
