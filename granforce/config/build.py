"""What a validated config builds: the kernel's scenes (granforce.dem.scene.Scene, or the
vibration scene), the solver's settings, the objective and bound specs, the pattern
constraints, and the search problems of granforce.design.problems."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from granforce.config.schema import Bound, Config, Objective, Quantity, SceneConfig
from granforce.errors import UserError
from granforce.genome import parse_genome, resolve_named

if TYPE_CHECKING:   # the problems import the physics; a config that builds none need not
    from granforce.design.problems.friction import FrictionProblem
    from granforce.design.problems.gate import GateProblem
    from granforce.design.problems.patterns import PatternProblem


def start_genome(obj: Objective, n: int) -> np.ndarray:
    return parse_genome(resolve_named(obj.start) or obj.start, n, what=f"objective {obj.name} start")


def check_one_load(cfg: Config, what: str, source: str) -> None:
    """Refuse a load sweep for a command that solves at one load (only `simulate --genome`
    sweeps)."""
    if len(cfg.scene.loads()) > 1:
        raise UserError(f"{source}: {what} solves at one load, but scene.load is a sweep (start/stop/count)")


def check_one_state(cfg: Config, what: str, source: str) -> None:
    """A command that reads one state (export, thermal): at one load, or with friction the last
    state of the ramp a load sweep is, its keys those that ramp uses."""
    if cfg.scene.friction is None:
        check_one_load(cfg, what, source)
    else:
        refuse_unused_keys(cfg, f"{what} of a friction scene", source)


def refuse_static_gate(cfg: Config) -> None:
    """A static gate config (its inputs and gate objectives) is not a soft/stiff pattern's."""
    if cfg.is_static_gate:
        raise UserError("this command runs soft/stiff patterns and their objectives; a static gate config "
                        "(inputs and gate objectives) is served by simulate, evolve and random-search (docs/gates.md)")


def scene_from_config(cfg: Config, load: float | None = None):
    """The kernel's scene for a validated config (at the first load of a sweep by default)."""
    refuse_static_gate(cfg)
    s = cfg.scene
    if s.is_vibration:
        raise UserError("this config holds the vibration scene (scene.lattice); it is solved by "
                        "`granforce vibrate`, not by the paper's Hertz solver")
    if s.is_composed:
        refuse_composed_friction(cfg, "this command")
        raise UserError(f"this command runs the paper's Hertz contacts under a loaded top wall between side walls; "
                        f"this scene has {s.composed_label}: simulate, evolve, random-search, enumerate, sensitivity, "
                        "export, thermal and switch serve it (docs/scenes.md)")
    return base_scene(cfg, load)


def refuse_composed_friction(cfg: Config, command: str) -> None:
    """A composed scene with friction (granforce.dem.composed.friction) is served by simulate,
    evolve, random-search (granforce.design.problems.composed_friction), sensitivity
    (granforce.design.sensitivity.composed_friction), thermal (granforce.pipeline.composed.thermal)
    and export (granforce.pipeline.composed.export); every other command that reaches it is
    refused here."""
    s = cfg.scene
    if s.is_composed and s.friction is not None:
        raise UserError(f"key 'scene.friction': {command} does not serve friction on {s.composed_label}; "
                        "simulate relaxes it (docs/scenes.md, \"Friction on composed scenes\")")


def base_scene(cfg: Config, load: float | None = None):
    """The lattice or the disk file of a config as the paper's scene, whatever its boundary and
    law (granforce.config.composed builds the composed scene on it)."""
    from granforce.dem.scene import lattice_scene

    s = cfg.scene
    load = float(s.loads()[0] if load is None else load)
    if s.disk_file is not None:
        from granforce.dem.disks import disk_scene

        disks, width = s.disk_file
        # a static lattice's rows tile their period across x = 0 (SceneConfig._static_lattice)
        return disk_scene(disks, width, s.k_ratio, load, s.top_wall_mass, walls=s.lattice is None)
    return lattice_scene(rows=tuple(s.rows), k_ratio=s.k_ratio, load=load, polydispersity=s.polydispersity,
                         seed=s.seed, top_wall_mass=s.top_wall_mass, vacancies=tuple(v - 1 for v in s.vacancies))


