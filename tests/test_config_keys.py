"""Every config key is used by every command that reads the config, or refused there in one line
(issue "A new user's week", item 3).

Each key of granforce/config/schema.py (the keys docs/config.md documents, checked below) is set
to a value other than its default, on a small case, and given to every command that takes a
config. The command must then print other JSON (or write another file) than it does without the
change, or exit 2 with one line on stderr; a line that names the key is a refusal, any other
refuses what the key did (a solve that no longer converges). Which keys a command refuses is
recorded in one place, granforce.config.build (SCENE_UNUSED, UNUSED_KEYS); the sections of a
purpose (objectives, afpo, thermal, ...) are read by the commands SECTION_USERS names and passed
over by the others, so they are tried on their users only. What the output cannot show is in
NOT_VISIBLE, what commands outside this change still ignore in KNOWN_GAPS, each with why.

GRANFORCE_KEYS_LOG=FILE appends every run's time and outcome to FILE (to keep the file fast).
"""
from __future__ import annotations

import copy
import json
import math
import os
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import pytest
import yaml

from tests.conftest import REFERENCE, ROOT, run_cli

EXPERIMENTS = REFERENCE / "experiments"
N_PAPER = 23


def genome(n: int) -> str:
    return ("01" * n)[:n]


# ---------------------------------------------------------------------------------------------
# the small cases each key is tried on (a config as a dict); a command's own additions below

FRICTION_SCENE = {"load": {"start": 0.01, "stop": 0.03, "count": 3}, "ramp_steps": 50, "friction": {"mu": 0.3}}
FRICTION_SOLVER = {"method": "md", "tol": 1e-6}
BASES = {
    "paper": {"scene": {}},
    "poly": {"scene": {"polydispersity": 0.05}},
    "sweep": {"scene": {"load": {"start": 0.005, "stop": 0.015, "count": 3}}},
    "friction": {"scene": FRICTION_SCENE, "solver": FRICTION_SOLVER},
    "ensemble": {"scene": {**FRICTION_SCENE, "polydispersity": 0.02, "ensemble": {"size": 2}},
                 "solver": FRICTION_SOLVER},
    "disks": {"scene": {"disks": "lattice.csv"}},
    "vibration": {"scene": {"lattice": {"rows": 5, "columns": 6, "spacing": 0.1},
                            "boundary": {"x": "periodic", "top": "fixed"}, "contact": "harmonic",
                            "pair_stiffness": "equal_same", "compression": 0.1},
                  "response": {"source": 4, "output": 28}},
    "photo": {"photo": {"contacts": [82, 188, 301, 408, 521], "surface_row": 10}},
    # Welch et al.'s static gate (configs/welch_size.yaml), its search tiny
    "gate": {"scene": {"rows": [3, 4, 3], "contact": "linear",
                       "boundary": {"top": "fixed", "compression": 0.01, "side_compression": 0.01}},
             "design": {"stiffness": {"min": 0.5, "max": 10.0}, "expansion": {"min": 0.0, "max": 0.04}},
             "inputs": {"particles": [8, 10], "encoding": "size", "off": 0.0, "on": 0.04},
             "objectives": [{"name": "AND", "kind": "gate", "truth": "AND", "output": {"particle": 2}}],
             "afpo": {"population": 4, "generations": 1, "seed": 1}, "gradient": {"evaluations": 4}},
    # the paper's lattice in a box of fixed size (a composed scene)
    "box": {"scene": {"boundary": {"top": "fixed", "compression": 0.02}}},
}
# every search is a tiny one
AFPO = {"population": 4, "generations": 1, "seed": 1}


def lattice_disks() -> str:
    """The paper's lattice as a file of disks (bottom row first, as the lattice numbers it)."""
    lines = ["# width 5.05", "x,y,radius"]   # a little wider than the lattice: another scene
    for r, count in enumerate((5, 4, 5, 4, 5)):
        for c in range(count):
            lines.append(f"{c + 0.5 + (0.5 if count == 4 else 0.0)},{0.5 + r * math.sqrt(3) / 2},0.5")
    return "\n".join(lines) + "\n"


def merge(a: dict, b: dict) -> dict:
    out = copy.deepcopy(a)
    for k, v in b.items():
        out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) and v else copy.deepcopy(v)
    return out


def n_of(cfg: dict) -> int:
    s = cfg.get("scene", {})
    if "lattice" in s:
        return s["lattice"]["rows"] * s["lattice"]["columns"]
    return N_PAPER if "disks" in s else sum(s.get("rows", (5, 4, 5, 4, 5)))


def first_objective(cfg: dict, **keys) -> dict:
    """``cfg`` with its first objective's keys replaced (a force objective where it has none)."""
    cfg = copy.deepcopy(cfg)
    objectives = cfg.setdefault("objectives", [])
    if not objectives:
        objectives.append({"name": "F", "kind": "force", "particles": [1]})
    objectives[0] = {k: v for k, v in {**objectives[0], **keys}.items() if v is not None}
    return cfg


# ---------------------------------------------------------------------------------------------
# the commands that take a config, each with the arguments of a small run

@dataclass(frozen=True)
class Command:
    name: str
    args: Callable[[str, dict, Path, Path], list[str]]   # (config, its dict, a folder, the inputs)
    needs: Callable[[dict], dict] = lambda cfg: cfg      # what the command needs in every config
    files: tuple = ()                                     # outputs whose text counts as output too
    slow: bool = False


def _objectives(kinds=("force",)):
    def add(cfg: dict) -> dict:
        cfg = copy.deepcopy(cfg)
        cfg.setdefault("afpo", AFPO)
        if cfg.get("objectives"):
            return cfg
        scene = cfg.get("scene", {})
        if "lattice" in scene:
            cfg["objectives"] = [{"name": "g", "kind": "gate", "truth": "NAND", "omega": 10}]
        elif "friction" in scene:
            cfg["objectives"] = [{"name": "S", "kind": "slope", "particles": [1], "loads": [0.01, 0.03]}]
        else:
            cfg["objectives"] = [{"name": "F", "kind": "force", "particles": [1]}]
        return cfg
    return add


def _switch_needs(cfg: dict) -> dict:
    """A search big enough, and a start and weights such, that the plan heats (the start, all
    stiff, is the weakest force here)."""
    cfg = copy.deepcopy(cfg)
    cfg.setdefault("afpo", {"population": 6, "generations": 3, "seed": 1})
    cfg.setdefault("switch", {"weights": [0.0, 1.0]})
    cfg = _objectives()(cfg)
    if not any(o.get("kind") == "flips" for o in cfg["objectives"]):
        cfg["objectives"].append({"name": "flips", "kind": "flips", "start": "1" * n_of(cfg)})
    return cfg


