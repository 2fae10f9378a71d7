"""The work of an unfinished ``granforce enumerate --out FILE``: ``FILE.progress/``, a folder
with one file per solved chunk, so that a killed run loses at most the chunk in flight and
``--resume`` continues it (docs/hdf5.md).

A chunk file is written under a temporary name and renamed, so a kill leaves either the whole
chunk or none of it; an HDF5 file appended in place can be left unreadable by a kill during
its metadata write. ``meta.json`` holds the config text: a resume under another config is
refused. The folder goes once the enumerate file is written.
"""
from __future__ import annotations

import io
import json
import os
import shutil
from pathlib import Path

import numpy as np

from granforce import __version__
from granforce.errors import UserError

KIND = "enumerate-progress"


def progress_path(out: str | Path) -> Path:
    out = Path(out)
    return out.with_name(out.name + ".progress")


class EnumerationProgress:
    """The chunks solved so far, by load case, in each case's solving order."""

    def __init__(self, folder: Path):
        self.folder = folder

    @classmethod
    def start(cls, out: str | Path, config_text: str, chunk: int) -> "EnumerationProgress":
        folder = progress_path(out)
        folder.mkdir()
        meta = {"kind": KIND, "granforce_version": __version__, "chunk": int(chunk), "config_yaml": config_text}
        _write_atomic(folder / "meta.json", json.dumps(meta, indent=1).encode())
        return cls(folder)

    @classmethod
    def reopen(cls, out: str | Path, config_text: str, config_name: str) -> "EnumerationProgress":
        """The progress of an interrupted enumeration of ``out``, refused unless it was started
        from the same config text."""
        folder = progress_path(out)
        try:
            meta = json.loads((folder / "meta.json").read_text())
        except FileNotFoundError:
            raise UserError(f"{out}: no interrupted enumeration to resume ({folder} does not exist)") from None
        except (OSError, ValueError):
            raise UserError(f"{folder}/meta.json: damaged; pass --overwrite to start over") from None
        if meta.get("kind") != KIND:
            raise UserError(f"{folder}: not the progress of an enumeration")
        if meta.get("config_yaml") != config_text:
            raise UserError(f"{folder}: was started from another config than {config_name}; "
                            "pass --overwrite to start over")
        return cls(folder)

    @classmethod
    def prepare(cls, out, config_text: str, config_name: str, resume: bool,
                overwrite: bool) -> "EnumerationProgress | None":
        """The progress a run of ``out`` continues (``resume``), else None after making room: an
        interrupted run's progress is refused unless ``overwrite`` throws it away."""
        if out is not None and not resume and progress_path(out).exists():
            if not overwrite:
                raise UserError(f"{progress_path(out)}: holds an interrupted enumeration of {out}; pass --resume to "
                                "continue it, or --overwrite to start over")
            discard(progress_path(out))
        return cls.reopen(out, config_text, config_name) if resume else None

    @property
    def chunk(self) -> int:
        return int(json.loads((self.folder / "meta.json").read_text())["chunk"])

    def keep(self, case: int, start: int, rows) -> None:
        """Store one solved chunk of load case ``case``, starting at row ``start`` of its order."""
        arrays = {"forces": rows.forces, "converged": rows.converged, "doubt": rows.doubt,
                  "multistable": rows.multistable, "seconds": np.float64(rows.seconds)}
        arrays.update({f"column:{key}": values for key, values in rows.columns.items()})
        self.keep_arrays(case, start, arrays)

    def keep_arrays(self, case: int, start: int, arrays: dict) -> None:
        """Store one chunk of any enumeration's rows (each array one entry a row, ``converged``
        among them, and a scalar ``seconds``), from row ``start`` of case ``case``'s order."""
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        _write_atomic(self.folder / f"case{case}_{start:012d}.npz", buf.getvalue())

    def solved(self, case: int):
        """The rows solved for load case ``case``: the chunks that follow on from row 0, one after
        another (a chunk past a gap, which a kill cannot leave, is not read); None if none."""
        from granforce.design.exhaustive import SolvedRows

        rows = self.solved_arrays(case)
        if rows is None:
            return None
        columns = [k for k in rows if k.startswith("column:")]
        return SolvedRows(rows["forces"], rows["converged"], rows["doubt"], rows["multistable"],
                          {k.removeprefix("column:"): rows[k] for k in columns}, rows["seconds"])

    def solved_arrays(self, case: int) -> dict | None:
        """keep_arrays' chunks of case ``case`` that follow on from row 0, joined ({name: array},
        ``seconds`` summed); None if none."""
        parts = []
        count = 0
        for path in sorted(self.folder.glob(f"case{case}_*.npz")):
            if int(path.stem.split("_")[1]) != count:
                break
            try:
                with np.load(path) as z:
                    part = {key: z[key] for key in z.files}
            except (OSError, ValueError):
                raise UserError(f"{path}: damaged; pass --overwrite to start over") from None
            parts.append(part)
            count += part["converged"].size
        if not parts:
            return None
        joined = {k: np.concatenate([p[k] for p in parts]) for k in parts[0] if k != "seconds"}
        joined["seconds"] = float(sum(float(p["seconds"]) for p in parts))
        return joined

    def remove(self) -> None:
        discard(self.folder)


def discard(folder: Path) -> None:
    """Throw away the progress in ``folder`` (a finished run, or a start over with --overwrite)."""
    shutil.rmtree(folder, ignore_errors=True)


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)