def vib_scene_from_config(cfg: Config):
    """The vibration scene of a config; a UserError where the config holds the paper's scene."""
    from granforce.vibration.scene import vib_scene

    s = cfg.scene
    if not s.is_vibration:
        raise UserError("this command needs the vibration scene: scene.lattice, boundary {x: periodic, "
                        "top: fixed}, contact: harmonic and compression (see configs/nand.yaml)")
    return vib_scene(s.lattice.rows, s.lattice.columns, s.lattice.spacing, s.compression, s.pair_stiffness)


def case_names(cfg: Config) -> list[str]:
    """The load cases' names; a config without ``load_cases`` has one, the scene's own."""
    return [c.name for c in cfg.load_cases] or ["default"]


def case_scenes(cfg: Config, composed: bool = False) -> list:
    """One kernel scene per load case (the paper's scene where the config has no load_cases).
    ``composed``: the caller also serves a composed scene (granforce.dem.composed), one
    ComposedScene per case (composed_case_scenes); others get scene_from_config's refusal."""
    if composed and cfg.scene.is_composed and not cfg.is_static_gate:
        refuse_composed_friction(cfg, "this command")
        return composed_case_scenes(cfg)
    base = scene_from_config(cfg)
    if not cfg.load_cases:
        return [base]
    load = float(cfg.scene.loads()[0])
    out = []
    for case in cfg.load_cases:
        top = case.top_load(load)
        out.append(base.with_loads(top, {p - 1: f for p, f in case.points.items()}) if case.points
                   else base.with_load(top))
    return out


def composed_case_scenes(cfg: Config) -> list:
    """A frictionless composed scene's load cases, one granforce.dem.composed.scene.ComposedScene
    each, all from the same start: under a free top each with its own top load (``top``, default
    the scene's load) and its own point loads; in a box (boundary.top: fixed, which holds the top)
    each with its own point loads only. Without load_cases, the scene itself."""
    from dataclasses import replace

    from granforce.config.composed import composed_scene_from_config

    base = composed_scene_from_config(cfg)
    if not cfg.load_cases:
        return [base]
    load = float(cfg.scene.loads()[0])
    out = []
    for c, case in enumerate(cfg.load_cases):
        if not base.free_top and case.top is not None:   # the schema refuses it first
            raise UserError(f"key 'load_cases.{c}.top' (case {case.name}): the box holds the top "
                            "(boundary.top: fixed); a case in a box is its point loads")
        points = np.zeros((base.n, 2))
        for p, f in case.points.items():
            points[p - 1] = f
        out.append(replace(base, load=case.top_load(load) if base.free_top else 0.0, points=points))
    return out


def _quantity_spec(cfg: Config, q: Quantity, name: str, maximize: bool):
    from granforce.design.objectives import ObjectiveSpec

    n = cfg.scene.n_particles
    if q.kind == "count":
        particles = tuple(p for p in range(n) if p + 1 not in cfg.scene.vacancies)
    else:
        particles = tuple(p - 1 for p in q.particles or ())
    return ObjectiveSpec(
        name=name, kind=q.kind, particles=particles, thermal=thermal_params(cfg) if q.kind == "power" else None,
        start=parse_genome(resolve_named(q.start) or q.start, n, what=f"{name} start") if q.kind == "flips" else None,
        maximize=maximize, wall=q.wall_name, measure=q.measure or "max", of=q.of or "soft",
        case=case_names(cfg).index(q.case) if q.case is not None else 0,
        loads=tuple(q.loads) if q.loads is not None else None, over=q.over or "mean",
    )