def _gradient_needs(cfg: dict) -> dict:
    cfg = _objectives()(cfg)
    cfg.setdefault("gradient", {}).setdefault("evaluations", 10)
    return cfg


def _enumerate_needs(cfg: dict) -> dict:
    cfg = _objectives()(cfg)
    scene = cfg.setdefault("scene", {})
    if not {"disks", "lattice"} & set(scene):
        # 2^7 patterns, mirror pairs once; a friction scene's enumeration ramps every one of its 2^n
        # in md, so its scene is smaller: 2^5 (each friction key's outcome is the same as on 3, 2, 3)
        scene.setdefault("rows", [3, 2] if "friction" in scene else [3, 2, 3])
    return cfg


def _fit_friction_needs(cfg: dict) -> dict:
    """A ramp that reaches the measured points (above 4 N): the fit compares nothing below."""
    cfg = copy.deepcopy(cfg)
    if cfg.get("scene", {}).get("load") == FRICTION_SCENE["load"]:
        cfg["scene"]["load"] = {"start": 0.05, "stop": 0.2, "count": 4}
    return cfg


def _g(cfg):
    return genome(n_of(cfg))


def _design(cfg) -> list[str]:
    """A design of a static gate config: --stiffness and --expansion where they are genes."""
    n = n_of(cfg)
    design = cfg.get("design", {})
    fixed = {int(p): g for p, g in design.get("particles", {}).items()}
    out = []
    for flag, key, value in (("--stiffness", "stiffness", 5.0), ("--expansion", "expansion", 0.02)):
        if isinstance(design.get(key), dict):
            values = [fixed.get(p, {}).get(key, value) for p in range(1, n + 1)]
            out += [flag, " ".join(f"{v:g}" for v in values)]
    return out


COMMANDS = [
    Command("simulate", lambda p, c, t, i: ["simulate", p, *(_design(c) if "inputs" in c else ["--genome", _g(c)]),
                                         "--json"]),
    Command("evolve", lambda p, c, t, i: ["evolve", p, "--json"], _objectives()),
    Command("evolve --algorithm gradient", lambda p, c, t, i: ["evolve", p, "--algorithm", "gradient", "--json"],
            _gradient_needs),
    Command("random-search", lambda p, c, t, i: ["random-search", p, "--n", "2", "--json"], _objectives()),
    Command("enumerate", lambda p, c, t, i: ["enumerate", p, "--json"], _enumerate_needs),
    Command("sensitivity", lambda p, c, t, i: ["sensitivity", p, "--genome", _g(c), "--json"]),
    Command("export", lambda p, c, t, i: ["export", p, "--genome", _g(c), "--vtk", str(t / "x.vtp"), "--overwrite",
                                       "--json"], files=("x.vtp",)),
    Command("thermal", lambda p, c, t, i: ["thermal", p, "--genome", _g(c), "--json"]),
    Command("switch", lambda p, c, t, i: ["switch", p, "--json"], _switch_needs),
    Command("vibrate", lambda p, c, t, i: ["vibrate", p, "--stiffness", " ".join(["5"] * n_of(c)), "--inputs", "30,3",
                                        "--json"]),
    Command("bench", lambda p, c, t, i: ["bench", p, "--n", "2", "--no-scaling", "--json"]),
    Command("compare --config", lambda p, c, t, i: ["compare", "--experiments", str(EXPERIMENTS), "--config", p,
                                                 "--json"] + ([] if "friction" in c["scene"] else ["--no-sweep"])),
    Command("fit-thermal", lambda p, c, t, i: ["fit-thermal", str(i / "heat.csv"), "--config", p, "--genome",
                                            _g(c), "--json"], slow=True),
    # two frames, so that the second may start from the first's fit (photo.warm_start)
    Command("fit-photo", lambda p, c, t, i: ["fit-photo", str(i / "boundary.png"), str(i / "boundary.png"),
                                             "--config", p, "--json"],
            lambda c: merge(BASES["photo"], c), slow=True),
    Command("fit-friction", lambda p, c, t, i: ["fit-friction", p, "--experiments", str(EXPERIMENTS), "--json"],
            _fit_friction_needs, slow=True),
]
BY_NAME = {c.name: c for c in COMMANDS}

# ---------------------------------------------------------------------------------------------
# the keys: (key, base, the config before, the config after); `users` names the commands of a
# purpose section's key (None: a key of the state, tried on every command)

NEWTONS = ("simulate", "compare --config", "fit-friction")
MILLIMETRES = NEWTONS + ("thermal", "fit-thermal", "switch")    # the heat model's particle diameter
OBJECTIVES = ("simulate", "evolve", "random-search", "enumerate", "sensitivity", "switch")
SEARCHES = ("evolve", "random-search", "enumerate", "switch")
GATES = ("evolve", "random-search")
GATE_SEARCHES = ("evolve", "evolve --algorithm gradient", "random-search")
HEAT = ("thermal", "fit-thermal", "switch")
HOLDING = ("thermal", "switch")     # what holds a pattern; fit-thermal fits the model's dynamics


@dataclass(frozen=True)
class Case:
    key: str
    base: str
    after: Callable[[dict], dict] | dict
    before: Callable[[dict], dict] | dict = field(default_factory=dict)
    users: tuple | None = None

    def config(self, which: str, needs: Callable[[dict], dict]) -> dict:
        cfg = needs(copy.deepcopy(BASES[self.base]))
        for change in ([self.before] if which == "before" else [self.before, self.after]):
            cfg = change(cfg) if callable(change) else merge(cfg, change)
        return needs(cfg)


def _scene(**keys) -> dict:
    return {"scene": keys}


def _points(cfg: dict) -> dict:
    return merge(cfg, {"load_cases": [{"name": "a", "points": {str(n_of(cfg)): [0.0, -0.005]}}]})


def _yaml_keys(cfg: dict) -> dict:
    # YAML keys of `points` and `fixed` are particle numbers
    return json.loads(json.dumps(cfg))


