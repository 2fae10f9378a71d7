"""The run file of ``granforce evolve`` and ``granforce random-search`` (layout in docs/afpo.md).

Unlike the one-shot outputs of :mod:`granforce.io.hdf5`, a run file is written while the run
goes: every generation is appended to resizable datasets and flushed, and only then is the
root attribute ``generations_complete`` raised, so that a reader (or ``--resume``) trusts
exactly the generations that were complete when the run stopped. Nothing touches the file
while a generation is being solved, so a process killed then leaves the file as it was at the
last flush.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from granforce.design.problems.plain import EXCLUDED_REASONS, NOT_CONVERGED, VALUED
from granforce.errors import UserError
from granforce.inputs import input_file
from granforce.io.hdf5 import refuse_in_use, unreadable, write_network, write_provenance

_MASK64 = (1 << 64) - 1


def pack_pcg64(state: dict) -> np.ndarray:
    """numpy's PCG64 state as six uint64 words (fixed size, so it is written like any row)."""
    if state.get("bit_generator") != "PCG64":
        raise ValueError(f"only PCG64 states are stored, got {state.get('bit_generator')}")
    s, inc = int(state["state"]["state"]), int(state["state"]["inc"])
    return np.array([s >> 64, s & _MASK64, inc >> 64, inc & _MASK64, int(state["has_uint32"]),
                     int(state["uinteger"])], dtype=np.uint64)


def unpack_pcg64(words) -> dict:
    w = [int(x) for x in words]
    return {"bit_generator": "PCG64", "state": {"state": (w[0] << 64) | w[1], "inc": (w[2] << 64) | w[3]},
            "has_uint32": w[4], "uinteger": w[5]}


def append_rows(ds, start: int, rows: np.ndarray) -> None:
    """Grow ``ds`` along axis 0 and write ``rows`` at ``start`` through the low-level API:
    the high-level one costs about ten times more per call, which adds up over a run."""
    rows = np.ascontiguousarray(rows, dtype=ds.dtype)
    count = rows.shape[0]
    tail = ds.shape[1:]
    ds.id.set_extent((start + count, *tail))
    fspace = ds.id.get_space()
    fspace.select_hyperslab((start, *([0] * len(tail))), (count, *tail))
    mspace = h5py.h5s.create_simple((count, *tail))
    ds.id.write(mspace, fspace, rows)

# per-generation datasets: name -> (trailing shape key, dtype)
_GEN_DATASETS = (
    "population/genomes", "population/objectives", "population/ages", "population/ids", "population/parents",
    "curves/best", "curves/best_so_far", "curves/mean", "curves/evaluations", "curves/cache_hits",
    "curves/not_converged", "curves/excluded", "curves/archive_size", "state/rng", "state/next_id",
)
_ARCHIVE_DATASETS = ("archive/genomes", "archive/objectives", "archive/converged", "archive/generation", "archive/id")
_FINAL_GROUPS = ("final", "best", "front_archive", "front_final", "pareto_archive", "pareto_final")
# the group of each front (docs/afpo.md); switch --out writes its fronts the same way
FRONT_GROUPS = {"archive": "front_archive", "final": "front_final"}


@dataclass
class GenerationRecord:
    generation: int
    genomes: np.ndarray      # (P, n)
    objectives: np.ndarray   # (P, k)
    ages: np.ndarray
    ids: np.ndarray
    parents: np.ndarray
    best: np.ndarray         # (k,)
    best_so_far: np.ndarray  # (k,)
    mean: np.ndarray         # (k,)
    evaluations: int         # cumulative solves
    cache_hits: int          # cumulative
    not_converged: int       # cumulative solves that did not converge
    excluded: int            # cumulative individuals excluded
    rng_state: dict          # numpy bit generator state after this generation
    next_id: int
    archive: tuple           # rows added to the archive this generation (genomes, objectives, converged, generation, id)
    archive_reasons: np.ndarray | None = None   # their codes of design.problems.plain.EXCLUDED_REASONS (0: a value)


@dataclass
class ResumeState:
    generations_complete: int
    generations: int
    population: int
    last: dict | None           # the last complete generation's arrays, or None
    archive: tuple              # the archive up to that generation
    curves: dict                # cumulative counters and curves at that generation
    archive_reasons: np.ndarray | None = None   # archive/reason up to that generation (None: an older file)


