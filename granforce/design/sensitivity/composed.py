"""dO/dk_p of a pattern's force objective on a composed scene (any law, box or load; docs/scenes.md),
by the adjoint of its equilibrium (granforce.dem.composed.adjoint): the paper scene's
``granforce sensitivity`` on every frictionless scene.

A force objective is the geometric mean m of the floor forces F_p / unit of its particles, so
dm/dk = m / |P| sum_p (dF_p/dk) / F_p; where a particle has lost its floor contact m is 0 and
kinked, and no derivative is given.
"""
from __future__ import annotations

import numpy as np

from granforce.dem.composed.adjoint import contact_sensitivity
from granforce.dem.composed.batch import force_unit
from granforce.dem.composed.scene import ComposedScene
from granforce.dem.composed.static import ComposedState
from granforce.dem.geometry.boundary import BOTTOM
from granforce.dem.static.adjoint import Sensitivity


def composed_sensitivity(scene: ComposedScene, state: ComposedState, k: np.ndarray, spec) -> Sensitivity:
    """The derivative of objective ``spec`` (granforce.design.objectives.ObjectiveSpec) at a
    converged ``state`` of moduli ``k`` (units of k_soft), with the same fields as the paper
    scene's (granforce.dem.static.adjoint.Sensitivity)."""
    n = scene.n
    if spec.kind != "force" or spec.wall != "bottom":
        return Sensitivity(np.nan, np.full(n, np.nan), {}, f"{spec.name} is a {spec.kind} of the pattern, not of "
                           "its state: it has no derivative in the moduli", [])
    unit = force_unit(scene)
    floor = [contact_sensitivity(scene, state, k, p, -1 - BOTTOM) for p in spec.particles]
    forces = np.array([f for f, _, _ in floor]) / unit
    value = float(np.prod(np.clip(forces, 0.0, None)) ** (1.0 / forces.size))
    if not np.all(forces > 0.0):
        lost = [p + 1 for p, f in zip(spec.particles, forces) if not f > 0.0]
        return Sensitivity(value, np.full(n, np.nan), {}, f"particle {', '.join(map(str, lost))} carries no floor "
                           "force, so the geometric mean is 0 and kinked there", [])
    dk = value / forces.size * sum(dF / unit / f for (_, dF, _), f in zip(floor, forces))
    reasons = {}
    for p in np.flatnonzero(state.rattlers & scene.active):
        dk[p] = np.nan
        reasons[int(p)] = "a rattler: it carries no force, so its modulus enters nothing"
    for p in np.flatnonzero(~scene.active):
        dk[p] = np.nan
        reasons[int(p)] = "a vacancy"
    return Sensitivity(value, dk, reasons, "", [])


def composed_linear_model(spec, scene: ComposedScene, k: np.ndarray, q: np.ndarray, options: dict):
    """granforce.design.gradient's first-order model of a force objective at a composed scene's
    converged state q (moduli k), or None where it has no derivative (a particle off the floor, a
    rattler's modulus aside). The state is rebuilt from q by the composed solver's Newton, which
    stops at once at an equilibrium, so the adjoint is that of q itself."""
    from granforce.dem.composed.static import static_state
    from granforce.design.gradient import LinearModel

    state = static_state(scene, k, start=q, **options)
    if not state.converged:
        return None
    s = composed_sensitivity(scene, state, k, spec)
    if s.reason:
        return None
    return LinearModel(np.array([s.value]), np.nan_to_num(s.dk)[None, :])