CASES = [
    # scene: the lattice, its loads and draws
    Case("scene.rows", "paper", lambda c: merge(c, _scene(rows=[4, 5, 5, 4, 5] if n_of(c) == 23 else [2, 3, 3]))),
    Case("scene.k_ratio", "paper", _scene(k_ratio=2.0)),
    Case("scene.load", "paper", _scene(load=0.02)),
    Case("scene.load", "friction", _scene(load={"start": 0.01, "stop": 0.04, "count": 3})),
    Case("scene.units.k_soft_MPa", "paper", _scene(units={"k_soft_MPa": 0.5}), users=NEWTONS),
    Case("scene.units.diameter_mm", "paper", _scene(units={"diameter_mm": 10.0}), users=MILLIMETRES),
    # a composed box's forces in newtons under a spring law (docs/scenes.md)
    Case("scene.units.k_soft_N_per_m", "box", _scene(contact="harmonic", units={"k_soft_N_per_m": 2000.0}),
         before=_scene(contact="harmonic", units={"k_soft_N_per_m": 1000.0}), users=("simulate",)),
    Case("scene.polydispersity", "paper", _scene(polydispersity=0.05)),
    Case("scene.seed", "poly", _scene(seed=3)),
    Case("scene.top_wall_mass", "paper", _scene(top_wall_mass=2.0)),
    Case("scene.top_wall_mass", "friction", _scene(top_wall_mass=2.0)),
    Case("scene.vacancies", "paper", lambda c: merge(c, _scene(vacancies=[n_of(c)]))),
    # friction
    Case("scene.friction", "paper", {"scene": FRICTION_SCENE, "solver": FRICTION_SOLVER}),
    Case("scene.friction.mu", "friction", _scene(friction={"mu": 0.1})),
    Case("scene.friction.mu_wall", "friction", _scene(friction={"mu_wall": 0.1})),
    Case("scene.friction.tangential", "friction", _scene(friction={"tangential": "linear_history"})),
    Case("scene.friction.kt_ratio", "friction", _scene(friction={"kt_ratio": 0.5})),
    Case("scene.ensemble", "friction", _scene(polydispersity=0.02, ensemble={"size": 2}),
         before=_scene(polydispersity=0.02)),
    Case("scene.ensemble.size", "ensemble", _scene(ensemble={"size": 3})),
    Case("scene.ramp_steps", "friction", _scene(ramp_steps=30)),
    Case("scene.ramp_solver", "friction", _scene(ramp_solver="quasistatic")),
    # a scene from a file of disks
    Case("scene.disks", "paper", _scene(disks="lattice.csv")),
    Case("scene.width", "disks", _scene(width=5.2)),
    # the vibration scene
    Case("scene.lattice", "paper", lambda c: merge(c, BASES["vibration"])),
    Case("scene.lattice.rows", "vibration", _scene(lattice={"rows": 6})),
    Case("scene.lattice.columns", "vibration", _scene(lattice={"columns": 7})),
    Case("scene.lattice.spacing", "vibration", _scene(lattice={"spacing": 0.12})),
    Case("scene.boundary.x", "vibration", _scene(boundary={"x": "walls"})),
    Case("scene.boundary.top", "vibration", _scene(boundary={"top": "load"})),
    Case("scene.contact", "vibration", _scene(contact="hertz")),
    Case("scene.pair_stiffness", "vibration", _scene(pair_stiffness="series")),
    Case("scene.pair_stiffness", "paper", _scene(pair_stiffness="equal_same")),
    Case("scene.compression", "vibration", _scene(compression=0.05)),
    # the composed scene: a box of fixed size, other laws (docs/scenes.md)
    Case("scene.boundary.top", "paper", _scene(boundary={"top": "fixed", "compression": 0.02})),
    Case("scene.boundary.height", "box", _scene(boundary={"top": "fixed", "compression": None, "height": 4.4})),
    Case("scene.boundary.compression", "box", _scene(boundary={"compression": 0.03})),
    Case("scene.boundary.side_compression", "box", _scene(boundary={"side_compression": 0.01})),
    Case("scene.contact", "paper", _scene(contact="linear")),
    Case("scene.contact", "gate", _scene(contact="harmonic")),
    # equal_same differs from series only between equal stiffnesses: a design of one k
    Case("scene.pair_stiffness", "gate", _scene(pair_stiffness="equal_same"), before={"design": {"stiffness": 5.0}}),
    Case("scene.boundary.x", "disks", _scene(boundary={"x": "periodic"})),
    # a static gate's design and inputs (docs/gates.md)
    Case("design.stiffness", "gate", {"design": {"stiffness": {"min": 1.0, "max": 6.0}}}, users=GATE_SEARCHES),
    Case("design.stiffness", "gate", {"design": {"stiffness": 4.0}}, users=("simulate",)),
    Case("design.expansion", "gate", {"design": {"expansion": {"min": 0.0, "max": 0.02}}}, users=GATE_SEARCHES),
    Case("design.particles", "gate", {"design": {"particles": {"1": {"stiffness": 5.0}}}}, users=GATE_SEARCHES),
    Case("design.particles.stiffness", "gate", {"design": {"particles": {"1": {"stiffness": 4.0}}}},
         before={"design": {"particles": {"1": {"stiffness": 5.0}}}}, users=("simulate",)),
    Case("design.particles.expansion", "gate", {"design": {"particles": {"1": {"expansion": 0.03}}}},
         before={"design": {"particles": {"1": {"expansion": 0.02}}}}, users=("simulate",)),
    Case("inputs", "gate", {"inputs": {"particles": [8, 9]}}),
    Case("inputs.particles", "gate", {"inputs": {"particles": [9, 10]}}),
    Case("inputs.encoding", "gate", {"inputs": {"encoding": "stiffness", "off": 0.5, "on": 10.0}}),
    Case("inputs.off", "gate", {"inputs": {"off": 0.01}}),
    Case("inputs.on", "gate", {"inputs": {"on": 0.03}}),
    Case("objectives.truth", "gate", lambda c: first_objective(c, truth="XOR")),
    Case("objectives.measure", "gate", lambda c: first_objective(c, measure="margin")),
    Case("objectives.output", "gate", lambda c: first_objective(c, output={"contact": [2, 5]})),
    Case("objectives.output.particle", "gate", lambda c: first_objective(c, output={"particle": 1})),
    Case("objectives.output.wall", "gate", lambda c: first_objective(c, output={"particle": 1, "wall": "left"}),
         lambda c: first_objective(c, output={"particle": 1})),
    Case("objectives.output.contact", "gate", lambda c: first_objective(c, output={"contact": [2, 6]}),
         lambda c: first_objective(c, output={"contact": [2, 5]})),
    # the paper's keys in the vibration scene
    Case("scene.k_ratio", "vibration", _scene(k_ratio=2.0)),
    Case("scene.vacancies", "vibration", _scene(vacancies=[1])),
    # solver
    Case("solver.method", "paper", {"solver": {"method": "fire"}}),
    Case("solver.method", "friction", {"solver": {"method": "fire"}}),
    Case("solver.tol", "paper", {"solver": {"tol": 1e-4}}),
    Case("solver.tol", "friction", {"solver": {"tol": 1e-5}}),
    Case("solver.tol", "vibration", {"solver": {"tol": 1e-8}}),
    Case("solver.max_steps", "paper", {"solver": {"max_steps": 30}}),
    Case("solver.max_steps", "friction", {"solver": {"max_steps": 30}}),
    Case("solver.max_newton", "paper", {"solver": {"max_newton": 1}}),
    Case("solver.max_newton", "friction", {"solver": {"max_newton": 1}}),
    Case("solver.probe", "paper", {"solver": {"probe": False}}),
    Case("solver.probe", "friction", {"solver": {"probe": False}}),
    Case("solver.threads", "paper", {"solver": {"threads": 1}}),
    Case("solver.threads", "friction", {"solver": {"threads": 1}}),
    # load cases
    Case("load_cases", "paper", _points),
    Case("load_cases", "friction", _points),
    Case("load_cases.name", "paper", {"load_cases": [{"name": "b"}]}, before={"load_cases": [{"name": "a"}]}),
    Case("load_cases.top", "paper", {"load_cases": [{"name": "a", "top": 0.02}]},
         before={"load_cases": [{"name": "a"}]}),
    Case("load_cases.points", "paper", _points, before={"load_cases": [{"name": "a"}]}),
    # objectives (their kinds' keys on the first objective)
    Case("objectives", "paper", {"objectives": [{"name": "F", "kind": "force", "particles": [2]},
                                                {"name": "C", "kind": "contact", "particles": [12]}]},
         users=OBJECTIVES),
    Case("objectives.name", "paper", lambda c: first_objective(c, name="G"), first_objective, OBJECTIVES),
    Case("objectives.kind", "paper", lambda c: first_objective(c, kind="contact"), first_objective, OBJECTIVES),
    Case("objectives.particles", "paper", lambda c: first_objective(c, particles=[2]), first_objective, OBJECTIVES),
    Case("objectives.wall", "paper", lambda c: first_objective(c, wall="left"), first_objective, OBJECTIVES),
    Case("objectives.measure", "paper", lambda c: first_objective(c, measure="sum"),
         lambda c: first_objective(c, kind="contact"), OBJECTIVES),
    Case("objectives.of", "paper", lambda c: first_objective(c, of="stiff"),
         lambda c: first_objective(c, name="n", kind="count", particles=None), OBJECTIVES),
    Case("objectives.start", "paper", lambda c: first_objective(c, start="1" * n_of(c)),
         lambda c: first_objective(c, name="fl", kind="flips", particles=None, start="0" * n_of(c)), OBJECTIVES),
    Case("objectives.case", "paper", lambda c: first_objective(c, case="b"),
         lambda c: first_objective(merge(c, {"load_cases": [{"name": "a"}, {"name": "b", "top": 0.02}]}), case="a"),
         OBJECTIVES),
    # a value's sense matters where values are compared: in a search
    Case("objectives.sense", "paper", lambda c: first_objective(c, sense="min"), first_objective, SEARCHES),
    Case("objectives.loads", "friction", lambda c: first_objective(c, loads=[0.02, 0.03]),
         lambda c: first_objective(c, name="S", kind="slope", particles=[1], loads=[0.01, 0.03]),
         OBJECTIVES),
    Case("objectives.over", "ensemble", lambda c: first_objective(c, over="worst"),
         lambda c: first_objective(c, name="S", kind="slope", particles=[1], loads=[0.01, 0.03]), OBJECTIVES),
    # gate objectives
    Case("objectives.truth", "vibration", lambda c: first_objective(c, truth="AND"),
         lambda c: first_objective(c, name="g", kind="gate", particles=None, truth="NAND", omega=10), GATES),
    Case("objectives.omega", "vibration", lambda c: first_objective(c, omega=12),
         lambda c: first_objective(c, name="g", kind="gate", particles=None, truth="NAND", omega=10), GATES),
    Case("objectives.output", "vibration", lambda c: first_objective(c, output=27),
         lambda c: first_objective(c, name="g", kind="gate", particles=None, truth="NAND", omega=10), GATES),
    Case("objectives.measure", "vibration", lambda c: first_objective(c, measure="mean"),
         lambda c: first_objective(c, name="g", kind="gate", particles=None, truth="NAND", omega=10), GATES),
    Case("objectives.round", "vibration", lambda c: first_objective(c, round=1),
         lambda c: first_objective(c, name="g", kind="gate", particles=None, truth="NAND", omega=10), GATES),
    # constraints
    Case("constraints.fixed", "paper", {"constraints": {"fixed": {"1": "stiff"}}}, users=SEARCHES + ("simulate",)),
    Case("constraints.bounds", "paper", {"constraints": {"bounds": [{"kind": "count", "of": "soft", "max": 8}]}},
         users=SEARCHES + ("simulate",)),
    Case("constraints.bounds.max", "paper", {"constraints": {"bounds": [{"kind": "count", "max": 6}]}},
         before={"constraints": {"bounds": [{"kind": "count", "max": 20}]}}, users=SEARCHES + ("simulate",)),
    Case("constraints.bounds.min", "paper", {"constraints": {"bounds": [{"kind": "count", "min": 12}]}},
         before={"constraints": {"bounds": [{"kind": "count", "min": 1}]}}, users=SEARCHES + ("simulate",)),
    Case("constraints.bounds.kind", "paper", {"constraints": {"bounds": [{"kind": "count", "of": "soft", "max": 0}]}},
         before={"constraints": {"bounds": [{"kind": "contact", "particles": [12], "max": 10.0}]}},
         users=SEARCHES + ("simulate",)),
    Case("constraints.thermal", "paper", {"constraints": {"thermal": True}}, users=SEARCHES + ("simulate",)),
    # afpo, gradient, switch, executor
    Case("afpo.population", "paper", {"afpo": {"population": 5}}, users=("evolve", "switch")),
    Case("afpo.generations", "paper", {"afpo": {"generations": 2}}, users=("evolve", "switch")),
    Case("afpo.mutation_rate", "paper", {"afpo": {"mutation_rate": 0.5}}, before={"afpo": {"generations": 2}},
         users=("evolve", "switch")),
    Case("afpo.seed", "paper", {"afpo": {"seed": 2}}, users=("evolve", "switch", "random-search")),
    Case("afpo.include_start", "paper", {"afpo": {"include_start": False}},
         before=lambda c: merge(c, {"objectives": [{"name": "F", "kind": "force", "particles": [1]},
                                                   {"name": "fl", "kind": "flips", "start": "C*"}]}),
         users=("evolve", "switch")),
    Case("gradient.evaluations", "paper", {"gradient": {"evaluations": 6}}, users=("evolve --algorithm gradient",)),
    # a run long enough to run out of candidates, and then to kick
    Case("gradient.candidates", "paper", {"gradient": {"candidates": 1}}, before={"gradient": {"evaluations": 30}},
         users=("evolve --algorithm gradient",)),
    Case("gradient.kick", "paper", {"gradient": {"kick": 5}},
         before={"gradient": {"evaluations": 30, "candidates": 1}}, users=("evolve --algorithm gradient",)),
    Case("gradient.start", "paper", {"gradient": {"start": "soft"}}, users=("evolve --algorithm gradient",)),
    Case("switch.weights", "paper", {"switch": {"weights": [1.0, 0.0]}}, users=("switch",)),
    Case("switch.normalize", "paper", {"switch": {"normalize": "minmax"}}, users=("switch",)),
    Case("protocol.in_place_from", "paper", {"protocol": {"in_place_from": "C*"}}, users=("evolve", "random-search")),
    Case("protocol.steps", "paper", {"protocol": {"steps": 5}}, before={"protocol": {"in_place_from": "C*"}},
         users=("evolve", "random-search")),
    Case("switch.modulus", "paper", {"switch": {"modulus": [[0.0, 3.0], [0.5, 1.2], [1.0, 1.0]]}}, users=("switch",)),
    Case("executor.kind", "paper", {"executor": {"kind": "dask"}}, users=()),
    Case("executor.address", "paper", {"executor": {"address": "tcp://127.0.0.1:9"}}, users=()),
    # response
    Case("response.source", "vibration", {"response": {"source": 5}}, users=("vibrate",) + GATES),
    Case("response.output", "vibration", {"response": {"output": 27}}, users=("vibrate",)),
    Case("response.amplitude", "vibration", {"response": {"amplitude": 0.01}}, before={"response": {"method": "md"}},
         users=()),
    Case("response.drag", "vibration", {"response": {"drag": 2.0}}, users=("vibrate",) + GATES),
    Case("response.omega", "vibration", {"response": {"omega": 12}}, users=("vibrate",)),
    Case("response.method", "vibration", {"response": {"method": "verlet"}}, users=("vibrate",) + GATES),
    # the heat model
    Case("thermal.margin_C", "paper", {"thermal": {"margin_C": 3.0}}, users=HOLDING),
    Case("thermal.heater_max_W", "paper", {"thermal": {"heater_max_W": 6.0}}, users=HOLDING),
    *[Case(f"thermal.{k}", "paper", {"thermal": {k: v}}, users=HEAT) for k, v in {
        "ambient_C": 20.0, "melt_C": 60.0, "calibration_W": 3.0,
        "calibration_C": 66.0, "loss_W_per_K": 0.06, "thickness_mm": 5.0, "core_diameter_mm": 7.0,
        "core_thickness_mm": 3.0, "heat_capacity_J_per_K": 1.5, "latent_J": 50.0,
        "shell_conductivity_W_per_mK": 0.3, "contact_scale": 2.0, "walls": False}.items()],
    Case("thermal.conductance", "paper", {"thermal": {"conductance": "constant", "contact_W_per_K": 0.01}},
         users=HEAT),
    Case("thermal.contact_W_per_K", "paper", {"thermal": {"contact_W_per_K": 0.02}},
         before={"thermal": {"conductance": "constant", "contact_W_per_K": 0.01}}, users=HEAT),
    Case("thermal", "paper", {"objectives": [{"name": "F", "kind": "force", "particles": [1]},
                                             {"name": "P", "kind": "power"}], "thermal": {"melt_C": 60.0}},
         before={"objectives": [{"name": "F", "kind": "force", "particles": [1]}, {"name": "P", "kind": "power"}]},
         users=("simulate",)),
    # the photoelastic fit
    *[Case(f"photo.{k}", "photo", {"photo": {k: v}}, users=("fit-photo",)) for k, v in {
        "contacts": [80, 190, 300, 410, 520], "surface_row": 11.0, "input_force_N": 5.0, "channel": "red",
        "fit_angles": True, "fit_positions": False, "fit_intensity": False,
        "depth_px": 60.0, "mask_radius_px": 6.0, "min_fringe_period_px": 6.0, "f_max_px": 150.0,
        "position_range_px": 2.0, "warm_start": False}.items()],
    Case("photo.i0", "photo", {"photo": {"i0": 0.5}}, before={"photo": {"fit_intensity": False}},
         users=("fit-photo",)),
    Case("photo.background", "photo", {"photo": {"background": 0.1}}, before={"photo": {"fit_intensity": False}},
         users=("fit-photo",)),
]

