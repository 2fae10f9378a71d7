"""Drive ``granforce switch`` from a config (docs/switching.md): the front of a bi-objective
search (force up, flips down) from the start genome, a fresh one or a finished run's; its TOPSIS
pick; the plan that turns the start into it, with the forces before and after and the heat
model's schedule; and the figures of the switch."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from granforce.config import (config_yaml, objective_specs, scene_from_config, solver_settings,
                              thermal_params)
from granforce.design.evaluate import simulate_genomes
from granforce.design.in_place import STEPS, check_cycles, check_in_place
from granforce.design.objectives import ObjectiveSpec, evaluate
from granforce.design.switching import SwitchPlan, not_converged, switching_plan
from granforce.errors import UserError
from granforce.genome import NAMED_GENOMES, genome_to_str, parse_genome, resolve_named
from granforce.io.switch_h5 import RunFront, load_front
from granforce.pipeline.evolve import Progress, evolve
from granforce.pipeline.in_place import IN_PLACE_OPTIONS, in_place_json
from granforce.search.topsis import FrontRanking, rank_front

# a front value and a fresh solve of the same genome in the same scene agree to the solver
# tolerance; a larger gap means the run was made with another scene or objective
FRONT_VALUE_TOL = 1e-6


def switch_objectives(cfg, source) -> tuple:
    """The config's force objective and flips objective, refused unless it has one of each."""
    force = [o for o in cfg.objectives if o.kind == "force"]
    flips = [o for o in cfg.objectives if o.kind == "flips"]
    if len(force) != 1 or len(flips) != 1 or len(cfg.objectives) != 2:
        raise UserError(f"{source}: key 'objectives': switch needs exactly one force objective and one flips "
                        f"objective, found {len(force)} and {len(flips)}")
    at = {id(o): c for c, o in enumerate(cfg.objectives)}
    # the plan's forces are the bottom wall's, and TOPSIS takes the force as a benefit, the flips as a cost
    if force[0].wall_name != "bottom":
        raise UserError(f"{source}: key 'objectives.{at[id(force[0])]}.wall': switch plans on the bottom wall's "
                        f"forces, not the {force[0].wall} wall's")
    for o, want in ((force[0], "max"), (flips[0], "min")):
        if o.sense is not None and o.sense != want:
            raise UserError(f"{source}: key 'objectives.{at[id(o)]}.sense': switch takes the {o.kind} objective "
                            f"{o.name} with sense {want} (TOPSIS: the force a benefit, the flips a cost), not "
                            f"{o.sense}")
    return force[0], flips[0]


def with_start(cfg, text: str, flips_obj, start: str, origin: str):
    """The config (and its text, for provenance) with the flips objective's start replaced."""
    if start == _bits(flips_obj.start, cfg.scene.n_particles):
        return cfg, text
    objectives = [o.model_copy(update={"start": start}) if o is flips_obj else o for o in cfg.objectives]
    cfg = cfg.model_copy(update={"objectives": objectives})
    head = f"# {origin} with the start of objective {flips_obj.name} replaced by --from {start}\n"
    return cfg, head + config_yaml(cfg)


def _bits(start: str, n: int) -> str:
    return genome_to_str(parse_genome(resolve_named(start) or start, n))


def search_fronts(cfg, text: str, seed: int, threads: Optional[int] = None, population: Optional[int] = None,
                  generations: Optional[int] = None,
                  progress: Callable[[Progress], None] | None = None) -> dict[str, RunFront]:
    """Run the bi-objective AFPO (granforce.pipeline.evolve.evolve), keeping no run file, and
    return its two fronts: {"archive": every genome evaluated, "final": the final population}."""
    s = evolve(cfg, text, seed, out_path=None, population=population, generations=generations, progress=progress,
               threads=threads)
    force = next(o.name for o in cfg.objectives if o.kind == "force")
    flips = next(o.name for o in cfg.objectives if o.kind == "flips")
    fronts = {}
    for which, points in (("archive", s.front_archive), ("final", s.front_final)):
        fronts[which] = RunFront(Path(f"the search (seed {seed})"), which, [p.genome for p in points],
                                 np.array([p.flips for p in points], np.int64),
                                 np.array([p.value for p in points], float), force, flips, s.start, seed, text)
    if fronts["archive"].flips.size == 0:
        raise UserError(f"the search (seed {seed}) found no converged genome; check the config's solver settings")
    return fronts


def run_fronts(run: Path, start: str, force_name: str, origin: str, source) -> dict[str, RunFront]:
    """A finished run's fronts, refused unless its front starts from ``start`` (as ``origin``
    gives it) and maximises the force objective ``force_name`` of the config ``source``."""
    fronts = {"archive": load_front(run, "archive")}
    try:
        fronts["final"] = load_front(run, "final")
    except UserError:
        pass  # the final-population front is optional here
    front = fronts["archive"]
    if front.start != start:
        raise UserError(f"{run}: its front starts from {front.start}, but {origin} is {start}")
    if front.force_objective != force_name:
        raise UserError(f"{run}: its front maximises {front.force_objective}, but {source} asks for {force_name}")
    return fronts


