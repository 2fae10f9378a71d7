"""The switching plan: which particles to heat and which to let cool to turn one packing into
another, what that does to the bottom-wall forces, and what it costs in time and energy.

A particle is soft while its Field's metal core is molten, so heating turns stiff into soft
and letting it cool turns soft into stiff. The time, the energy and the peak temperatures come
from the heat model (granforce.thermal.schedule, docs/thermal.md): the start held at its least
power, the new soft particles heated until molten on the fastest schedule that melts no
particle meant to stay stiff, the target held once they are.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from granforce.errors import UserError
from granforce.genome import genome_to_str, parse_genome


@dataclass(frozen=True, eq=False)
class SwitchPlan:
    start: str
    target: str
    heat: list[int]              # particle numbers 1..N to turn stiff -> soft
    cool: list[int]              # particle numbers 1..N to turn soft -> stiff
    forces_before: np.ndarray    # F_o,p / F_i of the start
    forces_after: np.ndarray     # F_o,p / F_i of the target
    energy_J: float              # inf where no schedule can make the switch (heat.reason says why)
    duration_s: float
    q_before: np.ndarray         # equilibrium states, for drawing
    q_after: np.ndarray
    heat_plan: object = None     # granforce.thermal.schedule.SwitchHeat

    @property
    def changes(self) -> int:
        return len(self.heat) + len(self.cool)


def particle_changes(start, target) -> tuple[list[int], list[int]]:
    """(heat, cool): 1-based particle numbers that go stiff -> soft and soft -> stiff."""
    a = parse_genome(start, what="start genome")
    b = parse_genome(target, a.size, what="target genome")
    heat = (np.flatnonzero((a == 1) & (b == 0)) + 1).tolist()
    cool = (np.flatnonzero((a == 0) & (b == 1)) + 1).tolist()
    return heat, cool


def not_converged(scene, what: str, genome: str, reason) -> str:
    """Why a plan has no packing to switch: the paper solver's words, or, on a composed scene
    (granforce.dem.composed), that its solver reached no stable state (a saddle is no packing)."""
    from granforce.dem.scene import Scene

    if isinstance(scene, Scene):
        return f"{what} genome {genome}: the simulator did not converge ({reason})"
    return (f"{what} genome {genome}: the composed solver reaches no stable state from the scene's start ({reason}); "
            "a switch needs both packings' equilibria")


def switching_plan(scene, start, target, settings=None, thermal=None) -> SwitchPlan:
    """Solve both packings with the simulator and put together the plan; ``thermal``: the
    heat model's constants (granforce.thermal.params.ThermalParams, its defaults by default).
    A composed scene (granforce.dem.composed.scene.ComposedScene) is solved by the composed
    static solver, its forces over F_i under a load and in the law's units in a fixed box, and
    the heat model takes the composed state's contacts (granforce.design.heat)."""
    from granforce.dem.solve import solve
    from granforce.design.heat import network_of
    from granforce.thermal import ThermalParams, plan_switch

    thermal = thermal or ThermalParams(diameter_mm=12.0)
    a = parse_genome(start, scene.n, what="start genome")
    b = parse_genome(target, scene.n, what="target genome")
    heat, cool = particle_changes(a, b)
    res = solve(scene, np.stack([a, b]), settings)
    for row, what in ((0, "start"), (1, "target")):
        if not res.converged[row]:
            raise UserError(not_converged(scene, what, genome_to_str(res.genomes[row]), res.reason(row)))
    nets = [network_of(thermal, scene, g, res.q[row]) for row, g in enumerate((a, b))]
    active = scene.active
    plan = plan_switch(nets[0], nets[1], thermal, (a == 0) & active, (b == 0) & active)
    return SwitchPlan(genome_to_str(a), genome_to_str(b), heat, cool, res.forces[0].copy(), res.forces[1].copy(),
                      plan.energy_J, plan.duration_s, res.q[0].copy(), res.q[1].copy(), plan)