# (command or None for every command, key, base or None for every base) whose effect the output
# cannot show here, with why
NOT_VISIBLE = {
    (None, "solver.threads", "paper"): "numba's thread count: the same values, sooner",
    (None, "executor.kind", None): "where the batches run: the same values wherever (tests/test_dask.py runs a "
                                   "cluster)",
    (None, "executor.address", None): "where the batches run (tests/test_dask.py)",
    (None, "response.amplitude", None): "md's drive amplitude, and an md run is too long for this file",
    (None, "load_cases.name", None): "a single case's name, a label the command does not print",
    (None, "solver.probe", "paper"): "the second opinion changes a state only where it and FIRE disagree "
                                     "(tests/test_basins.py); simulate and sensitivity say whether it found another",
    ("evolve --algorithm gradient", "scene.top_wall_mass", None): "the wall's mass shapes the path, not these "
                                                                  "patterns' equilibria (simulate shows the path)",
    ("sensitivity", "objectives.of", None): "a count's derivative is 0 whatever it counts; sensitivity says so",
    ("sensitivity", "objectives.start", None): "a flip count's derivative is 0 whatever its start; sensitivity "
                                               "says so",
    ("switch", "constraints.thermal", None): "the search honours it (evolve's front is feasible); this plan, a few "
                                             "soft particles, is holdable either way",
}
# (command, key) not run here, with why
SKIPPED = {
    ("fit-thermal", "thermal.conductance"): "fit-thermal with conductance: constant runs for minutes (reported)",
    ("fit-thermal", "thermal.contact_W_per_K"): "needs conductance: constant (above)",
}
# (command, key, base) that a command still ignores, with the fix it needs: for their owners to
# make (kept here so that everything else is checked; a listed gap that is fixed fails the test)
KNOWN_GAPS: dict = {}