@dataclass(frozen=True, eq=False)
class SwitchSummary:
    plan: SwitchPlan
    ranking: FrontRanking | None  # the front's TOPSIS ranking, the start among it; None where --to named the target
    scene: object
    spec: ObjectiveSpec          # the force objective
    thermal: object              # the heat model's constants
    weights: tuple | None
    normalize: str | None
    value_before: float
    value_after: float
    start_added: bool | None     # the front lacked the start (its 0-flip point), added here

    def to_json(self) -> dict:
        plan, ranking = self.plan, self.ranking
        return {
            "from": plan.start,
            "to": plan.target,
            "heat": plan.heat,
            "cool": plan.cool,
            "changes": plan.changes,
            "forces_before": plan.forces_before.tolist(),
            "forces_after": plan.forces_after.tolist(),
            "objective": self.spec.name,
            "value_before": self.value_before,
            "value_after": self.value_after,
            **heat_json(plan.heat_plan),
            "weights": None if self.weights is None else list(self.weights),
            "normalize": self.normalize,
            "score": None if ranking is None else float(ranking.result.scores[ranking.best]),
            "candidates": None if ranking is None else len(ranking.genomes),
            "start_added": self.start_added,
            **self._scene_keys(),
        }

    def _scene_keys(self) -> dict:
        """A composed scene's name and force unit (as simulate's JSON), nothing for the paper scene's."""
        from granforce.dem.scene import Scene

        if isinstance(self.scene, Scene):
            return {}
        from granforce.pipeline.composed.thermal import scene_keys

        return scene_keys(self.scene)


def _plan_setting(cfg, threads, source):
    """(scene, solver settings, the force objective's spec) of a plan; a composed scene's is the
    composed static solver's (granforce.pipeline.composed.thermal), its forces over F_i under a
    load and in the law's units in a box."""
    if cfg.scene.is_composed:
        from granforce.pipeline.composed.thermal import composed_scene

        scene = composed_scene(cfg, "switch")
    else:
        scene = scene_from_config(cfg)
    settings = solver_settings(cfg, threads, str(source))
    force_name = next(o.name for o in cfg.objectives if o.kind == "force")
    spec = next(s for s in objective_specs(cfg) if s.name == force_name)
    return scene, settings, spec


def _plan(cfg, scene, settings, spec, start: str, target: str):
    """(plan, thermal constants, force objective before, after) of the switch from start to target."""
    thermal = thermal_params(cfg)
    plan = switching_plan(scene, start, target, settings, thermal)
    both = np.stack([parse_genome(g) for g in (plan.start, plan.target)])
    before_value, after_value = evaluate([spec], both, np.stack([plan.forces_before, plan.forces_after]))[:, 0]
    return plan, thermal, float(before_value), float(after_value)


def switch_from_front(cfg, front: RunFront, start: str, weights, threads: Optional[int] = None,
                      source="the config") -> SwitchSummary:
    """Pick the target of ``front`` by TOPSIS with ``weights`` (W_FLIPS, W_FORCE) and plan the
    switch from ``start`` to it; refused where the config's scene does not give the front's value."""
    scene, settings, spec = _plan_setting(cfg, threads, source)
    genomes, flips, values = list(front.genomes), front.flips, front.values
    # Leaving the packing as it is is always an option; a search that never evaluated the start
    # itself lacks the front's 0-flip point, so it is added here.
    start_added = not np.any(flips == 0)
    if start_added:
        sim = simulate_genomes(scene, [start], settings, [spec])
        if not sim.result.converged[0]:
            raise UserError(not_converged(scene, "start", start, sim.result.reason(0)))
        genomes, flips, values = [start] + genomes, np.r_[0, flips], np.r_[sim.objectives[0, 0], values]
    ranking = rank_front(genomes, flips, values, weights, cfg.switch.normalize)
    best = ranking.best
    target = ranking.genomes[best]
    plan, thermal, before_value, after_value = _plan(cfg, scene, settings, spec, start, target)
    if abs(after_value - ranking.values[best]) > FRONT_VALUE_TOL:
        raise UserError(f"{front.path}: the front gives {spec.name} = {ranking.values[best]:.8f} for {target}, "
                        f"but {source} simulates {after_value:.8f}; was the run made with another scene?")
    return SwitchSummary(plan, ranking, scene, spec, thermal, tuple(weights), cfg.switch.normalize,
                         before_value, after_value, bool(start_added))


