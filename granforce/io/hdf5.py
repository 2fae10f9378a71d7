"""HDF5 output: provenance attributes, the schema version, and atomic file creation.

Every output file carries at its root: ``schema_version``, ``kind`` (which command wrote it),
``granforce_version``, ``config_yaml`` (the full config text), ``seed``, ``created`` (UTC ISO
time), ``command`` (the command line, shell-quoted) and ``package_versions`` (JSON). See docs/hdf5.md.
"""
from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import re
import shlex
import sys
from importlib import metadata
from pathlib import Path

import h5py
import numpy as np

from granforce import __version__

SCHEMA_VERSION = 1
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
    a["command"] = command_line()
    a["package_versions"] = json.dumps(package_versions())
    for key, value in extra.items():
        a[key] = value


def command_line() -> str:
    """The running command as one shell-quoted line, so that it can be pasted back."""
    from granforce.io import invocation

    args = sys.argv[1:] if invocation.ARGS is None else invocation.ARGS
    return shlex.join(["granforce", *map(str, args)])


def unreadable(path, exc: OSError, otherwise: str) -> str:
    """What an HDF5 open error means for the user, in the same words for every command. h5py
    reports a held lock as 'unable to lock file' and a cut-off file as 'truncated file' (whose
    'superblock' also holds 'lock')."""
    text = str(exc).lower()
    if "truncated file" in text:
        return f"{path}: the file is damaged or truncated"
    if "unable to lock" in text or re.search(r"\block\b", text):
        return f"{path}: the file is in use by another run"
    return f"{path}: {otherwise}"


def in_use(path: str | Path) -> bool:
    """Whether another process holds ``path`` open as HDF5 (a running evolve writes its run file
    in place, so replacing it would leave that run writing to a file nobody can see)."""
    p = Path(path)
    if not p.is_file():
        return False
    try:
        h5py.File(p, "r").close()
    except OSError as exc:
        return unreadable(p, exc, "").endswith("in use by another run")
    return False


def refuse_in_use(path: str | Path) -> None:
    from granforce.errors import UserError

    if in_use(path):
        raise UserError(f"{path}: the file is in use by another run; --overwrite cannot replace it")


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
    """A contact network as flat arrays (see granforce.dem.geometry.contacts.ContactNetwork)."""
    group.create_dataset("i", data=network.i)
    group.create_dataset("j", data=network.j)
    group.create_dataset("force", data=network.force)
    group.create_dataset("point", data=network.point)
    group.create_dataset("normal", data=network.normal)
    group.attrs["wall_codes"] = json.dumps({str(k): v for k, v in network.WALL_NAMES.items()})


def open_result(path: str | Path) -> h5py.File:
    from granforce.errors import UserError

    from granforce.inputs import input_file

    p = input_file(path)
    try:
        return h5py.File(p, "r")
    except OSError as exc:
        raise UserError(unreadable(p, exc, "not an HDF5 file")) from None