# ---------------------------------------------------------------------------------------------


def _normalise(obj, volatile: set, path=""):
    if isinstance(obj, dict):
        return {k: _normalise(v, volatile, f"{path}.{k}") for k, v in obj.items() if f"{path}.{k}" not in volatile}
    if isinstance(obj, list):
        return [_normalise(v, volatile, f"{path}[]") for v in obj]
    return obj


def _differing(a, b, path="") -> set:
    """The paths at which two JSON values differ (lists by position)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = set()
        for k in set(a) | set(b):
            out |= _differing(a.get(k), b.get(k), f"{path}.{k}") if k in a and k in b else {f"{path}.{k}"}
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return set().union(*(_differing(x, y, f"{path}[]") for x, y in zip(a, b))) if a else set()
    return set() if a == b else {path}


@dataclass
class Run:
    rc: int
    out: object
    err: str


class Runner:
    def __init__(self, folder: Path, inputs: Path, capsys):
        self.folder, self.inputs, self.capsys, self.cache, self.volatile = folder, inputs, capsys, {}, {}
        self.runs = 0
        (folder / "lattice.csv").write_text(lattice_disks())

    def run(self, command: Command, cfg: dict) -> Run:
        text = yaml.safe_dump(_yaml_keys(cfg), sort_keys=False)
        key = (command.name, text)
        if key not in self.cache:
            self.cache[key] = self._run(command, cfg, text)
        return self.cache[key]

    def _run(self, command: Command, cfg: dict, text: str) -> Run:
        self.runs += 1
        path = self.folder / f"c{self.runs}.yaml"
        path.write_text(text)
        work = self.folder / f"w{self.runs}"
        work.mkdir()
        self.capsys.readouterr()
        t0 = time.perf_counter()
        try:
            rc = run_cli(command.args(str(path), cfg, work, self.inputs))
        except Exception as exc:   # noqa: BLE001 - a crash is an outcome to report, with the key
            rc = f"{type(exc).__name__}: {exc}"
        captured = self.capsys.readouterr()
        if os.environ.get("GRANFORCE_KEYS_LOG"):
            with open(os.environ["GRANFORCE_KEYS_LOG"], "a") as log:
                log.write(f"{time.perf_counter() - t0:8.2f} s  rc {rc}  {command.name}  {path.name}  "
                          f"{captured.err.strip()[:200]!r}\n")
        out = None
        if rc == 0:
            out = {"json": json.loads(captured.out), **{f: (work / f).read_text() for f in command.files}}
        return Run(rc, out, captured.err.strip())

    def outcome(self, command: Command, case: Case) -> tuple[str, str]:
        """('used' | 'refused' | 'ignored' | 'moot', detail)."""
        base = self.run(command, case.config("before", command.needs))
        if base.rc == 2:
            return "moot", f"the case itself is refused: {base.err}"
        if base.rc != 0:
            return "crashed", f"without the change: {base.rc}: {base.err[-300:]}"
        after = self.run(command, case.config("after", command.needs))
        if after.rc == 2:
            if len(after.err.splitlines()) != 1:
                return "bad refusal", after.err
            named = any(re.search(rf"\b{re.escape(p)}\b", after.err) for p in case.key.split("."))
            # a refusal that does not name the key refuses what the key did (a solve that no longer
            # converges, a scene the packings do not fit): the key was used
            return ("refused" if named else "used"), after.err
        if after.rc != 0:
            return "crashed", f"{after.rc}: {after.err[-300:]}"
        volatile = self._volatile(command, case)
        a, b = (_normalise(r.out, volatile) for r in (base, after))
        return ("used", "") if a != b else ("ignored", "the same output")

    def _volatile(self, command: Command, case: Case) -> set:
        """The paths of the output that differ between two runs of the same config (timings), found
        once a base."""
        if case.base not in self.volatile:
            cfg = command.needs(copy.deepcopy(BASES[case.base]))
            first = self.run(command, cfg)
            if first.rc != 0:   # the base alone is refused: the case's own config then
                cfg = case.config("before", command.needs)
                first = self.run(command, cfg)
            again = self._run(command, cfg, yaml.safe_dump(_yaml_keys(cfg), sort_keys=False))
            self.volatile[case.base] = _differing(first.out, again.out)
        return self.volatile[case.base]


def _cases_for(command: Command) -> list[Case]:
    return [c for c in CASES if c.users is None or command.name in c.users]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A temperature log (thermal --heat) and a photoelastic image (photo-synth) for the fits."""
    folder = tmp_path_factory.mktemp("inputs")
    assert run_cli(["thermal", str(ROOT / "configs" / "feasibility.yaml"), "--genome", "C*", "--heat", "12",
                    "--power", "3", "--seconds", "60", "--log", str(folder / "heat.csv"), "--json"]) == 0
    assert run_cli(["photo-synth", str(folder / "boundary.png"), "--forces", "1,2,3,2,1", "--noise", "0.01",
                    "--rgb", "--json"]) == 0
    return folder