def gate_specs(cfg: Config) -> list:
    """The gate objectives of a vibration config (outputs 0-based)."""
    from granforce.vibration.gate import GateSpec

    return [GateSpec(o.name, o.targets(), float(o.omega), (o.output or cfg.response.output) - 1, o.measure, o.round)
            for o in cfg.objectives]


def objective_specs(cfg: Config):
    """The kernel-side objective specs of a config; the paper's O0/O1/O2 when none are given."""
    from granforce.design.objectives import paper_objectives

    if cfg.scene.is_vibration:
        return gate_specs(cfg)
    refuse_static_gate(cfg)
    if not cfg.objectives:
        return paper_objectives(cfg.scene.n_bottom)
    return [_quantity_spec(cfg, o, o.name, o.maximize) for o in cfg.objectives]


def bound_label(b: Bound) -> str:
    """A short name of a bound's quantity for outputs, e.g. ``count(soft)``, ``contact_max(12)``."""
    if b.kind == "count":
        return f"count({b.of or 'soft'})"
    if b.kind == "flips":
        return f"flips({b.start})"
    if b.kind == "power":
        return "power_W" + (f"@{b.case}" if b.case else "")
    where = ",".join(str(p) for p in b.particles)
    head = f"force_{b.wall_name}" if b.kind == "force" else f"contact_{b.measure or 'max'}"
    return f"{head}({where})" + (f"@{b.case}" if b.case else "")


def bound_specs(cfg: Config):
    """(spec, lo, hi) of every bound (lo/hi are -inf/inf where not given). A pattern that the
    heaters cannot hold has an infinite holding power, so ``constraints.thermal`` and every
    power objective add a bound that any finite power meets."""
    out = []
    for b in cfg.constraints.bounds:
        lo = -np.inf if b.min is None else float(b.min)
        hi = np.inf if b.max is None else float(b.max)
        out.append((_quantity_spec(cfg, b, bound_label(b), True), lo, hi))
    power_objectives = [o for o in cfg.objectives if getattr(o, "kind", None) == "power"]
    if cfg.constraints.thermal or power_objectives:
        cases = sorted({o.case for o in power_objectives} | ({None} if cfg.constraints.thermal else set()),
                       key=lambda c: "" if c is None else c)
        for case in cases:
            q = Bound(kind="power", case=case, max=HOLDABLE_MAX)
            out.append((_quantity_spec(cfg, q, "holdable" + (f"@{case}" if case else ""), False),
                        -np.inf, HOLDABLE_MAX))
    return out


# the cap of the holdability bound: any finite holding power meets it, an unholdable pattern's
# infinite one does not
HOLDABLE_MAX = float(np.finfo(float).max)


def thermal_params(cfg: Config):
    """The heat model's constants of a config (granforce.thermal.params.ThermalParams)."""
    return cfg.thermal.params(cfg.scene.units.diameter_mm)


def pattern_constraints(cfg: Config):
    """The constraints on the pattern alone: fixed particles, count and flips bounds."""
    from granforce.search.constraints import PatternConstraints, SumBound

    n = cfg.scene.n_particles
    fixed = {p - 1: int(v == "stiff") for p, v in cfg.constraints.fixed.items()}
    sums = []
    for spec, lo, hi in bound_specs(cfg):
        if spec.solved:
            continue
        lo_i = 0 if not np.isfinite(lo) else int(np.ceil(lo - 1e-9))
        hi_i = n if not np.isfinite(hi) else int(np.floor(hi + 1e-9))
        if spec.kind == "flips":
            sums.append(SumBound(np.arange(n), spec.start.astype(np.uint8), lo_i, hi_i, spec.name))
        else:
            ref = np.full(n, 1 if spec.of == "soft" else 0, np.uint8)
            sums.append(SumBound(np.asarray(spec.particles, np.int64), ref, lo_i, hi_i, spec.name))
    return PatternConstraints(n, fixed, tuple(sums))


