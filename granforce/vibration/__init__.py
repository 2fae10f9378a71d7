"""Vibrating packings: the response analysis of the GECCO 2023 logic gates (Parsa et al.).

The scene (equal disks on a lattice, periodic in x between two fixed walls, harmonic contacts,
unit masses) is one of the core's (docs/solver.md, "One core"): ``scene`` builds it, and its
kernels and static solver are :mod:`granforce.dem.periodic.kernels` and
:mod:`granforce.dem.periodic.static`. This package keeps what is particular to a response:
``linear`` the linear response to drives and the modes, ``md`` the authors' driven-MD protocol,
``gate`` the logic-gate objectives, ``design``/``search``/``evaluate`` a gate search.
"""
from granforce.vibration.scene import VibScene, vib_scene, parse_stiffness, stiffness_tenths
from granforce.vibration.static import StaticState, static_state
from granforce.vibration.linear import linear_gains, clamped_modes
from granforce.vibration.md import md_gains
from granforce.vibration.drives import Drives

__all__ = ["VibScene", "vib_scene", "parse_stiffness", "stiffness_tenths", "StaticState", "static_state",
           "linear_gains", "clamped_modes", "md_gains", "Drives"]
