"""granforce: design reconfigurable granular metamaterials.

The package is a library first; the ``granforce`` command is a thin layer on it.

    >>> import granforce
    >>> scene = granforce.paper_scene()
    >>> result = granforce.solve(scene, "00100011001010100110001")
    >>> round(float(result.forces[0, 2]), 4)   # F_o,3 / F_i of C*
    0.4753
"""
from __future__ import annotations

import os
from pathlib import Path

# Numba compiles each kernel once and caches it on disk; an installed package may live in a
# read-only site-packages, so the cache goes to a user directory unless the caller chose one.
# Numba keys a cached kernel on its own file only, so a kernel that calls an edited kernel in
# another file would come back stale: one subdirectory per version of the kernel sources.
# Every module under dem/ (its laws are inlined into its kernels) counts as their source.
_PACKAGE = Path(__file__).parent
_KERNEL_SOURCES = (sorted((_PACKAGE / "dem").rglob("*.py"))
                   + [_PACKAGE / "experiments" / "photo" / "model.py"]
                   + sorted((_PACKAGE / "vibration").glob("*.py"))
                   + sorted((_PACKAGE / "thermal").glob("*.py")))


def _kernel_cache_dir() -> str:
    import hashlib
    import re

    base = Path(os.environ.get("NUMBA_CACHE_DIR") or
                Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "granforce" / "numba")
    digest = hashlib.sha1()
    for path in _KERNEL_SOURCES:
        text = path.read_bytes()
        # plain Python modules beside the kernels do not invalidate them; an inlined law
        # (@inlined_kernel) does, as it is compiled into its callers
        if b"njit" in text or re.search(rb"^@\w*kernel\b", text, re.M):
            digest.update(str(path.relative_to(_PACKAGE)).encode() + text)
    key = "kernels-" + digest.hexdigest()[:12]
    return str(base if base.name == key else base / key)


os.environ["NUMBA_CACHE_DIR"] = _kernel_cache_dir()

__version__ = "0.1.0"

from granforce.errors import UserError  # noqa: E402
from granforce.genome import parse_genome, mirror_genome, genome_to_str  # noqa: E402
from granforce.dem.scene import Scene, lattice_scene, paper_scene  # noqa: E402
from granforce.dem.solve import SolverSettings, SolveResult, solve  # noqa: E402

__all__ = [
    "__version__",
    "UserError",
    "parse_genome",
    "mirror_genome",
    "genome_to_str",
    "Scene",
    "lattice_scene",
    "paper_scene",
    "SolverSettings",
    "SolveResult",
    "solve",
]
