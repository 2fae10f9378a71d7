"""Stiffnesses of a vibration scene as a user gives them, read into integer tenths; the scene
itself is the core's (:mod:`granforce.dem.periodic.scene`, re-exported here)."""
from __future__ import annotations

import numpy as np

from granforce.dem.periodic.scene import PAIR_RULES, VibScene, ring_order, vib_scene
from granforce.errors import UserError

__all__ = ["VibScene", "vib_scene", "ring_order", "PAIR_RULES", "K_MIN_TENTHS", "K_MAX_TENTHS",
           "stiffness_tenths", "parse_stiffness"]

K_MIN_TENTHS = 10
K_MAX_TENTHS = 100


def stiffness_tenths(values, n: int, what: str = "--stiffness") -> np.ndarray:
    """Stiffnesses in [1, 10] in steps of 0.1, as integer tenths; bad input is a UserError."""
    vals = np.asarray(values, dtype=float).ravel()
    if vals.size != n:
        raise UserError(f"{what}: expected {n} stiffnesses (one per particle), got {vals.size}")
    if not np.all(np.isfinite(vals)):
        raise UserError(f"{what}: stiffnesses must be finite numbers")
    tenths = np.rint(vals * 10.0)
    off_grid = np.abs(vals * 10.0 - tenths) > 1e-6
    if off_grid.any():
        bad = vals[np.argmax(off_grid)]
        raise UserError(f"{what}: stiffness {bad:g} is not a multiple of 0.1")
    out = (tenths < K_MIN_TENTHS) | (tenths > K_MAX_TENTHS)
    if out.any():
        i = int(np.argmax(out))
        raise UserError(f"{what}: stiffness {vals[i]:g} of particle {i + 1} is outside [1, 10]")
    return tenths.astype(np.int64)


def parse_stiffness(text: str, n: int, what: str = "--stiffness") -> np.ndarray:
    """'k1 k2 ... kN' (spaces or commas) -> integer tenths."""
    parts = text.replace(",", " ").split()
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise UserError(f"{what} {text!r}: expected {n} numbers") from None
    if not np.isfinite(vals).all():   # float() takes "nan" and "inf"
        raise UserError(f"{what} {text!r}: expected {n} finite numbers")
    return stiffness_tenths(vals, n, what)