def _create(group, name, shape_tail, dtype, chunk_rows):
    return group.create_dataset(name, shape=(0, *shape_tail), maxshape=(None, *shape_tail), dtype=dtype,
                                chunks=(chunk_rows, *shape_tail) if shape_tail or chunk_rows else None)


def check_resumable(path, kind: str, config_text: str, seed: int, population: int | None = None,
                    generations: int | None = None) -> dict:
    """Check, read-only (so a refused file is left untouched), that ``path`` is a run file of
    this kind written by the same config text, seed and population; returns its attributes."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{path}: is a folder, not a run file")
    if not path.is_file():
        raise UserError(f"{path}: no such run file to --resume")
    try:
        with h5py.File(path, "r") as h5:
            a = dict(h5.attrs)
    except OSError as exc:
        raise UserError(unreadable(path, exc, "not a readable HDF5 run file")) from None
    if a.get("kind") != kind or "generations_complete" not in a:
        raise UserError(f"{path}: not a {kind} run file (kind {a.get('kind')!r})")
    if a["config_yaml"] != config_text:
        raise UserError(f"{path}: was written with a different config; --resume needs the same config file content")
    if int(a["seed"]) != int(seed):
        raise UserError(f"{path}: was written with seed {int(a['seed'])}, not {seed}")
    if population is not None and int(a["population"]) != int(population):
        raise UserError(f"{path}: has population {int(a['population'])}, not --population {population}")
    if generations is not None and int(a["generations_complete"]) > generations:
        raise UserError(f"{path}: already holds {int(a['generations_complete'])} generations, more than "
                        f"--generations {generations}")
    return a


class RunFile:
    """A run file open for writing."""

    def __init__(self, h5: h5py.File, path: Path):
        self.h5 = h5
        self.path = path

    # ---- opening -------------------------------------------------------------------------------

    @classmethod
    def create(cls, path, kind: str, config_text: str, seed: int, population: int, generations: int, n: int,
               objective_names, maximize, overwrite: bool = False, **extra) -> "RunFile":
        path = Path(path)
        if path.exists() and overwrite:
            refuse_in_use(path)
            path.unlink()
        try:
            # "w-" fails when the file exists, so two runs racing for one name cannot both win
            h5 = h5py.File(path, "w-")
        except (FileExistsError, OSError) as exc:
            if path.exists():
                raise UserError(f"{path}: output file exists; pass --overwrite to replace it") from None
            raise UserError(f"{path}: cannot create the run file ({exc})") from None
        k = len(objective_names)
        # the protocol that made the values (a search in place: "in_place_from C*"), beside the config
        protocol = json.loads(extra["solver"]).get("protocol") if isinstance(extra.get("solver"), str) else None
        if protocol is not None:
            extra = {**extra, "protocol": protocol}
        write_provenance(h5, kind, config_text, seed=seed, population=int(population), generations=int(generations),
                         n_particles=int(n), objective_names=json.dumps(list(objective_names)),
                         maximize=json.dumps([bool(m) for m in maximize]), generations_complete=0,
                         status="running", **extra)
        P = int(population)
        _create(h5, "population/genomes", (P, n), np.uint8, 1)
        _create(h5, "population/objectives", (P, k), np.float64, 1)
        for name in ("ages", "ids", "parents"):
            _create(h5, f"population/{name}", (P,), np.int64, 1)
        for name in ("best", "best_so_far", "mean"):
            _create(h5, f"curves/{name}", (k,), np.float64, 64)
        for name in ("evaluations", "cache_hits", "not_converged", "excluded", "archive_size"):
            _create(h5, f"curves/{name}", (), np.int64, 256)
        _create(h5, "state/rng", (6,), np.uint64, 64)
        h5["state/rng"].attrs["layout"] = "PCG64: state >> 64, state & (2^64-1), inc >> 64, inc & (2^64-1), has_uint32, uinteger"
        _create(h5, "state/next_id", (), np.int64, 256)
        _create(h5, "archive/genomes", (n,), np.uint8, 1024)
        _create(h5, "archive/objectives", (k,), np.float64, 1024)
        _create(h5, "archive/converged", (), bool, 1024)
        _create(h5, "archive/generation", (), np.int64, 1024)
        _create(h5, "archive/id", (), np.int64, 1024)
        # why a row has no value: a search excludes both reasons, and reports them apart
        _create(h5, "archive/reason", (), np.uint8, 1024)
        h5["archive/reason"].attrs["codes"] = json.dumps({"0": "a value", **{str(c): why for c, why in EXCLUDED_REASONS.items()}})
        h5["population/objectives"].attrs["names"] = json.dumps(list(objective_names))
        h5["archive/objectives"].attrs["names"] = json.dumps(list(objective_names))
        h5.flush()
        return cls(h5, path)

    @classmethod
    def open_resume(cls, path, kind: str, config_text: str, seed: int, population: int | None,
                    generations: int | None) -> "RunFile":
        """Open a run file to continue it, after checking it (see :func:`check_resumable`)."""
        path = Path(path)
        check_resumable(path, kind, config_text, seed, population, generations)
        try:
            h5 = h5py.File(path, "a")
        except OSError as exc:
            raise UserError(unreadable(path, exc, f"cannot open the run file for writing ({exc})")) from None
        return cls(h5, path)

    # ---- resuming ------------------------------------------------------------------------------

    def _trim_to_complete(self) -> int:
        """Cut every dataset back to the last complete generation (a generation in flight when
        the run stopped may have been half appended); returns that generation count."""
        h5 = self.h5
        g = int(h5.attrs["generations_complete"])
        asize = int(h5["curves/archive_size"][g - 1]) if g > 0 else 0
        for name in _GEN_DATASETS:
            if h5[name].shape[0] > g:
                h5[name].resize(g, axis=0)
        for name in _ARCHIVE_DATASETS + (("archive/reason",) if "archive/reason" in h5 else ()):
            if h5[name].shape[0] > asize:
                h5[name].resize(asize, axis=0)
        return g

    def resume_state(self) -> ResumeState:
        """Cut every dataset back to the last complete generation and read the state there."""
        h5 = self.h5
        g = self._trim_to_complete()
        for name in _FINAL_GROUPS:
            if name in h5:
                del h5[name]
        h5.attrs["status"] = "running"
        h5.flush()
        archive = tuple(h5[name][:] for name in _ARCHIVE_DATASETS)
        last = None
        curves = {}
        if g > 0:
            last = {name: h5[f"population/{name}"][g - 1] for name in ("genomes", "objectives", "ages", "ids", "parents")}
            last["rng_state"] = unpack_pcg64(h5["state/rng"][g - 1])
            last["next_id"] = int(h5["state/next_id"][g - 1])
            for name in ("evaluations", "cache_hits", "not_converged", "excluded"):
                curves[name] = int(h5[f"curves/{name}"][g - 1])
            curves["best_so_far"] = h5["curves/best_so_far"][g - 1]
            curves["best_curve"] = h5["curves/best"][:g]
        reasons = h5["archive/reason"][:] if "archive/reason" in h5 else None
        return ResumeState(g, int(h5.attrs["generations"]), int(h5.attrs["population"]), last, archive, curves, reasons)

    def set_generations(self, generations: int) -> None:
        self.h5.attrs["generations"] = int(generations)

    # ---- writing -------------------------------------------------------------------------------

    def _datasets(self) -> dict:
        if not hasattr(self, "_ds"):
            self._ds = {name: self.h5[name] for name in _GEN_DATASETS + _ARCHIVE_DATASETS}
            self._attrs = self.h5.attrs
            self._g = int(self._attrs["generations_complete"])
        return self._ds

    def append_generation(self, rec: GenerationRecord) -> None:
        ds = self._datasets()
        g = self._g
        if rec.generation != g:
            raise RuntimeError(f"run file holds {g} generations, cannot append generation {rec.generation}")
        archive_rows = rec.archive[0].shape[0]
        asize = ds["archive/genomes"].shape[0]
        values = {
            "population/genomes": rec.genomes, "population/objectives": rec.objectives,
            "population/ages": rec.ages, "population/ids": rec.ids, "population/parents": rec.parents,
            "curves/best": rec.best, "curves/best_so_far": rec.best_so_far, "curves/mean": rec.mean,
            "curves/evaluations": rec.evaluations, "curves/cache_hits": rec.cache_hits,
            "curves/not_converged": rec.not_converged, "curves/excluded": rec.excluded,
            "curves/archive_size": asize + archive_rows,
            "state/rng": pack_pcg64(rec.rng_state), "state/next_id": rec.next_id,
        }
        for name, value in values.items():
            append_rows(ds[name], g, np.asarray(value)[None, ...])
        if archive_rows:
            for name, rows in zip(_ARCHIVE_DATASETS, rec.archive):
                append_rows(ds[name], asize, np.asarray(rows))
            if "archive/reason" in self.h5:   # a file from before it was written has none
                codes = rec.archive_reasons
                if codes is None:
                    codes = np.where(np.asarray(rec.archive[2], bool), VALUED, NOT_CONVERGED)
                append_rows(self.h5["archive/reason"], asize, np.asarray(codes, np.uint8))
        self.h5.flush()
        # the commit point: a reader trusts generations below this count
        self._attrs["generations_complete"] = g + 1
        self._g = g + 1
        self.h5.flush()

    def write_final(self, front_genomes, front_objectives, front_ids, best: dict, fronts: dict | None) -> None:
        """End-of-run results: the final population's front with age ignored, the best
        individual with its contact network, and (bi-objective runs) the two flips fronts."""
        h5 = self.h5
        for name in _FINAL_GROUPS:
            if name in h5:
                del h5[name]
        f = h5.create_group("final")
        f.create_dataset("front_genomes", data=np.asarray(front_genomes, np.uint8))
        f.create_dataset("front_objectives", data=np.asarray(front_objectives, float))
        f.create_dataset("front_ids", data=np.asarray(front_ids, np.int64))
        b = h5.create_group("best")
        b.attrs["genome"] = best["genome"]
        b.attrs["id"] = int(best["id"])
        b.attrs["first_generation"] = int(best["first_generation"])
        b.create_dataset("objectives", data=np.asarray(best["objectives"], float))
        if "objectives_md" in best:   # a friction search on quasi-static ramps: md's values of its best
            b.create_dataset("objectives_md", data=np.asarray(best["objectives_md"], float))
        if "stiffness" in best:  # a vibration design (granforce.design.problems.gate)
            b.attrs["stiffness"] = json.dumps(list(best["stiffness"]))
            b.attrs["inputs"] = json.dumps(list(best["inputs"]))
            b.create_dataset("gains", data=np.asarray(best["gains"], float))
        if best.get("q") is not None:
            b.create_dataset("forces", data=np.asarray(best["forces"], float))
            b.create_dataset("q", data=np.asarray(best["q"], float))
            n = int(h5.attrs["n_particles"])
            q = np.asarray(best["q"])
            b.create_dataset("positions", data=np.stack([q[0:2 * n:2], q[1:2 * n:2]], axis=1))
            if q.size > 2 * n:   # a fixed box's state has no top wall coordinate
                b.attrs["top_wall_y"] = float(q[2 * n])
            if best.get("network") is not None:   # a composed scene's contacts are not the paper network's
                write_network(b.create_group("network"), best["network"])
        for name, fr in (fronts or {}).items():
            grp = h5.create_group(name)
            if "flips" not in fr:
                # a two-objective front without a flips objective (docs/afpo.md)
                grp.create_dataset("genomes", data=np.asarray(fr["genomes"], np.uint8).reshape(-1, int(h5.attrs["n_particles"])))
                grp.create_dataset("objectives", data=np.asarray(fr["objectives"], np.float64).reshape(-1, 2))
                grp.attrs["objective_names"] = json.dumps(fr["names"])
                grp.attrs["maximize"] = json.dumps(fr["maximize"])
                grp.attrs["reference"] = json.dumps(fr["reference"])
                grp.attrs["hypervolume"] = float(fr["hypervolume"])
                continue
            grp.create_dataset("genomes", data=np.asarray(fr["genomes"], np.uint8).reshape(-1, int(h5.attrs["n_particles"])))
            grp.create_dataset("flips", data=np.asarray(fr["flips"], np.int64))
            grp.create_dataset("value", data=np.asarray(fr["value"], np.float64))
            grp.attrs["force_objective"] = fr["force_objective"]
            grp.attrs["flips_objective"] = fr["flips_objective"]
            grp.attrs["start"] = fr["start"]
            grp.attrs["hypervolume"] = float(fr["hypervolume"])
        h5.flush()

    def close(self, status: str) -> None:
        try:
            if status != "complete":
                try:  # best effort: resume trims again, and the error in flight matters more
                    self._trim_to_complete()
                except (KeyError, ValueError, OSError):
                    pass
            self.h5.attrs["status"] = status
            self.h5.flush()
        finally:
            self.h5.close()


# ---- reading -------------------------------------------------------------------------------------

@dataclass
class RunData:
    path: Path
    kind: str
    seed: int
    config_text: str
    objective_names: list
    maximize: list
    generations_complete: int
    status: str
    best: np.ndarray
    best_so_far: np.ndarray
    mean: np.ndarray
    last_objectives: np.ndarray   # (P, k) of the last complete generation
    best_group: dict | None
    fronts: dict
    algorithm: str = "afpo"          # "gradient": a generation is one step of the gradient design
    evaluations: np.ndarray | None = None   # per generation, cumulative for a gradient run


def read_run(path) -> RunData:
    """Everything the figures need from a run file (only complete generations)."""
    from granforce.io.hdf5 import open_result

    path = Path(path)
    h5 = open_result(path)
    with h5:
        a = h5.attrs
        if a.get("kind") not in ("evolve", "random-search") or "generations_complete" not in a:
            raise UserError(f"{path}: not an evolve or random-search run file (kind {a.get('kind')!r})")
        g = int(a["generations_complete"])
        if g == 0:
            raise UserError(f"{path}: holds no complete generation yet")
        best_group = None
        if "best" in h5 and "network" in h5["best"]:
            b = h5["best"]
            net = b["network"]
            best_group = {
                "genome": str(b.attrs["genome"]), "objectives": b["objectives"][:], "forces": b["forces"][:],
                "q": b["q"][:], "network": {k: net[k][:] for k in ("i", "j", "force", "point", "normal")},
            }
        fronts = {}
        for name in ("front_archive", "front_final"):
            if name in h5:
                grp = h5[name]
                fronts[name] = {"genomes": grp["genomes"][:], "flips": grp["flips"][:], "value": grp["value"][:],
                                **{k: str(v) for k, v in grp.attrs.items() if isinstance(v, str)}}
        if "front_archive" in fronts:
            # every genome evaluated, as (flips, force) points, for the figure's background
            fa = fronts["front_archive"]
            names = json.loads(a["objective_names"])
            conv = h5["archive/converged"][:]
            start = np.frombuffer(fa["start"].encode(), np.uint8) - 48
            fa["all_flips"] = (h5["archive/genomes"][:][conv] != start).sum(axis=1)
            fa["all_value"] = h5["archive/objectives"][:, names.index(fa["force_objective"])][conv]
        return RunData(
            path=path, kind=str(a["kind"]), seed=int(a["seed"]), config_text=str(a["config_yaml"]),
            objective_names=json.loads(a["objective_names"]), maximize=json.loads(a["maximize"]),
            generations_complete=g, status=str(a.get("status", "")),
            best=h5["curves/best"][:g], best_so_far=h5["curves/best_so_far"][:g], mean=h5["curves/mean"][:g],
            last_objectives=h5["population/objectives"][g - 1], best_group=best_group, fronts=fronts,
            algorithm=str(a.get("algorithm", "afpo")),
            evaluations=h5["curves/evaluations"][:g] if "curves/evaluations" in h5 else None,
        )


def read_best_design(path, n: int):
    """The best vibration design of a run file: (stiffness tenths (n,), (in1, in2) 0-based).
    Written by gate searches as the ``best`` group's ``stiffness`` and ``inputs`` attributes
    (inputs numbered 1..N)."""
    from granforce.io.hdf5 import open_result
    from granforce.vibration.scene import stiffness_tenths

    path = Path(path)
    input_file(path, "run file")
    h5 = open_result(path)
    with h5:
        b = h5.get("best")
        if b is None or "stiffness" not in b.attrs or "inputs" not in b.attrs:
            raise UserError(f"{path}: holds no vibration design (its best has no stiffness and inputs)")
        stiffness = json.loads(b.attrs["stiffness"])
        inputs = json.loads(b.attrs["inputs"])
    tenths = stiffness_tenths(stiffness, n, what=f"{path}: best stiffness")
    if len(inputs) != 2 or not all(1 <= int(i) <= n for i in inputs):
        raise UserError(f"{path}: best inputs {inputs} are not two particles 1..{n}")
    return tenths, (int(inputs[0]) - 1, int(inputs[1]) - 1)
