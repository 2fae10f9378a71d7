"""The note a command prints when it has to compile the solver (about a minute) or the
vibration kernels (about 30 s, the driven MD about 10 s more) instead of loading them from the
kernel cache, so that a first run does not look hung."""
from __future__ import annotations

import sys

_said = False


def solver_needs_compiling() -> bool:
    """True when this process has not loaded the solver yet and the kernel cache holds no
    build of it for this machine. (Numba's cache index, read as numba reads it: an entry from
    older kernel sources or another CPU does not count.)"""
    from granforce.dem.relax.batch import solve_chunk

    return needs_compiling(solve_chunk)


def needs_compiling(kernel) -> bool:
    """True when this process has not loaded ``kernel`` (a numba dispatcher) and the kernel
    cache holds no build of it for this machine."""
    try:
        if kernel.signatures:
            return False
        index = kernel._cache._cache_file._load_index()
        magic = kernel.targetctx.codegen().magic_tuple()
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
        _say("the solver", "about a minute")


_said_kernels: set = set()


def note_kernels(what: str, how_long: str, kernels) -> None:
    """Say once per process, on stderr, that ``what`` (these numba dispatchers) is being compiled."""
    if what in _said_kernels:
        return
    _said_kernels.add(what)
    if any(needs_compiling(k) for k in kernels):
        _say(what, how_long)


def _say(what: str, how_long: str) -> None:
    import os

    sys.stderr.write(f"granforce: compiling {what} once, {how_long} "
                     f"(kept in {os.environ.get('NUMBA_CACHE_DIR', 'the kernel cache')})\n")
    sys.stderr.flush()