def _check(command: Command, inputs, capsys, keys: tuple = ()):
    work = inputs / (command.name.replace(" ", "_").replace("-", "_") + ("_some" if keys else ""))
    work.mkdir()
    capsys.readouterr()
    runner = Runner(work, inputs, capsys)
    wrong = []
    for case in _cases_for(command):
        if keys and (case.key, case.base) not in keys:
            continue
        if (command.name, case.key) in SKIPPED:
            continue
        what, detail = runner.outcome(command, case)
        gap = KNOWN_GAPS.get((command.name, case.key, case.base))
        if what in ("used", "refused", "moot"):
            if gap:
                wrong.append(f"{case.key} on {case.base}: {what}, but listed in KNOWN_GAPS ({gap}); remove it there")
            continue
        hidden = {(c, case.key, b) for c in (None, command.name) for b in (None, case.base)} & set(NOT_VISIBLE)
        if what == "ignored" and hidden or what in ("ignored", "crashed") and gap:
            continue
        wrong.append(f"{case.key} on {case.base}: {what}: {detail}")
    assert not wrong, f"{command.name}:\n  " + "\n  ".join(wrong)


@pytest.mark.parametrize("name", [c.name for c in COMMANDS if not c.slow])
def test_every_key_is_used_or_refused(name, inputs, capsys):
    _check(BY_NAME[name], inputs, capsys)


@pytest.mark.slow
@pytest.mark.parametrize("name", [c.name for c in COMMANDS if c.slow])
def test_every_key_is_used_or_refused_slow(name, inputs, capsys):
    _check(BY_NAME[name], inputs, capsys)


# the slow commands' fast siblings: a key of the state, one of their own section and a refusal
SOME_KEYS = {
    "fit-thermal": (("scene.k_ratio", "paper"), ("thermal.contact_scale", "paper"), ("scene.friction", "paper"),
                    ("scene.pair_stiffness", "paper")),
    "fit-photo": (("photo.contacts", "photo"), ("photo.channel", "photo"), ("scene.k_ratio", "paper")),
}


# fit-friction's fit takes seconds a run: its refusal of a frictionless scene is
# tests/test_friction_compare.py's
@pytest.mark.parametrize("name", sorted(SOME_KEYS))
def test_some_keys_are_used_or_refused(name, inputs, capsys):
    assert set(SOME_KEYS) == {c.name for c in COMMANDS if c.slow} - {"fit-friction"}
    _check(BY_NAME[name], inputs, capsys, SOME_KEYS[name])


# ---------------------------------------------------------------------------------------------
# every key: the schema's, the page's, and a case of each