def check_satisfiable(cfg: Config, source: str = "the config"):
    """The pattern constraints, refusing a config that no pattern satisfies (before any solve)."""
    pc = pattern_constraints(cfg)
    if not pc.empty and pc.count() == 0:
        parts = [f"fixed {dict(sorted(cfg.constraints.fixed.items()))}"] if cfg.constraints.fixed else []
        parts += [f"{b.label} in [{b.lo}, {b.hi}]" for b in pc.sums]
        raise UserError(f"{source}: key 'constraints': no pattern satisfies them ({'; '.join(parts)})")
    return pc


def solver_settings(cfg: Config, threads: int | None = None, source: str | None = None):
    """The frictionless solvers' settings; a friction scene is refused (``source``: the config's
    path, which then starts the refusal as every other config refusal does)."""
    from granforce.dem.solve import SolverSettings

    if cfg.scene.friction is not None:
        # every caller solves with the frictionless solvers; a frictional state needs its path
        raise UserError(("" if source is None else f"{source}: ")
                        + "key 'scene.friction': this command solves frictionless scenes only; friction scenes "
                        "run in simulate, compare, fit-friction, evolve, random-search, enumerate, sensitivity, "
                        "export, thermal and switch (docs/solver.md)")

    s = cfg.solver
    if cfg.scene.is_composed:
        from granforce.config.composed import composed_settings

        return composed_settings(cfg, threads)
    return SolverSettings(method=s.method, tol=s.tol, max_steps=s.max_steps, max_newton=s.max_newton,
                          probe=s.probe, threads=threads or s.threads)


def validate_config(cfg: Config, what: str = "evolve", source: str = "the config") -> None:
    """Refuse a config this search cannot run, or whose keys its friction scene's ramps do not
    use (before any work or file is made)."""
    if not cfg.objectives:
        raise UserError(f"{source}: lists no objectives; {what} needs at least one under 'objectives'")
    if cfg.scene.friction is None:   # a friction scene's load sweep is its ramp
        check_one_load(cfg, what, source)
    else:
        refuse_unused_keys(cfg, f"{what} of a friction scene", source)


def problem_from_config(cfg: Config, threads: int | None = None,
                        what: str = "evolve") -> PatternProblem | FrictionProblem | GateProblem:
    """The search problem of a config (granforce.search.problem.Problem): the gates of the
    vibration scene, the ramp of a friction scene, else the soft/stiff patterns."""
    from granforce.design.problems.patterns import PatternProblem

    validate_config(cfg, what)
    if cfg.protocol is not None:
        # every solve a switch in place from the protocol's start (docs/switching.md)
        from granforce.config.protocol import in_place_problem

        return in_place_problem(cfg, threads)
    if cfg.scene.is_vibration:
        return gate_problem(cfg)
    if cfg.scene.friction is not None:
        return friction_problem(cfg)
    specs = objective_specs(cfg)
    solved = [c for c, s in enumerate(specs) if s.solved]
    flips = [c for c, s in enumerate(specs) if s.kind == "flips"]
    bi = len(specs) == 2 and len(solved) == 1 and len(flips) == 1 and specs[solved[0]].kind == "force"
    value_bounds = [b for b in bound_specs(cfg) if b[0].solved]
    names = [s.name for s in specs] + [f"bound {b[0].name}" for b in value_bounds]
    maximize = [s.maximize for s in specs] + [False] * len(value_bounds)
    constraints = check_satisfiable(cfg)
    return PatternProblem(case_scenes(cfg, composed=True), solver_settings(cfg, threads), specs, names, maximize,
                          solved[0] if solved else 0, flips[0] if bi else None, cfg.scene.n_particles, len(specs),
                          value_bounds, constraints)


def ensemble_scenes(cfg: Config) -> list:
    """The ensemble's draws: the config's scene at seeds seed, seed + 1, ... (one scene without
    scene.ensemble)."""
    s = cfg.scene
    if s.ensemble is None:
        return [scene_from_config(cfg)]
    return [scene_from_config(cfg.model_copy(update={"scene": s.model_copy(update={"seed": s.seed + i})}))
            for i in range(s.ensemble.size)]


