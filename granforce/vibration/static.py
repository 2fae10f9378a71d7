"""The static state a response is taken about: the core's solver of the vibration scene
(:mod:`granforce.dem.periodic.static`), with the one-line note that the vibration kernels, the
static solver's and the linear response's, are being compiled on a cold cache."""
from __future__ import annotations

import numpy as np

from granforce.dem.periodic.static import HANDOVER, MAX_FIRE, MAX_NEWTON, TOL, StaticState
from granforce.dem.periodic.static import static_kernel
from granforce.dem.periodic.static import static_state as _core_static_state

__all__ = ["StaticState", "static_state", "TOL", "HANDOVER", "MAX_FIRE", "MAX_NEWTON"]


def static_state(scene, tenths: np.ndarray, *, handover: float = HANDOVER, tol: float = TOL,
                 max_fire: int = MAX_FIRE, max_newton: int = MAX_NEWTON) -> StaticState:
    """The static state of one design (stiffnesses as integer tenths), relaxed from the lattice."""
    from granforce.dem.compile_note import note_kernels
    from granforce.vibration.linear import response_kernel

    note_kernels("the vibration kernels", "about 30 s", (static_kernel, response_kernel))
    return _core_static_state(scene, tenths, handover=handover, tol=tol, max_fire=max_fire, max_newton=max_newton)
