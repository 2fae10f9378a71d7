"""HDF5 output: provenance attributes, the schema version, and atomic file creation.

Every output file carries at its root: ``schema_version``, ``kind`` (which command wrote it),
``granforce_version``, ``config_yaml`` (the full config text), ``seed``, ``created`` (UTC ISO
time), ``command`` (argv) and ``package_versions`` (JSON). See docs/hdf5.md.
"""
from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import sys
from importlib import metadata
from pathlib import Path

import h5py
import numpy as np

from granforce import __version__

SCHEMA_VERSION = 1
# the table `granforce info --csv` exports from files whose writer names none (attribute
# main_table): every genome a search evaluated, and a switch plan's TOPSIS ranking
MAIN_TABLES = {
    "evolve": "archive/genomes,archive/objectives,archive/converged,archive/generation,archive/id",
    "random-search": "archive/genomes,archive/objectives,archive/converged,archive/generation,archive/id",
    "switch": "ranking/genomes,ranking/flips,ranking/value,ranking/score",
}
_PACKAGES = ("numpy", "scipy", "numba", "h5py", "pydantic", "pyyaml", "typer", "rich", "matplotlib", "imageio")


def package_versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0]}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return out


def write_provenance(h5: h5py.File, kind: str, config_yaml: str = "", seed: int | None = None, **extra) -> None:
    a = h5.attrs
    a["schema_version"] = SCHEMA_VERSION
    a["kind"] = kind
    a["granforce_version"] = __version__
    a["config_yaml"] = config_yaml
    a["seed"] = -1 if seed is None else int(seed)
    a["created"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    a["command"] = " ".join(sys.argv)
    a["package_versions"] = json.dumps(package_versions())
    for key, value in extra.items():
        a[key] = value


@contextlib.contextmanager
def new_file(path: str | Path):
    """Write to ``PATH.partial`` and rename on success, so a failed run leaves no output file."""
    path = Path(path)
    tmp = path.with_name(path.name + ".partial")
    h5 = h5py.File(tmp, "w")
    try:
        yield h5
    except BaseException:
        h5.close()
        tmp.unlink(missing_ok=True)
        raise
    h5.close()
    os.replace(tmp, path)


def write_strings(group, name: str, values) -> None:
    group.create_dataset(name, data=np.array([str(v) for v in values], dtype=h5py.string_dtype()))


def write_network(group, network) -> None:
    """A contact network as flat arrays (see granforce.dem.contacts.ContactNetwork)."""
    group.create_dataset("i", data=network.i)
    group.create_dataset("j", data=network.j)
    group.create_dataset("force", data=network.force)
    group.create_dataset("point", data=network.point)
    group.create_dataset("normal", data=network.normal)
    group.attrs["wall_codes"] = json.dumps({str(k): v for k, v in network.WALL_NAMES.items()})


def open_result(path: str | Path) -> h5py.File:
    from granforce.errors import UserError

    p = Path(path)
    if not p.is_file():
        raise UserError(f"{p}: no such file")
    try:
        return h5py.File(p, "r")
    except OSError:
        raise UserError(f"{p}: not an HDF5 file") from None