def friction_problem(cfg: Config) -> FrictionProblem:
    from granforce.design.problems.friction import FrictionProblem

    if cfg.scene.is_composed:
        return composed_friction_problem(cfg)
    cases = friction_case_paths(cfg)[1] if cfg.load_cases else None
    return FrictionProblem(ensemble_scenes(cfg), cfg.scene.friction.law(), cfg.scene.loads(), cfg.scene.ramp_steps,
                           cfg.solver.tol, cfg.solver.max_steps, objective_specs(cfg), check_satisfiable(cfg),
                           cfg.scene.n_particles, ramp_solver=cfg.scene.ramp_solver, cases=cases)


def friction_case_paths(cfg) -> tuple:
    """(the scene, [(name, loads, point loads per step)]) of a friction scene's load cases: each
    a ramp from the sweep's start, where no press is on, to the case's top (default the sweep's
    stop) in the sweep's count steps, its presses raised in proportion to the top load's rise
    (granforce.dem.friction.ramp.case_path; docs/solver.md, "Friction")."""
    from granforce.dem.friction.ramp import case_path

    scene, loads = scene_from_config(cfg), cfg.scene.loads()
    paths = []
    for case in cfg.load_cases:
        top = case.top_load(float(loads[-1]))
        points = scene.with_loads(top, {p - 1: f for p, f in case.points.items()}).points
        paths.append((case.name, *case_path(loads[0], top, len(loads), points)))
    return scene, paths


def check_composed_ramp_solver(cfg: Config) -> None:
    s = cfg.scene
    if s.ramp_solver != "md":
        raise UserError(f"key 'scene.ramp_solver': {s.composed_label} with friction is relaxed by its own md "
                        f"(granforce.dem.composed.friction), not {s.ramp_solver}; the quasi-static ramp is the "
                        "paper scene's")


def composed_friction_problem(cfg: Config):
    """The search problem of a composed scene with friction (granforce.design.problems.composed_friction):
    each pattern relaxed by the composed frictional md as simulate relaxes it."""
    from granforce.config.composed import composed_scene_from_config
    from granforce.config.composed import case_paths, relax_options
    from granforce.design.problems.composed_friction import ComposedFrictionProblem

    s = cfg.scene
    if s.ensemble is not None:
        raise UserError(f"key 'scene.ensemble': a search of {s.composed_label} with friction relaxes one scene, "
                        f"not an ensemble of {s.ensemble.size} draws (the paper scene's frictional searches take one)")
    check_composed_ramp_solver(cfg)
    scene = composed_scene_from_config(cfg)
    loads = np.asarray(s.loads(), dtype=float) if scene.free_top else None
    cases = case_paths(cfg, scene) if cfg.load_cases else None
    return ComposedFrictionProblem(scene, s.friction.law(), loads, **relax_options(cfg), specs=objective_specs(cfg),
                                   constraints=check_satisfiable(cfg), n=s.n_particles, cases=cases)


def gate_problem(cfg: Config) -> GateProblem:
    from granforce.design.problems.gate import GateProblem
    from granforce.vibration.design import DesignSpace

    specs = gate_specs(cfg)
    scene = vib_scene_from_config(cfg)
    r = cfg.response
    space = DesignSpace(scene.n, r.source - 1, r.output - 1, tuple(sorted({s.output for s in specs})))
    return GateProblem(scene, specs, space, r.method, float(r.amplitude), float(r.drag))


