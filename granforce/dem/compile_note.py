"""The note a command prints when it has to compile the solver (about a minute) instead of
loading it from the kernel cache, so that a first run does not look hung."""
from __future__ import annotations

import sys

_said = False


def solver_needs_compiling() -> bool:
    """True when this process has not loaded the solver yet and the kernel cache holds no
    build of it for this machine. (Numba's cache index, read as numba reads it: an entry from
    older kernel sources or another CPU does not count.)"""
    try:
        from granforce.dem.batch import _solve_chunk

        if _solve_chunk.signatures:
            return False
        index = _solve_chunk._cache._cache_file._load_index()
        magic = _solve_chunk.targetctx.codegen().magic_tuple()
        return not any(key[1] == magic for key in index)
    except Exception:  # noqa: BLE001 - numba's internals moved: better no note than a wrong one
        return False


def note_if_compiling() -> None:
    """Say once per process, on stderr, that the solver is being compiled."""
    global _said
    if _said:
        return
    _said = True
    if solver_needs_compiling():
        import os

        sys.stderr.write("granforce: compiling the solver once, about a minute "
                         f"(kept in {os.environ.get('NUMBA_CACHE_DIR', 'the kernel cache')})\n")
        sys.stderr.flush()
