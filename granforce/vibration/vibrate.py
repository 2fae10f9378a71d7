"""One call for ``granforce vibrate``: the static state of a design, then its gains by the
chosen method at every frequency and output, and the clamped-drive mode frequencies."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.errors import UserError
from granforce.vibration.drives import Drives
from granforce.vibration.linear import clamped_modes, linear_gains
from granforce.vibration.md import DT_RATIO, md_band, md_gains
from granforce.vibration.scene import VibScene
from granforce.vibration.static import StaticState, static_state

METHODS = ("linear", "verlet", "md")


@dataclass(frozen=True, eq=False)
class Vibration:
    method: str
    omegas: np.ndarray        # (F,)
    outputs: np.ndarray       # (O,) 0-based
    gains: np.ndarray         # (F, O, 4): g00, g01, g10, g11
    modes: np.ndarray         # clamped-drive angular frequencies, ascending
    state: StaticState
    tenths: np.ndarray
    drives: Drives
    amplitude: float
    drag: float
    opened: np.ndarray | None = None  # md: most contacts open at once, (F, 4)


def gains_for(method: str, scene: VibScene, state: StaticState, tenths, drives: Drives, omegas, outputs,
              amplitude: float, drag: float, with_opened: bool = False):
    """(F, O, 4) gains of one design by ``method``: ``linear`` (the continuous equations),
    ``verlet`` (the linear steady state of the authors' integrator at dt = D/40) or ``md``."""
    if method == "linear":
        return linear_gains(scene, state, tenths, drives, omegas, outputs, drag)
    if method == "verlet":
        return linear_gains(scene, state, tenths, drives, omegas, outputs, drag, dt=scene.diameter / DT_RATIO)
    if method == "md":
        return md_gains(scene, state, tenths, drives, omegas, outputs, amplitude, drag, with_opened=with_opened)
    raise UserError(f"method {method!r}: expected one of {', '.join(METHODS)}")


def check_drive(scene: VibScene, omegas: np.ndarray, amplitude: float, method: str) -> None:
    bad = omegas[~(omegas > 0)]
    if bad.size:
        raise UserError(f"omega {bad[0]:g}: a frequency must be > 0")
    if not amplitude > 0:
        raise UserError(f"amplitude {amplitude:g}: must be > 0")
    if method == "md":
        lo, hi = md_band(scene)
        out = omegas[(omegas <= lo) | (omegas >= hi)]
        if out.size:
            raise UserError(f"omega {out[0]:g}: md's run resolves only {lo:.3g} < omega < {hi:.4g}")


def vibrate(scene: VibScene, tenths, drives: Drives, omegas, outputs, method: str = "linear",
            amplitude: float = 1e-3, drag: float = 1.0) -> Vibration:
    omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
    outputs = np.atleast_1d(np.asarray(outputs, dtype=np.int64))
    drives.check(scene.n, outputs)
    check_drive(scene, omegas, amplitude, method)
    tenths = np.asarray(tenths, dtype=np.int64)
    state = static_state(scene, tenths)
    opened = None
    if method == "md":
        gains, opened = gains_for(method, scene, state, tenths, drives, omegas, outputs, amplitude, drag, True)
    else:
        gains = gains_for(method, scene, state, tenths, drives, omegas, outputs, amplitude, drag)
    modes = clamped_modes(scene, state, tenths, drives) if state.converged else np.full(0, np.nan)
    return Vibration(method, omegas, outputs, gains, modes, state, tenths, drives, float(amplitude), float(drag), opened)