# a bound is written as an objective is (docs/config.md, constraints): its quantity's keys are
# the objectives' code (granforce.config.build's _quantity_spec), tried there
BOUND_AS_OBJECTIVE = ("particles", "wall", "measure", "of", "start", "case", "loads", "over")


def schema_keys() -> set:
    """Every key of the schema, dotted, without list indices (objectives.particles)."""
    from pydantic import BaseModel

    from granforce.config.schema import Config, GateObjective, Objective, StaticGateObjective

    def walk(model, prefix) -> set:
        out = set()
        for name, f in model.model_fields.items():
            key = f"{prefix}{name}"
            out.add(key)
            for sub in _models(f.annotation):
                out |= walk(sub, key + ".")
        return out

    def _models(annotation) -> list:
        import typing

        args = typing.get_args(annotation)
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            return [annotation]
        found = [m for a in args for m in _models(a)]
        # scene.load's {start, stop, count} and a gene's {min, max} are the value of one key, not a section
        return [m for m in found if m.__name__ != "LoadSweep" and not m.__name__.endswith("Bounds")]

    keys = walk(Config, "")
    keys |= {f"objectives.{k}" for k in list(Objective.model_fields) + list(GateObjective.model_fields)
             + list(StaticGateObjective.model_fields)}
    return keys


def documented_keys() -> dict:
    """{section: the keys its tables' first column names} of docs/config.md."""
    out, section = {}, None
    for line in (ROOT / "docs" / "config.md").read_text().splitlines():
        head = re.match(r"## `(\w+):`", line)
        if head:
            section = head.group(1)
        elif line.startswith("## "):
            section = None
        elif section and line.startswith("| `"):
            first = line.split("|")[1]
            out.setdefault(section, set()).update(re.findall(r"`(\w+)`", first))
    return out


def test_every_key_of_the_schema_is_documented_and_every_documented_key_exists():
    keys = schema_keys()
    docs = documented_keys()
    top = {k.split(".")[0] for k in keys}
    assert set(docs) == top
    for section, names in docs.items():
        have = {k.split(".")[1] for k in keys if k.startswith(section + ".") and k.count(".") >= 1}
        # a section's own keys; nested ones (units.k_soft_MPa, friction.mu) are told in their row
        own = {k.split(".")[1] for k in keys if k.startswith(section + ".") and k.count(".") == 1}
        assert names <= have, f"{section}: documented but not in the schema: {sorted(names - have)}"
        assert own <= names, f"{section}: in the schema but not documented: {sorted(own - names)}"


def test_every_key_has_a_case():
    """Every key that holds a value (not a section of keys) is tried by a case above."""
    keys = schema_keys()
    tried = {c.key for c in CASES}
    missing = set()
    for key in keys:
        parts = key.split(".")
        if key in tried or any(k.startswith(key + ".") for k in keys):
            continue
        if parts[:2] == ["constraints", "bounds"] and len(parts) == 3 and parts[2] in BOUND_AS_OBJECTIVE:
            continue
        missing.add(key)
    assert not missing, f"keys no case tries: {sorted(missing)}"


# ---------------------------------------------------------------------------------------------
# the defects of the issue, each on its own

def _write(tmp_path, text: str, name="c.yaml") -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


SMALL_FRICTION = ("scene:\n  rows: [3, 2, 3]\n  load: {start: 0.01, stop: 0.03, count: 3}\n  ramp_steps: 50\n"
                  "  friction: {mu: 0.3}\n  polydispersity: 0.02\nsolver: {method: md, tol: 1.0e-6}\n"
                  "objectives:\n  - {name: S, kind: slope, particles: [2], loads: [0.01, 0.03]}\n")


def test_simulate_runs_the_ramp_on_every_draw_of_the_ensemble(tmp_path, capsys):
    """scene.ensemble {size: 3} was the same JSON as none: now every draw's ramp, their spread and
    the objectives over them; the first draw is the scene without the ensemble, whose single
    ramp reports its objectives as that draw's."""
    one = _write(tmp_path, SMALL_FRICTION, "one.yaml")
    ens = _write(tmp_path, SMALL_FRICTION.replace("polydispersity: 0.02\n",
                                                  "polydispersity: 0.02\n  ensemble: {size: 3}\n"), "ens.yaml")
    assert run_cli(["simulate", one, "--genome", "00000000", "--json"]) == 0
    alone = json.loads(capsys.readouterr().out)
    assert run_cli(["simulate", ens, "--genome", "00000000", "--json"]) == 0
    p = json.loads(capsys.readouterr().out)
    assert p["ensemble"] == {"size": 3, "polydispersity": 0.02, "seeds": [0, 1, 2]}
    assert [d["seed"] for d in p["draws"]] == [0, 1, 2]
    assert p["draws"][0]["forces"] == alone["forces"]
    forces = [d["forces"][-1] for d in p["draws"]]
    assert forces[0] != forces[1]
    assert p["spread"]["mean"][-1] == pytest.approx([sum(f[k] for f in forces) / 3 for k in range(3)])
    assert p["spread"]["n_draws"] == [3, 3, 3]
    s = p["objectives"]["S"]
    assert s["over"] == "mean" and len(s["draws"]) == 3 and s["value"] == pytest.approx(sum(s["draws"]) / 3)
    # one ramp's objectives were not reported at all: now the ensemble's rule on its one ramp
    assert alone["objectives"] == {"S": {"value": s["draws"][0], "reason": None}}
    assert run_cli(["simulate", ens, "--genome", "00000000"]) == 0
    assert "S (mean over the draws)" in capsys.readouterr().out
    assert run_cli(["simulate", ens, "--genome", "00000000", "--out", str(tmp_path / "x.h5")]) == 2
    assert capsys.readouterr().err.strip().startswith(f"granforce: error: --out {tmp_path / 'x.h5'}: writes one ramp")


def test_compare_refuses_load_cases_in_one_line(tmp_path, capsys):
    """compare --config ran the Fig. 4 packings under the top wall alone whatever load_cases said."""
    cfg = _write(tmp_path, "load_cases:\n  - {name: press, points: {21: [0, -0.005]}}\n")
    assert run_cli(["compare", "--experiments", str(EXPERIMENTS), "--config", cfg, "--no-sweep", "--json"]) == 2
    assert capsys.readouterr().err.strip() == (
        f"granforce: error: {cfg}: key 'load_cases': compare does not use it (the Fig. 4 packings are compared "
        "under the experiment's own loading, the top wall's); it is used by simulate, evolve, random-search, "
        "enumerate, sensitivity, export and thermal")