def switch_to(cfg, start: str, target: str, threads: Optional[int] = None, source="the config") -> SwitchSummary:
    """The plan from ``start`` to a ``target`` named directly (``switch --to``): no search, no TOPSIS."""
    scene, settings, spec = _plan_setting(cfg, threads, source)
    plan, thermal, before_value, after_value = _plan(cfg, scene, settings, spec, start, target)
    return SwitchSummary(plan, None, scene, spec, thermal, None, None, before_value, after_value, None)


def check_switch_request(start: str, target: Optional[str], *, in_place: bool, steps: Optional[int],
                         schedule: Optional[str], chooser: dict, out, cycles: Optional[int] = None) -> None:
    """Refuse, in one line and before any solve, the options that cannot go together: a target
    named by --to with what picks one by TOPSIS (``chooser``: option -> value given, or None),
    and the in-place options without --in-place or out of what it serves."""
    if target is not None:
        given = [flag for flag, value in chooser.items() if value is not None]
        if given:
            raise UserError(f"{given[0]} {chooser[given[0]]}: it serves the front that TOPSIS picks the target from, "
                            f"but --to {target} names it")
        if out is not None and not in_place:
            raise UserError(f"--out {out}: the file stores a search's front and its TOPSIS ranking; --to names the "
                            "target without either (with --in-place it stores the switch in place)")
    if not in_place:
        for flag, value in (("--steps", steps), ("--schedule", schedule), ("--cycles", cycles)):
            if value is not None:
                raise UserError(f"{flag} {value}: it sets the switch in place; add --in-place")
        return
    check_in_place(start, target, STEPS if steps is None else steps, schedule or "linear", what=IN_PLACE_OPTIONS)
    if cycles is not None:
        check_cycles(cycles, "--cycles")


def heat_json(h) -> dict:
    """The switch in time and energy (granforce.thermal.schedule.SwitchHeat); None where no
    schedule can make it, with the reason."""
    ok = h.feasible
    return {
        "energy_J": float(h.energy_J) if ok else None,
        "duration_s": float(h.duration_s) if ok else None,
        "schedule": h.schedule.describe() if ok else [],
        "peak_stiff_C": {str(k): v for k, v in h.peak_stiff_C.items()},
        "molten_s": float(h.molten_s) if ok else None,
        "solidified_s": float(h.solidified_s) if ok else None,
        "holding_W_before": float(h.hold_start.power_W) if h.hold_start.holdable else None,
        "holding_W_after": float(h.hold_target.power_W) if h.hold_target.holdable else None,
        "thermal_feasible": bool(ok),
        "thermal_reason": h.reason,
    }


def genome_name(genome: str) -> str:
    """The genome, with the name of the paper's packing it is, if any."""
    names = [k for k, v in NAMED_GENOMES.items() if v == genome]
    return f"{genome} ({names[0]})" if names else genome


def heat_plot_path(path: Path) -> Path:
    """Where --plot's companion figure, the switch in time, goes: NAME_heat.EXT beside it."""
    return path.with_name(f"{path.stem}_heat{path.suffix}")


def draw_switch(path: Path, summary: SwitchSummary) -> None:
    """The packings before and after at ``path``; where the heat model can make the switch, its
    course in time beside it (``heat_plot_path``)."""
    from granforce.dem.geometry.contacts import contact_network
    from granforce.plots.switching import switch_figure
    from granforce.plots.thermal import switch_heat_figure

    plan, scene = summary.plan, summary.scene
    nets = []
    for q, g in ((plan.q_before, plan.start), (plan.q_after, plan.target)):
        k = scene.stiffness(parse_genome(g))
        nets.append(contact_network(q, k, scene.radius, scene.active, scene.width))
    switch_figure(path, scene, plan, nets, outputs=summary.spec.particles,
                  titles=(f"before: {genome_name(plan.start)}", f"after: {genome_name(plan.target)}"))
    if plan.heat_plan.feasible:
        a, b = parse_genome(plan.start), parse_genome(plan.target)
        groups = [np.flatnonzero(m).tolist() for m in ((a == 1) & (b == 0), (a == 0) & (b == 1), (a == 1) & (b == 1))]
        switch_heat_figure(heat_plot_path(path), plan.heat_plan, summary.thermal, *groups)


def switch_payload(summary: SwitchSummary, cfg, run, seed, population, generations, in_place=None) -> dict:
    """What ``switch --json`` prints: the plan, where the target came from, and the switch in place."""
    searched = summary.ranking is not None and run is None
    payload = {
        **summary.to_json(),
        "run": None if run is None else str(run),
        "seed": seed,
        # the search's budget (None with --run: the run file holds its own; with --to there is none)
        "population": int(population or cfg.afpo.population) if searched else None,
        "generations": int(generations or cfg.afpo.generations) if searched else None,
    }
    if in_place is not None:
        payload["in_place"] = in_place_json(in_place)
    return payload
