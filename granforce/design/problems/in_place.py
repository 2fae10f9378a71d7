"""The search problem of a design protocol in place (docs/switching.md, "In place as a protocol
for design"; config key ``protocol: {in_place_from: GENOME}``): every candidate pattern is
valued at the state the packing reaches when its pattern is switched *in place*, under the
load, from the start pattern's state, not at the state of the pattern assembled afresh.

The start's state is computed once and reused by every evaluation; a candidate equal to the
start is valued at that state itself (nothing to switch).

* Frictionless scenes (``FrictionlessStart``): the composed solver in place
  (granforce.design.in_place.follow_path along granforce.design.in_place_path.linear_path),
  the start being its static state from the scene's start. Where the target has one stable
  state this is the fresh state (to the solver's tolerance); where it has several, the one
  reached from the start.
* Friction scenes (``FrictionalStart``): granforce.design.in_place_friction's switch, from the
  start's ramped state (its ramp to the scene's last load, computed once), springs carried.

A candidate whose path ends, at any step, on no minimum (a step not converged or, frictionless,
on a saddle even at the finest split) has no value (NaN, not converged), as a pattern whose
solve fails. The objectives are those the end state's floor forces give (force on the bottom
wall) and the pattern's own (count, flips); value bounds of kind force are decided on the
same state.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Optional

import numpy as np

from granforce.design.problems.patterns import ValueBounded
from granforce.genome import genome_to_str, parse_genome

STEPS = 10   # the protocol's default number of linear stiffness steps (protocol.steps)


class FrictionlessStart:
    """The start's static state on a composed scene, and every candidate switched from it."""

    def __init__(self, scene, start, steps: int = STEPS, solve_options: dict | None = None):
        from granforce.dem.composed.batch import force_unit
        from granforce.dem.composed.static import static_state
        from granforce.errors import UserError

        self.scene, self.steps = scene, int(steps)
        self.options = dict(solve_options or {})
        self.genome = genome_to_str(parse_genome(start, scene.n, what="protocol.in_place_from"))
        self.k_start = scene.stiffness(parse_genome(self.genome))
        self.unit = force_unit(scene)
        self.state = static_state(scene, self.k_start, **self.options)
        if not self.state.converged:
            raise UserError(f"protocol.in_place_from {self.genome}: the composed solver reaches no stable state "
                            f"from the scene's start ({self.state.reason}), so there is nothing to switch from")
        self.forces = self.floor_forces(self.state)

    def floor_forces(self, state) -> np.ndarray:
        from granforce.dem.geometry.boundary import BOTTOM

        return state.wall_forces(BOTTOM)[self.scene.bottom] / self.unit

    def switch(self, genome) -> tuple:
        """(the path's end state, whether every step ended on a minimum) switching the start to
        ``genome`` in ``steps`` linear steps."""
        from granforce.dem.composed.static import force_scale
        from granforce.design.in_place import first_step, follow_path
        from granforce.design.in_place_path import linear_path

        k = self.scene.stiffness(parse_genome(genome, self.scene.n))
        path = linear_path(self.k_start, k, self.steps)
        unit = force_scale(self.scene, np.maximum(self.k_start, k))   # switch_in_place's unit
        done = follow_path(self.scene, path, first_step(self.scene, path, self.state, unit), unit,
                           solve_options=self.options)
        return done[-1].state, all(p.converged for p in done)

    def end_forces(self, genome) -> tuple:
        """(F_o,p / F_i of the bottom disks at the end of the switch to ``genome``, whether
        every step ended on a minimum); the start itself: its own state."""
        _, forces, ok = self.end_state(genome)
        return forces, ok

    def end_state(self, genome) -> tuple:
        """(the switch's end q, its floor forces as end_forces gives them, whether every step
        ended on a minimum)."""
        if genome_to_str(genome) == self.genome:
            return self.state.q.copy(), self.forces.copy(), True
        state, ok = self.switch(genome)
        return state.q.copy(), self.floor_forces(state), ok

    def describe(self) -> dict:
        return {"scene": "composed", "steps": self.steps, **self.options}


