"""Soft/stiff patterns of a composed scene solved as a batch, in the shape of the paper solver's
``SolveResult``, so that every search and report built on that (granforce.design.evaluate, AFPO,
the random search, the enumeration) runs on any frictionless scene (docs/scenes.md).

The floor forces are over F_i where the scene has a load and in the law's units in a fixed box
(k_soft D, or k_soft D^2 under Hertz), as ``simulate`` reports them. A design is a value only
where its state is a converged minimum: a saddle, a cap or a blow-up keeps its status and its
residual, and ``usable`` is false there.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.dem.composed.scene import ComposedScene
from granforce.dem.composed.static import MAX_FIRE, MAX_NEWTON, TOL, static_state
from granforce.dem.geometry.boundary import BOTTOM

# FIRE run to the final tolerance instead of the hand-over takes this many times its usual cap
FIRE_TO_TOL = 10


@dataclass(frozen=True)
class ComposedSettings:
    """The composed solver's keys (granforce.dem.composed.static.static_state); ``tol`` is
    relative to the scene's force scale (F_i, or max k D in a box)."""

    tol: float = TOL
    max_fire: int = MAX_FIRE
    max_newton: int = MAX_NEWTON
    threads: int | None = None   # taken for the paper solver's signature; a composed batch is serial
    # "md": the second opinion a certificate asks for (granforce.design.exhaustive), the dynamics
    # alone deciding the state: FIRE all the way to ``tol``, Newton only polishing where it stalls
    method: str = "newton"
    probe: bool = False          # the paper solver's md probe; the composed solver has none

    def __post_init__(self):
        if self.method not in ("newton", "md"):
            raise ValueError(f"the composed solver runs method newton or md, not {self.method!r}")

    def options(self) -> dict:
        if self.method == "md":
            return {"tol": self.tol, "handover": self.tol, "max_fire": FIRE_TO_TOL * self.max_fire,
                    "max_newton": self.max_newton}
        return {"tol": self.tol, "max_fire": self.max_fire, "max_newton": self.max_newton}


def force_unit(scene: ComposedScene) -> float:
    """What floor forces are divided by: F_i under a load, 1 (the law's units) in a box, whether
    or not a load case presses on its disks (a box's walls carry force with no press at all)."""
    return 1.0 if scene.f_in is None or not scene.free_top else float(scene.f_in)


def law_force_unit(scene: ComposedScene) -> str:
    """The law's own force unit: k_soft D^2 under Hertz, k_soft D under the linear and harmonic laws."""
    return "k_soft D^2" if scene.laws.normal == "hertz" else "k_soft D"


def force_unit_name(scene: ComposedScene) -> str:
    """What force_unit divides the floor forces into: F_i under a load, else the law's unit."""
    return "F_i" if scene.free_top and scene.f_in is not None else law_force_unit(scene)


def solve_patterns(scene: ComposedScene, genomes: np.ndarray, settings: ComposedSettings | None = None):
    """Every row of ``genomes`` ((g, n) 0/1) solved from the scene's start: a
    granforce.dem.solve.SolveResult whose ``q`` rows are the composed states' (granforce.dem.composed.static)."""
    from granforce.dem.solve import SolveResult

    settings = settings or ComposedSettings()
    g = np.ascontiguousarray(genomes, dtype=np.uint8)
    rows = g.shape[0]
    unit = force_unit(scene)
    q = np.zeros((rows, scene.n_dof))
    forces = np.zeros((rows, scene.bottom.size))
    status = np.zeros(rows, dtype=np.int64)
    residual = np.zeros(rows)
    iterations = np.zeros(rows, dtype=np.int64)
    overlap = np.zeros(rows)
    for r in range(rows):
        state = static_state(scene, scene.stiffness(g[r]), **settings.options())
        q[r] = state.q
        forces[r] = state.wall_forces(BOTTOM)[scene.bottom] / unit
        status[r] = state.status
        residual[r] = state.residual / state.force_scale
        iterations[r] = state.fire_steps + state.newton_steps
        overlap[r] = state.overlap_max
    none = np.zeros(rows, dtype=bool)
    return SolveResult(genomes=g, q=q, forces=forces, alt_forces=np.full_like(forces, np.nan), status=status,
                       residual=residual, iterations=iterations, stable=status == 0, multistable=none,
                       doubt=none.copy(), decided_by_md=none.copy(), rearranged=none.copy(), load=float(scene.load),
                       f_in=unit, overlap_max=overlap)