def test_the_friction_refusal_names_the_config():
    """Item 10: the refusal began 'key scene.friction' with no config before it (export and thermal
    now take a friction scene's ramp: the frictionless solvers' settings still refuse one)."""
    from granforce.config import parse_config, solver_settings
    from granforce.errors import UserError

    cfg = parse_config("scene:\n  friction: {mu: 0.3}\nsolver: {method: md}\n")
    with pytest.raises(UserError) as exc:
        solver_settings(cfg, source="x.yaml")
    assert str(exc.value) == (
        "x.yaml: key 'scene.friction': this command solves frictionless scenes only; friction scenes run in "
        "simulate, compare, fit-friction, evolve, random-search, enumerate, sensitivity, export, thermal and switch "
        "(docs/solver.md)")


def test_simulate_values_the_objectives_along_a_load_sweep(tmp_path, capsys):
    cfg = _write(tmp_path, "scene:\n  load: {start: 0.005, stop: 0.015, count: 3}\nobjectives:\n"
                           "  - {name: F, kind: force, particles: [1, 3]}\n  - {name: n, kind: count}\n")
    assert run_cli(["simulate", cfg, "--genome", "C*", "--json"]) == 0
    p = json.loads(capsys.readouterr().out)
    assert p["objectives"]["n"] == [14.0] * 3          # C*'s soft particles
    assert p["objectives"]["F"] == pytest.approx([math.sqrt(f[0] * f[2]) for f in p["forces"]])
    contact = _write(tmp_path, "scene:\n  load: {start: 0.005, stop: 0.015, count: 3}\nobjectives:\n"
                               "  - {name: C, kind: contact, particles: [12]}\n", "contact.yaml")
    assert run_cli(["simulate", contact, "--genome", "C*"]) == 2
    assert capsys.readouterr().err.strip().startswith(
        f"granforce: error: {contact}: key 'objectives.0': simulate's load sweep values objectives of the bottom "
        "wall's forces")


def test_evolve_refuses_solver_settings_under_which_no_random_genome_converges(tmp_path, capsys):
    """A RuntimeError and its traceback were printed where no genome of generation 0 converged: now
    one line that names the key to raise, and no run file is left behind to block the rerun."""
    cfg = _write(tmp_path, "solver: {max_steps: 30}\nobjectives:\n  - {name: F, kind: force, particles: [1]}\n"
                           "afpo: {population: 4, generations: 1}\n")
    out = tmp_path / "run.h5"
    assert run_cli(["evolve", cfg, "--out", str(out), "--json"]) == 2
    assert capsys.readouterr().err.strip() == (
        "granforce: error: seed 1: only 0 of 200 random genomes converged, too few for generation 0 of 4; raise "
        "solver.max_steps (now 30) where the solves run out of steps, or check solver.tol and scene.load")
    assert not out.exists()


FIT_FRICTION = ("scene:\n  load: {start: 0.05, stop: 0.2, count: 4}\n  ramp_steps: 50\n  friction: {mu: MU, "
                "mu_wall: WALL}\nsolver: {method: md, tol: 1.0e-6}\n")


@pytest.mark.parametrize("extra, message", [
    ("solver: {method: fire}", "key 'solver.method': fit-friction runs md only, not fire; fire is used by the "
                               "frictionless solves (a friction scene is relaxed by md)"),
    ("scene: {polydispersity: 0.02, ensemble: {size: 2}}", "key 'scene.ensemble': fit-friction does not use it; it "
                                                           "is used by simulate, compare --config, evolve and "
                                                           "random-search"),
])
def test_fit_friction_refuses_what_its_ramps_do_not_use(tmp_path, capsys, extra, message):
    """fit-friction runs md's ramp of the scene itself: the ensemble, the quasi-static ramp and the
    frictionless solver's keys were passed over."""
    base = yaml.safe_load(FIT_FRICTION.replace("MU", "0.3").replace("WALL", "0.3"))
    cfg = _write(tmp_path, yaml.safe_dump(merge(base, yaml.safe_load(extra))))
    assert run_cli(["fit-friction", cfg, "--experiments", str(EXPERIMENTS), "--json"]) == 2
    assert capsys.readouterr().err.strip() == f"granforce: error: {cfg}: {message}"


def test_fit_friction_scores_the_configs_mu_beside_its_fit(tmp_path, capsys):
    """scene.friction.mu and mu_wall were passed over, as the fit scans mu itself: now the config's
    friction is scored as the fit is (config_mu), and at the fitted mu it scores what the fit does."""
    def fit(mu: str, wall: str) -> dict:
        cfg = _write(tmp_path, FIT_FRICTION.replace("MU", mu).replace("WALL", wall), f"c{mu}_{wall}.yaml")
        assert run_cli(["fit-friction", cfg, "--experiments", str(EXPERIMENTS), "--json"]) == 0
        return json.loads(capsys.readouterr().out)

    first = fit("0.3", "0.1")
    assert (first["config_mu"]["mu"], first["config_mu"]["mu_wall"]) == (0.3, 0.1)
    assert set(first["config_mu"]["chi2"]) == set(first["chi2"]) == set(first["config_mu"]["rms_N"])
    again = fit(repr(first["mu"]), repr(first["mu"]))
    assert again["mu"] == first["mu"]          # the fit does not start from the config's mu
    assert again["config_mu"]["chi2"] == again["chi2"] and again["config_mu"]["rms_N"] == again["rms_N"]
    assert first["config_mu"]["chi2"] != first["chi2"]


def test_refuse_unused_keys_names_the_first_key_and_its_users():
    from granforce.config import parse_config
    from granforce.config.build import UNUSED_KEYS, refuse_unused_keys, set_keys
    from granforce.errors import UserError

    cfg = parse_config("scene:\n  friction: {}\n  load: {start: 0.01, stop: 0.02, count: 3}\n"
                       "  ramp_solver: quasistatic\nsolver: {method: md, tol: 1.0e-8}\n")
    assert set_keys(cfg, "scene.friction") == ["scene.friction"]   # a section whose presence is the setting
    assert set_keys(cfg, "solver") == ["solver.method", "solver.tol"]
    assert set_keys(cfg, "scene.units") == [] and set_keys(cfg, "load_cases") == []
    with pytest.raises(UserError, match=r"^x.yaml: key 'scene.ramp_solver': compare --config of a friction scene "
                                        r"runs md only, not quasistatic; quasistatic is used by simulate, evolve, "
                                        r"random-search, enumerate, sensitivity, export, thermal and switch$"):
        refuse_unused_keys(cfg, "compare --config of a friction scene", "x.yaml")
    with pytest.raises(UserError, match=r"^x.yaml: key 'scene.friction': bench does not use it; it is used by "):
        refuse_unused_keys(cfg, "bench", "x.yaml")
    refuse_unused_keys(cfg, "simulate of a friction scene", "x.yaml")   # md's ramp uses every key it sets
    assert all(isinstance(k, (str, tuple)) for keys in UNUSED_KEYS.values() for k in keys)
