"""Ctrl-C inside one long generation. A run asks to stop after the generation in flight
(granforce.pipeline.seeds.stop_between_generations), but a generation of a large population can
last minutes; its long loops call :func:`checkpoint` between chunks, and a stop asked more
than :data:`GRACE` seconds ago ends the generation there (it is lost; the run file keeps the
generations before it, so --resume redoes it bitwise)."""
from __future__ import annotations

import contextlib
import time
from typing import Callable, Optional

# a generation that ends this soon after Ctrl-C is finished, as a small one always is
GRACE = 0.5

_check: Optional[Callable[[], None]] = None


def checkpoint() -> None:
    """Raise KeyboardInterrupt where a stop has waited longer than GRACE; nothing otherwise."""
    if _check is not None:
        _check()


@contextlib.contextmanager
def listening(asked_at: Callable[[], Optional[float]]):
    """While inside, :func:`checkpoint` reads ``asked_at()``: the time.monotonic() of the stop
    request, or None."""
    global _check

    def check():
        t = asked_at()
        if t is not None and time.monotonic() - t > GRACE:
            raise KeyboardInterrupt

    previous, _check = _check, check
    try:
        yield
    finally:
        _check = previous