# Which command uses which key (docs/config.md, "Which command uses which key"). The keys that
# shape the state a command computes (scene, solver, load_cases) are used by every command that
# reads a config, except where SCENE_UNUSED (for every command of a scene) or UNUSED_KEYS names
# them: there the command refuses each one a config sets (refuse_unused_keys), in one line naming
# the key and the commands that use it. The sections of a purpose (objectives, constraints, afpo,
# gradient, switch, executor, photo, response, thermal, scene.units) are read by the commands
# SECTION_USERS names and passed over by the others: one config serves several commands
# (configs/case3.yaml is evolve's, switch's and simulate's), and such a section changes nothing
# those others compute.
PAPER_SCENE = "the paper's lattice (every command but vibrate and fit-photo)"
KEY_USERS = {
    "scene.rows": PAPER_SCENE, "scene.k_ratio": PAPER_SCENE, "scene.load": PAPER_SCENE,
    "scene.polydispersity": PAPER_SCENE, "scene.seed": PAPER_SCENE, "scene.top_wall_mass": PAPER_SCENE,
    "scene.vacancies": PAPER_SCENE,
    **dict.fromkeys(("scene.lattice", "scene.boundary", "scene.contact", "scene.pair_stiffness"),
                    "the scene model (docs/scenes.md: the vibration scene, the static lattice and the composed "
                    "scenes)"),
    "scene.compression": "the vibration scene (scene.lattice: vibrate, and evolve and random-search of gates)",
    **dict.fromkeys(("scene.disks", "scene.width"), "a scene from a file of disks (every command but vibrate and "
                                                    "fit-photo)"),
    **dict.fromkeys(("scene.friction", "scene.ramp_steps"),
                    "simulate, compare --config, fit-friction, evolve, random-search, enumerate, sensitivity, "
                    "export, thermal and switch"),
    "scene.ensemble": "simulate, compare --config, evolve and random-search",
    "scene.ramp_solver": "simulate, evolve, random-search, enumerate, sensitivity, export, thermal and switch",
    "solver": "the force scene's solves (every command but bench, which times every relaxer, vibrate and fit-photo)",
    "solver.method": "the frictionless solves (a friction scene is relaxed by md)",
    "solver.max_newton": "the frictionless solves (a friction ramp is md's)",
    "solver.probe": "the frictionless solves (a friction ramp is md's)",
    "solver.threads": "the frictionless solves (a friction ramp is md's)",
    "load_cases": "simulate, evolve, random-search, enumerate, sensitivity, export and thermal",
    "constraints": "simulate --genomes (and one --genome at one load), evolve, random-search, enumerate and switch",
    "executor": "simulate --genomes (and one --genome at one load), evolve, random-search and enumerate",
}
SECTION_USERS = {
    "objectives": "simulate, evolve, random-search, enumerate, sensitivity and switch (sense: the searches)",
    "constraints": KEY_USERS["constraints"],
    "afpo": "evolve, switch (its search) and random-search (afpo.seed)",
    "gradient": "evolve --algorithm gradient",
    "switch": "switch",
    "protocol": "evolve and random-search (docs/switching.md, \"In place as a protocol for design\")",
    "executor": KEY_USERS["executor"],
    "photo": "fit-photo",
    "design": "simulate, evolve and random-search (static gates, docs/gates.md)",
    "inputs": "simulate, evolve and random-search (static gates, docs/gates.md)",
    "response": "vibrate, evolve and random-search (gate objectives)",
    "thermal": "thermal, fit-thermal, switch and wherever an objective or bound is of kind power",
    "scene.units": "the commands that report newtons or millimetres (simulate, compare, fit-friction, thermal)",
}
_PAPER_KEYS = ("scene.rows", "scene.k_ratio", "scene.load", "scene.polydispersity", "scene.seed",
               "scene.top_wall_mass", "scene.vacancies")
# the keys a scene does not use, whichever command runs it
SCENE_UNUSED = {
    "the vibration scene": (*_PAPER_KEYS, "solver", "load_cases"),
    "the force scene": (),
    # the composed static solver (granforce.dem.composed) relaxes by FIRE with unit masses, then
    # Newton, one state at a time: it takes solver.tol, max_steps (FIRE's) and max_newton
    "the composed scene": ("scene.top_wall_mass", "solver.method", "solver.probe", "solver.threads",
                           "executor", "constraints"),
}