class FileOrigin:
    """A file of disks under the paper's contacts (Hertz, a loaded top between side walls): the
    file's packing relaxed with the start pattern, once, and every candidate switched from it
    by the adaptive continuation of granforce.dem.static.continuation (one sparse Newton where
    the contact network holds, halved steps where it does not, md where even those fail)."""

    def __init__(self, scene, start):
        from granforce.dem.static.continuation import file_start
        from granforce.errors import UserError

        self.scene = scene
        self.genome = genome_to_str(parse_genome(start, scene.n, what="protocol.in_place_from"))
        self.start = file_start(scene, scene.stiffness(parse_genome(self.genome)).astype(float))
        if not (self.start.status == 0 and self.start.stable):
            raise UserError(f"protocol.in_place_from {self.genome}: the file's packing with this pattern reaches "
                            f"no stable state by Newton from its positions (residual {self.start.residual:.2g} "
                            "F_i), so there is nothing to switch from")
        self.forces = self.start.forces

    def end_forces(self, genome) -> tuple:
        _, forces, ok = self.end_state(genome)
        return forces, ok

    def end_state(self, genome) -> tuple:
        """(the switch's end q, its floor forces / F_i, whether it ended on a stable minimum)."""
        from granforce.dem.static.continuation import switch_file_state

        if genome_to_str(genome) == self.genome:
            return self.start.q.copy(), self.forces.copy(), True
        k = self.scene.stiffness(parse_genome(genome, self.scene.n)).astype(float)
        r = switch_file_state(self.scene, self.start, k)
        return r.q.copy(), r.forces.copy(), bool(r.converged and r.stable)

    def describe(self) -> dict:
        return {"scene": "file", "steps": "adaptive", "tol": self.start.tol}


class FrictionalStart:
    """The start's frictional ramp to the scene's last load, and every candidate switched from
    its end state, springs carried (granforce.design.in_place_friction)."""

    def __init__(self, scene, friction, start, loads, steps: int = STEPS, ramp_steps: int = 1000,
                 tol: float = 1e-8, max_steps: int = 2_000_000, ramp_solver: str = "md"):
        from granforce.design.in_place_friction import switch_in_place_frictional

        self.scene, self.friction, self.steps = scene, friction, int(steps)
        self.loads = np.asarray(loads, dtype=float).reshape(-1)
        self.load = float(self.loads[-1])
        self.genome = genome_to_str(parse_genome(start, scene.n, what="protocol.in_place_from"))
        self.options = dict(ramp_steps=int(ramp_steps), tol=float(tol), max_steps=int(max_steps),
                            ramp_solver=ramp_solver)
        # A's ramped state, once: step 0 of a switch to any other pattern (one step to the start
        # with its first particle flipped; refused in one line where A's ramp does not converge)
        other = self.genome[:1].translate(str.maketrans("01", "10")) + self.genome[1:]
        first = switch_in_place_frictional(scene, friction, self.genome, other, self.load, 1, loads=self.loads,
                                           **self.options).path[0]
        self.state, self.forces = first.state, first.forces.copy()

    def switch(self, genome):
        """switch_in_place_frictional from the start's ramped state; the target's fresh ramp is
        not this protocol's, and is not made."""
        from granforce.design.in_place_friction import switch_in_place_frictional

        return switch_in_place_frictional(self.scene, self.friction, self.genome, genome, self.load, self.steps,
                                          loads=self.loads, start=self.state, fresh=False, **self.options)

    def end_forces(self, genome) -> tuple:
        if genome_to_str(genome) == self.genome:
            return self.forces.copy(), True
        r = self.switch(genome)
        return r.forces_end.copy(), not r.failed

    def describe(self) -> dict:
        f = self.friction
        return {"scene": "friction", "steps": self.steps, "load": self.load, "ramp": [float(x) for x in self.loads],
                "mu": f.mu, "mu_wall": f.mu_wall, "tangential": f.tangential, "kt_ratio": f.kt_ratio,
                **self.options}


