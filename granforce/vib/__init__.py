"""Vibrating packings: the scene of the GECCO 2023 logic gates (Parsa et al.) and its physics.

A family of its own beside ``granforce.dem`` (the paper's Hertzian scene): equal disks on a
lattice, periodic in x between two fixed walls, harmonic contacts, unit masses. ``scene``
builds it, ``static`` finds and checks its static state, ``linear`` its linear response to
drives, ``md`` the authors' driven-MD protocol, ``gate`` the logic-gate objectives.
"""
from granforce.vib.scene import VibScene, vib_scene, parse_stiffness, stiffness_tenths
from granforce.vib.static import StaticState, static_state
from granforce.vib.linear import linear_gains, clamped_modes
from granforce.vib.md import md_gains
from granforce.vib.drives import Drives

__all__ = ["VibScene", "vib_scene", "parse_stiffness", "stiffness_tenths", "StaticState", "static_state",
           "linear_gains", "clamped_modes", "md_gains", "Drives"]