def scene_kind(cfg: Config) -> str:
    """Which entry of SCENE_UNUSED a config's scene is."""
    if cfg.scene.is_vibration:
        return "the vibration scene"
    return "the composed scene" if cfg.scene.is_composed or cfg.is_static_gate else "the force scene"

_FRICTION_MD = ("solver.max_newton", "solver.probe", "solver.threads")
# fit-photo reads images and its photo section: the state's keys, all but scene.units (a section
# of a purpose: where newtons or millimetres are reported)
_PHOTO_UNUSED = (*(f"scene.{k}" for k in SceneConfig.model_fields if k != "units"), "solver", "load_cases", "design",
                 "inputs")
# command (as its refusals name it) -> the keys it does not use: a key, or (key, the value it runs
# with), refused only where a config sets another
UNUSED_KEYS = {
    "simulate's load sweep": ("constraints", "executor"),
    "simulate of a friction scene": ("constraints", "executor", *_FRICTION_MD),
    "compare": ("load_cases",),
    "compare --config of a friction scene": ("load_cases", ("scene.ramp_solver", "md"), ("solver.method", "md"),
                                             *_FRICTION_MD),
    "bench": ("scene.friction", "solver", "load_cases"),
    "switch": ("scene.friction", "load_cases"),
    # A's and B's ramps (md or the return map) and the steps between: solver.tol and max_steps only
    "switch of a friction scene": ("load_cases", "scene.ensemble", *_FRICTION_MD),
    "switch --in-place of a friction scene": ("load_cases", "scene.ensemble", *_FRICTION_MD),
    # a friction search's ramps take solver.tol and solver.max_steps only
    "evolve of a friction scene": (("solver.method", "md"), *_FRICTION_MD),
    "random-search of a friction scene": (("solver.method", "md"), *_FRICTION_MD),
    # the ramp's last state (the paper scene's by scene.ramp_solver, a composed scene's by its md)
    "export of a friction scene": (("solver.method", "md"), *_FRICTION_MD, "scene.ensemble"),
    "thermal of a friction scene": (("solver.method", "md"), *_FRICTION_MD, "scene.ensemble"),
    # every pattern's ramp, one after another in this process
    "enumerate of a friction scene": (("solver.method", "md"), *_FRICTION_MD, "executor"),
    # md's ramp of the scene itself, at the fit's values of mu
    "fit-friction": ("scene.ensemble", ("scene.ramp_solver", "md"), ("solver.method", "md"), *_FRICTION_MD,
                     "load_cases"),
    "fit-photo": _PHOTO_UNUSED,
}
# the commands that solve a composed scene as it is (granforce.config.composed.composed_scene_from_config),
# not case by case: load_cases there would be read silently as no cases at all (export takes
# --case, thermal the first case, as on the paper's scene)
COMPOSED_ONE_CASE = ("switch", "switch --in-place of a friction scene")
# why a command does not use a key, where its name does not say
UNUSED_WHY = {
    ("compare", "load_cases"): "the Fig. 4 packings are compared under the experiment's own loading, the top wall's",
    ("compare --config of a friction scene", "load_cases"): "the Fig. 4 packings are ramped as the experiment was, "
                                                            "by the top wall",
    ("switch", "load_cases"): "its plan is solved under scene.load",
    ("fit-friction", "load_cases"): "the Fig. 4 packings are ramped as the experiment was, by the top wall",
    **{("fit-photo", key): "it reads the images and the photo section only" for key in _PHOTO_UNUSED},
}