@dataclass
class InPlaceProblem(ValueBounded):
    """granforce.search.problem.Problem of a search in place: soft/stiff patterns, each valued
    at the end of its switch in place from ``start`` (a FrictionlessStart or FrictionalStart)."""

    start: object
    specs: list                  # ObjectiveSpec: force (bottom wall), count, flips
    constraints: object          # PatternConstraints
    n: int
    value_bounds: list = field(default_factory=list)   # (spec, lo, hi): force bounds, decided on the end state
    flips: Optional[int] = None  # the flips objective of a bi-objective run (force against flips)
    names: list = field(default_factory=list)
    maximize: list = field(default_factory=list)
    primary: int = 0
    table: None = None
    GENOME_KIND = "pattern"
    estimate_sample = 4          # a switch costs 10-150 ms: the up-front estimate times a few

    def __post_init__(self):
        self.names = [s.name for s in self.specs] + [f"bound {b[0].name}" for b in self.value_bounds]
        self.maximize = [s.maximize for s in self.specs] + [False] * len(self.value_bounds)
        solved = [c for c, s in enumerate(self.specs) if s.solved]
        self.primary = solved[0] if solved else 0

    @property
    def protocol(self) -> str:
        """What made the values, as the run's JSON and file report it."""
        name = getattr(self.start, "label", None) or protocol_name(self.start.genome)
        steps = getattr(self.start, "steps", None)
        return f"in_place_from {name}, " + (f"{steps} steps" if steps is not None else "adaptive steps")

    @property
    def k(self) -> int:
        return len(self.specs)

    @property
    def scene(self):
        return self.start.scene

    @property
    def settings(self):
        """What the run file records as its 'solver' attribute: the protocol and its solver."""
        return SimpleNamespace(protocol=self.protocol, in_place_from=self.start.genome, **self.start.describe())

    @property
    def bi_objective(self) -> bool:
        return self.flips is not None

    def evaluator(self, genomes: np.ndarray):
        genomes = np.atleast_2d(np.asarray(genomes, dtype=np.uint8))
        forces = np.full((genomes.shape[0], len(self.scene.bottom)), np.nan)
        conv = np.zeros(genomes.shape[0], dtype=bool)
        for r, g in enumerate(genomes):
            f, ok = self.start.end_forces(g)
            conv[r] = ok and bool(np.isfinite(f).all())
            if conv[r]:
                forces[r] = f
        return self.values_of(genomes, forces, conv), conv

    def values_of(self, genomes: np.ndarray, forces: np.ndarray, conv: np.ndarray) -> np.ndarray:
        """Every objective and bound of the patterns from their end states' floor forces (NaN
        where the switch did not end on a minimum)."""
        from granforce.design.objectives import quantity_value

        quantities = list(self.specs) + [b[0] for b in self.value_bounds]
        values = np.column_stack([quantity_value(q, genomes, forces) for q in quantities])
        values[~conv] = np.nan
        return values

    def describe(self, genome) -> dict:
        """A design as JSON: its genome and the protocol that valued it."""
        return {"genome": genome_to_str(genome), "protocol": self.protocol}

    def best_record(self, genome, ident: int, first: int, objectives) -> dict:
        """The run file's best: its values in place (the runs would re-solve it afresh)."""
        return {"genome": genome_to_str(genome), "id": int(ident), "first_generation": int(first),
                "objectives": objectives}

    @property
    def scenes(self):
        """What the gradient design's run file sizes its states by (granforce.design.gradient:
        InPlacePhysics solves and differentiates, not these)."""
        return [self.scene]


def protocol_name(genome: str) -> str:
    """A named packing's name (C*, C1*, ...), else the genome itself."""
    from granforce.genome import NAMED_GENOMES

    return next((name for name, bits in NAMED_GENOMES.items() if bits == genome), genome)