def set_keys(cfg: Config, key: str) -> list[str]:
    """The dotted keys at or under ``key`` that the config gives a value other than the default
    (a list: a non-empty one), e.g. ``set_keys(cfg, "solver") == ["solver.tol"]``."""
    from pydantic import BaseModel

    node, default = cfg, None
    for part in key.split("."):
        if not isinstance(node, BaseModel) or part not in node.model_fields_set:
            return []
        value = getattr(node, part)
        default = type(node).model_fields[part].get_default(call_default_factory=True)
        if value == default:
            return []
        node = value
    if isinstance(node, BaseModel) and isinstance(default, BaseModel):
        # a section that is always there (solver, scene.units): the keys it changes
        return [k for part in type(node).model_fields for k in set_keys(cfg, f"{key}.{part}")]
    # a value, a list, or a section whose presence is the setting (scene.friction: {})
    return [key]


def key_users(key: str) -> str:
    """Who uses ``key`` (KEY_USERS, the key's own entry or its section's)."""
    parts = key.split(".")
    for n in range(len(parts), 0, -1):
        users = KEY_USERS.get(".".join(parts[:n])) or SECTION_USERS.get(".".join(parts[:n]))
        if users:
            return users
    return "other commands"


def refuse_unused_keys(cfg: Config, command: str, source) -> None:
    """Refuse, in one line, the first key that the config sets and its scene (SCENE_UNUSED) or
    ``command`` (UNUSED_KEYS) does not use."""
    refuse_scene_unused(cfg, source)
    _refuse(cfg, command, UNUSED_KEYS.get(command, ()), source)
    if cfg.scene.is_composed and cfg.load_cases and command in COMPOSED_ONE_CASE:
        raise UserError(f"{source}: key 'load_cases': {command} of {cfg.scene.composed_label} solves the scene "
                        "without load cases; simulate, evolve, random-search, enumerate, sensitivity, export "
                        "(--case) and thermal (the first case) serve its cases (docs/scenes.md)")


def refuse_scene_unused(cfg: Config, source) -> None:
    """Refuse, in one line, the first key that the config sets and its scene does not use
    (SCENE_UNUSED), whichever command reads it: granforce.config.load_config calls it."""
    scene = scene_kind(cfg)
    _refuse(cfg, scene, SCENE_UNUSED[scene], source)
    if scene == "the composed scene" and "units" in cfg.scene.model_fields_set:
        refuse_composed_units(cfg, source)


def refuse_composed_units(cfg: Config, source) -> None:
    """scene.units on a composed scene gives a fixed box's forces (the law's units) in newtons;
    under a loaded top its forces are over F_i."""
    s = cfg.scene
    if s.boundary.top != "fixed":
        raise UserError(f"{source}: key 'scene.units': under a loaded top a composed scene's forces are over F_i "
                        "(no unit to convert); scene.units gives a fixed box's forces in newtons")
    try:
        s.units.law_force_N(1.0, s.contact)
    except ValueError as exc:
        raise UserError(f"{source}: key 'scene.units': {exc}") from None


def _refuse(cfg: Config, who: str, entries, source) -> None:
    for entry in entries:
        key, runs_with = entry if isinstance(entry, tuple) else (entry, None)
        given = set_keys(cfg, key)
        if not given:
            continue
        value = cfg
        for part in given[0].split("."):
            value = getattr(value, part)
        if runs_with is not None:
            if value == runs_with:
                continue
            raise UserError(f"{source}: key '{given[0]}': {who} runs {runs_with} only, not {value}; {value} is "
                            f"used by {key_users(key)}")
        why = UNUSED_WHY.get((who, key))
        raise UserError(f"{source}: key '{given[0]}': {who} does not use it{f' ({why})' if why else ''}; it is "
                        f"used by {_users_besides(who, given[0])}")


def _users_besides(who: str, key: str) -> str:
    """key_users, saying where the refusing command itself ("export of a friction scene") uses
    the key: on other scenes, not this one."""
    users = key_users(key)
    if " of " not in who:
        return users
    command = who.split()[0]
    if command in users.replace(",", " ").split():
        return f"{users} ({command} on other scenes)"
    return users
