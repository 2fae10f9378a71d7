"""The typed sections of a YAML config (docs/config.md): every key, its type, its limits and
the checks across keys, as strict pydantic models. Reading the YAML is granforce.config.load's;
what the sections build (scenes, settings, problems) is granforce.config.build's."""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, Optional, Union

import numpy as np
from pydantic import (BaseModel, BeforeValidator, ConfigDict, Discriminator, Field, PrivateAttr, Tag, ValidationInfo,
                      field_validator, model_validator)

from granforce.config.friction import FrictionConfig
from granforce.config.thermal import ThermalConfig
from granforce.errors import UserError
from granforce.genome import parse_genome, resolve_named


class _Strict(BaseModel):
    # strict: numbers are numbers (pydantic would run `k_ratio: true` as 1.0 and `population: "4"`
    # as 4; an int still passes for a float), and NaN or infinity is no value of any key
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


def _pair(what: str):
    """Two numbers, written as a YAML list (strict mode alone takes only a Python tuple)."""
    def as_tuple(value):
        if not isinstance(value, (list, tuple)) or len(value) != 2:
            raise ValueError(f"expected two numbers {what}, got {value!r}")
        return tuple(value)
    return Annotated[tuple[float, float], BeforeValidator(as_tuple)]


class Units(_Strict):
    k_soft_MPa: float = Field(0.34, gt=0)
    diameter_mm: float = Field(12.0, gt=0)
    # the linear and harmonic laws' k_soft, a spring constant: their force unit is k_soft D
    k_soft_N_per_m: Optional[float] = Field(None, gt=0)

    def force_N(self, reduced: float | np.ndarray) -> float | np.ndarray:
        """Convert a force in units of k_soft D^2 to newtons."""
        d_m = self.diameter_mm * 1e-3
        return reduced * self.k_soft_MPa * 1e6 * d_m**2

    def law_force_N(self, reduced, law: str):
        """A force in the contact law's own unit (k_soft D^2 under Hertz, k_soft D under the linear
        and harmonic laws) in newtons; the spring laws need k_soft_N_per_m."""
        if law == "hertz":
            return self.force_N(reduced)
        if self.k_soft_N_per_m is None:
            raise ValueError(f"the {law} law's forces are in k_soft D: newtons need units.k_soft_N_per_m")
        return reduced * self.k_soft_N_per_m * self.diameter_mm * 1e-3


class LoadSweep(_Strict):
    start: float = Field(gt=0)
    stop: float = Field(gt=0)
    count: int = Field(ge=2, le=100_000)

    def values(self) -> np.ndarray:
        return np.linspace(self.start, self.stop, self.count)


class LatticeConfig(_Strict):
    """``scene.lattice``: a rows x columns triangular lattice of equal disks, periodic in x. With
    ``scene.compression`` (and the rest of its bundle) it is the vibration scene, ``spacing``
    its length unit; without, a static scene of disks of diameter 1 at spacing 1, its period
    ``columns`` (docs/scenes.md), composed with any boundary, law and friction. The paper's
    ``rows`` list stays the default."""

    rows: int = Field(ge=2, le=100)
    columns: int = Field(ge=3, le=100)
    spacing: float = Field(0.1, gt=0)


class BoundaryConfig(_Strict):
    """``scene.boundary``: side walls or a periodic x; a top wall under the scene's load, or fixed
    (displacement control) at ``height`` or at the packing's own height less ``compression``
    (units of D); ``side_compression`` moves the right wall in by that much (docs/scenes.md)."""

    x: Literal["walls", "periodic"] = "walls"
    top: Literal["load", "fixed"] = "load"
    height: Optional[float] = Field(None, gt=0)
    compression: Optional[float] = Field(None, ge=0, lt=1)
    side_compression: Optional[float] = Field(None, ge=0, lt=1)

    @model_validator(mode="after")
    def _box_keys(self):
        fixed = self.top == "fixed"
        given = [k for k in ("height", "compression") if getattr(self, k) is not None]
        if given and not fixed:
            raise ValueError(f"boundary.{given[0]} places a fixed top wall; it needs boundary.top: fixed")
        if len(given) == 2:
            raise ValueError("give the fixed top wall one of boundary.height and boundary.compression, not both")
        if self.side_compression is not None and self.x != "walls":
            raise ValueError("boundary.side_compression moves a side wall; a periodic x has none")
        return self


class ResponseConfig(_Strict):
    """``response``: the drive set-up of ``granforce vibrate`` and of gate searches (particles 1..N)."""

    source: int = Field(4, ge=1)
    output: int = Field(28, ge=1)
    amplitude: float = Field(1e-3, gt=0)
    drag: float = Field(1.0, ge=0)
    omega: float = Field(10.0, gt=0)
    method: Literal["linear", "verlet", "md"] = "linear"


class EnsembleConfig(_Strict):
    """``scene.ensemble``: draws seed, seed + 1, ..., seed + size - 1 of ``polydispersity``."""

    size: int = Field(ge=1, le=10_000)


class SceneConfig(_Strict):
    rows: list[int] = Field(default_factory=lambda: [5, 4, 5, 4, 5], min_length=1)
    k_ratio: float = Field(3.0, gt=0)
    load: Union[float, LoadSweep] = 0.01
    units: Units = Field(default_factory=Units)
    polydispersity: float = Field(0.0, ge=0, lt=0.3)
    seed: int = 0
    top_wall_mass: Optional[float] = Field(None, gt=0)
    vacancies: list[int] = Field(default_factory=list)
    # the vibration scene (docs/vibration.md); each is used only where a config sets it
    lattice: Optional[LatticeConfig] = None
    boundary: BoundaryConfig = Field(default_factory=BoundaryConfig)
    contact: Literal["hertz", "harmonic", "linear"] = "hertz"
    pair_stiffness: Literal["series", "equal_same"] = "series"
    compression: Optional[float] = Field(None, gt=0, lt=1)
    # friction (docs/solver.md): with no section the frictionless kernels run, unchanged
    friction: Optional[FrictionConfig] = None
    ramp_steps: int = Field(1000, ge=1, le=10_000_000)
    # the ramp's solver (docs/config.md): md every step, or a static increment per step
    ramp_solver: Literal["md", "quasistatic"] = "md"
    # polydispersity ensembles (a friction scene): each pattern over `size` seeded draws
    ensemble: Optional[EnsembleConfig] = None
    # a scene from a file of disks (docs/scenes.md): its path, relative to the config file, and
    # the distance between the side walls (default: the file's '# width W' line)
    disks: Optional[str] = None
    width: Optional[float] = Field(None, gt=0)
    _disk_file: object = PrivateAttr(None)

    @model_validator(mode="after")
    def _read_disk_file(self, info: ValidationInfo):
        if self.disks is None:
            if self.width is not None:
                raise ValueError("width sets the side walls of a scene from a file of disks; it needs scene.disks")
            if self.lattice is not None and self.compression is None:
                self._disk_file = self._static_lattice()
            return self
        lattice_keys = [k for k in ("rows", "vacancies", "polydispersity", "seed", "lattice", "compression",
                                    "ensemble")
                        if k in self.model_fields_set]
        if lattice_keys:
            raise ValueError(f"scene.disks gives the disks; scene.{lattice_keys[0]} belongs to the lattice scenes "
                             "(remove it)")
        from granforce.dem.disks import check_disks, read_disks

        ctx = info.context or {}
        path = Path(ctx.get("base") or ".") / self.disks
        source = ctx.get("source", "the config")
        try:
            disks = read_disks(path)
            width = self.width if self.width is not None else disks.width
            if width is None:
                raise UserError(f"{path}: states no width (a '# width W' line) and scene.width is not set")
            check_disks(disks, width)
        except UserError as exc:
            # a UserError passes through pydantic: the one line names the config and the disk file
            raise UserError(f"{source}: key 'scene.disks': {exc}") from None
        self._disk_file = (disks, float(width))
        return self

    def _static_lattice(self):
        """The disks of a static ``scene.lattice`` (LatticeConfig): the vibration lattice's sites
        at spacing 1, diameter 1, the period its columns; (DiskFile, width), as a file's."""
        from granforce.dem.disks import DiskFile
        from granforce.dem.periodic.scene import vib_scene

        given = [k for k in ("rows", "vacancies", "polydispersity", "seed", "ensemble") if k in self.model_fields_set]
        if given:
            raise ValueError(f"scene.lattice gives the disks; scene.{given[0]} belongs to the paper's lattice "
                             "(scene.rows): remove it")
        if "spacing" in self.lattice.model_fields_set:
            raise ValueError("scene.lattice.spacing is the vibration scene's length unit (with scene.compression); "
                             "a static lattice's disks have diameter 1 at spacing 1: remove it")
        lat = self.lattice
        q = vib_scene(lat.rows, lat.columns, 1.0, 0.1).q0
        n = lat.rows * lat.columns
        disks = DiskFile("scene.lattice", q[0::2].copy(), q[1::2].copy(), np.full(n, 0.5), None,
                         float(lat.columns), np.arange(n) + 1)
        return disks, float(lat.columns)

    @property
    def disk_file(self):
        """(DiskFile, width) of a scene from a file of disks or a static ``scene.lattice``, else
        None."""
        return self._disk_file

    @property
    def n_bottom(self) -> int:
        """The bottom row's particles (a disk file's: the disks on the floor, docs/scenes.md)."""
        if self._disk_file is not None:
            from granforce.dem.disks import scene_order

            return scene_order(self._disk_file[0])[1]
        return self.rows[0]

    def touching(self, wall: str) -> list[int]:
        """0-based particles that touch ``wall`` (granforce.dem.geometry.network.touching_wall for the lattice;
        for a disk file, those within BOTTOM_GAP of it, in particle order)."""
        if self._disk_file is None:
            from granforce.dem.geometry.network import touching_wall

            return touching_wall(self.rows, wall)
        from granforce.dem.disks import BOTTOM_GAP, scene_order

        d, width = self._disk_file
        order, nb = scene_order(d)
        x, y, r = d.x[order], d.y[order], d.radius[order]
        gap = {"bottom": y - r, "left": x - r, "right": width - x - r, "top": np.max(y + r) - y - r}[wall]
        return [int(i) for i in np.flatnonzero(gap <= BOTTOM_GAP)]

    @field_validator("rows")
    @classmethod
    def _rows_alternate(cls, rows: list[int]) -> list[int]:
        if any(r < 1 for r in rows):
            raise ValueError(f"every row needs at least one particle, got {rows}")
        long = max(rows)
        if any(r not in (long, long - 1) for r in rows):
            raise ValueError(f"rows must hold n or n-1 particles (a triangular lattice), got {rows}")
        return rows

    @field_validator("load")
    @classmethod
    def _positive_load(cls, load):
        if isinstance(load, float) and not load > 0:
            raise ValueError(f"load must be > 0, got {load}")
        return load

    @field_validator("vacancies")
    @classmethod
    def _vacancies_once(cls, vacancies: list[int]) -> list[int]:
        twice = sorted({v for v in vacancies if vacancies.count(v) > 1})
        if twice:
            raise ValueError(f"particle {twice[0]} is given more than once, got {vacancies}")
        return vacancies

    @model_validator(mode="after")
    def _vacancies_exist(self):
        n = sum(self.rows)
        for v in self.vacancies:
            if not 1 <= v <= n:
                raise ValueError(f"vacancy {v} is not a particle number 1..{n}")
        return self

    @model_validator(mode="after")
    def _one_supported_scene(self):
        if self.compression is not None:
            vib = (self.lattice is not None, self.boundary.x == "periodic", self.boundary.top == "fixed",
                   self.contact == "harmonic", self.compression is not None)
            if not all(vib):
                keys = ("lattice", "boundary.x: periodic", "boundary.top: fixed", "contact: harmonic", "compression")
                missing = [k for k, on in zip(keys, vib) if not on]
                raise ValueError("the vibration scene needs scene." + ", scene.".join(keys)
                                 + f" together; missing: {', '.join(missing)} (a fixed box of another geometry is "
                                 "scene.boundary's height or compression)")
            for key in ("height", "compression", "side_compression"):
                if getattr(self.boundary, key) is not None:
                    raise ValueError(f"boundary.{key}: the vibration scene's box is set by scene.compression")
        else:
            self._composed_scene_usable()
        if self.is_vibration and self.friction is not None:
            raise ValueError("friction is not supported in the vibration scene (scene.lattice with scene.compression): "
                             "remove scene.friction, or scene.compression for a static lattice")
        if self.ensemble is not None and self.friction is None:
            raise ValueError("ensemble needs scene.friction (its draws are ramps; docs/config.md)")
        if self.ensemble is not None and not self.polydispersity > 0:
            raise ValueError("ensemble needs polydispersity > 0: every draw of a monodisperse packing is the same")
        if "ramp_solver" in self.model_fields_set and self.friction is None:
            raise ValueError("ramp_solver picks the frictional ramp's solver; it needs scene.friction")
        if "ramp_steps" in self.model_fields_set and self.friction is None:
            raise ValueError("ramp_steps sets the frictional ramp; it needs scene.friction (a frictionless sweep "
                             "is quasi-static, docs/solver.md)")
        return self

    def _composed_scene_usable(self) -> None:
        """The checks of a scene that is not the vibration scene's bundle (docs/scenes.md)."""
        b = self.boundary
        if self.lattice is not None and b.x == "walls":
            raise ValueError("boundary.x: walls: scene.lattice's rows tile a period (their first disks sit at x = 0, "
                             "on a side wall); use boundary.x: periodic, or scene.rows for a lattice between walls")
        if b.x == "periodic" and self._disk_file is None:
            raise ValueError("boundary.x: periodic: rows of n and n-1 disks do not tile a period; the periodic "
                             "lattice is the vibration scene's (scene.lattice), or give a file of disks (scene.disks)")
        if b.top == "fixed" and b.height is None and b.compression is None:
            raise ValueError("boundary.top: fixed needs the box: boundary.height, or boundary.compression (the "
                             "packing's height less that many D)")
        if self.is_composed and self.friction is not None and self.friction.tangential == "mindlin" \
                and self.contact != "hertz":
            raise ValueError(f"scene.friction.tangential: mindlin is Hertz's tangential law (its contact radius is "
                             f"Hertz's); the {self.contact} law takes tangential: linear_history")
        if b.top == "fixed" and len(self.loads()) > 1:
            raise ValueError("scene.load: a sweep loads the top wall, and boundary.top: fixed holds it in place")

    @property
    def is_vibration(self) -> bool:
        """The vibration scene: scene.lattice with its bundle (scene.compression and the rest)."""
        return self.lattice is not None and self.compression is not None

    @property
    def is_composed(self) -> bool:
        """Not the vibration scene, and not the paper's Hertz contacts under a loaded top between
        side walls: the composed static solver's (granforce.dem.composed)."""
        if self.is_vibration:
            return False
        return (self.contact != "hertz" or self.pair_stiffness != "series" or self.boundary.x != "walls"
                or self.boundary.top != "load" or self.boundary.side_compression is not None)

    @property
    def composed_label(self) -> str:
        b = self.boundary
        top = "a loaded top wall" if b.top == "load" else "a fixed top wall"
        x = "side walls" if b.x == "walls" else "a periodic x"
        return f"{self.contact} contacts ({self.pair_stiffness}), {x}, {top}"

    @property
    def n_particles(self) -> int:
        if self.lattice is not None:
            return self.lattice.rows * self.lattice.columns
        if self._disk_file is not None:
            return self._disk_file[0].n
        return sum(self.rows)

    def loads(self) -> np.ndarray:
        return self.load.values() if isinstance(self.load, LoadSweep) else np.array([float(self.load)])


class SolverConfig(_Strict):
    method: Literal["newton", "fire", "md", "static", "flow"] = "newton"
    tol: float = Field(1e-12, gt=0, lt=1)
    max_steps: int = Field(2_000_000, ge=10)
    max_newton: int = Field(60, ge=1)
    probe: bool = True
    threads: Optional[int] = Field(None, ge=1)


# which keys each kind of quantity takes (objectives and bounds alike), and which it needs
_KIND_KEYS = {
    "force": ({"particles", "wall", "case"}, {"particles"}),
    "contact": ({"particles", "measure", "case"}, {"particles"}),
    "count": ({"of"}, set()),
    "flips": ({"start"}, {"start"}),
    "power": ({"case"}, set()),
    "slope": ({"particles", "loads", "over"}, {"particles", "loads"}),
}
_OPTIONAL_KEYS = ("particles", "wall", "measure", "of", "start", "case", "loads", "over")


class Quantity(_Strict):
    """What an objective or a bound measures (docs/config.md): ``force`` the geometric mean of
    wall forces under ``particles``; ``contact`` the largest (``measure: max``) or summed
    contact force of ``particles``, the largest over them; ``count`` the soft or stiff
    particles; ``flips`` the particles that differ from ``start``; ``power`` the least heater
    power (W) that holds the pattern (the ``thermal`` section's model, docs/thermal.md)."""

    kind: Literal["force", "contact", "count", "flips", "power", "slope"]
    particles: Optional[list[int]] = Field(None, min_length=1)
    wall: Optional[Literal["bottom", "left", "right", "top"]] = None
    measure: Optional[Literal["max", "sum"]] = None
    of: Optional[Literal["soft", "stiff"]] = None
    start: Optional[str] = None
    case: Optional[str] = None
    # slope: d F_o,p / d F_i over the ramp's loads lo..hi (a friction scene); over the ensemble's
    # draws its mean or its worst
    loads: Optional[_pair("lo, hi")] = None
    over: Optional[Literal["mean", "worst"]] = None

    def _label(self) -> str:
        return f"a {self.kind} quantity"

    @model_validator(mode="after")
    def _keys_for_kind(self):
        allowed, needed = _KIND_KEYS[self.kind]
        for key in needed:
            if getattr(self, key) is None:
                raise ValueError(f"{self._label()}: kind {self.kind} needs '{key}'")
        for key in _OPTIONAL_KEYS:
            if key not in allowed and getattr(self, key) is not None:
                owners = [k for k, (a, _) in _KIND_KEYS.items() if key in a]
                raise ValueError(f"{self._label()}: '{key}' belongs to kind {' or '.join(owners)}, not {self.kind}")
        return self

    @property
    def solved(self) -> bool:
        """True when the value needs a solve (force, contact, and power, whose contacts conduct
        the heat); counts and flips are the pattern's."""
        return self.kind in ("force", "contact", "power", "slope")

    @property
    def wall_name(self) -> str:
        return self.wall or "bottom"


class Objective(Quantity):
    name: str
    sense: Optional[Literal["max", "min"]] = None

    def _label(self) -> str:
        return f"objective {self.name}"

    @property
    def maximize(self) -> bool:
        sense = self.sense or ("max" if self.kind in ("force", "slope") else "min")
        return sense == "max"


class Bound(Quantity):
    """A limit on a quantity: ``max`` and/or ``min``; not an objective (no search dimension)."""

    max: Optional[float] = None
    min: Optional[float] = None

    def _label(self) -> str:
        return f"a {self.kind} bound"

    @model_validator(mode="after")
    def _has_a_limit(self):
        if self.max is None and self.min is None:
            raise ValueError(f"{self._label()} needs 'max' and/or 'min'")
        if self.max is not None and self.min is not None and self.min > self.max:
            raise ValueError(f"{self._label()}: min {self.min:g} is above max {self.max:g}")
        return self


class Constraints(_Strict):
    """``fixed``: particle number -> soft|stiff; ``bounds``: limits on quantities;
    ``thermal``: only patterns that the heaters can hold (docs/thermal.md)."""

    fixed: dict[int, Literal["soft", "stiff"]] = Field(default_factory=dict)
    bounds: list[Bound] = Field(default_factory=list)
    thermal: bool = False


class LoadCase(_Strict):
    """One load case: the top-wall load and point forces [fx, fy] (k_soft D^2, y up) on particles."""

    name: str
    top: Optional[float] = Field(None, gt=0)
    points: dict[int, _pair("[fx, fy]")] = Field(default_factory=dict)

    def top_load(self, scene_load: float) -> float:
        return float(scene_load if self.top is None else self.top)

    def f_in(self, scene_load: float) -> float:
        return self.top_load(scene_load) - sum(fy for _, fy in self.points.values())


class AfpoConfig(_Strict):
    population: int = Field(100, ge=2)
    generations: int = Field(500, ge=1)
    mutation_rate: float = Field(0.05, gt=0, le=1)
    seed: int = 1
    # bi-objective runs only: generation 0 holds the flips objective's start genome
    include_start: bool = True


class GradientConfig(_Strict):
    """``evolve --algorithm gradient`` (docs/design.md, "Gradient design"): greedy flips ranked by
    the adjoint's first-order gain, a kick from the best when the ranked flips stop improving."""

    evaluations: Optional[int] = Field(None, ge=2)     # budget; default afpo.population x afpo.generations
    candidates: int = Field(8, ge=1)                   # unsolved flips tried per step before a kick
    kick: Optional[int] = Field(None, ge=1)            # bits a kick flips; default max(2, n // 10)
    start: str = "random"                              # random (from the seed), soft, stiff or a genome


class ProtocolConfig(_Strict):
    """``protocol``: how a search's solves reach their state (docs/switching.md, "In place as a
    protocol for design"). ``in_place_from``: every candidate is switched in place, under the
    load, from this pattern's state (a genome or a name, C*, C1*, C1*m, C2*) in ``steps``
    linear stiffness steps, instead of being assembled afresh (granforce.design.problems.in_place)."""

    in_place_from: str
    steps: int = Field(10, ge=1, le=10_000)


class SwitchConfig(_Strict):
    """``granforce switch``: the TOPSIS choice of a switching plan (its time and energy come
    from the ``thermal`` section's model)."""

    weights: _pair("[w_flips, w_force]") = (0.5, 0.5)
    normalize: Literal["vector", "minmax"] = "vector"
    # the thermal schedule's law in place: [molten fraction, k / k_soft] points (None: the linear law)
    modulus: Optional[list[_pair("[molten fraction, k / k_soft]")]] = None

    @field_validator("modulus")
    @classmethod
    def _modulus_usable(cls, points):
        from granforce.design.in_place_path import modulus_problem

        problem = None if points is None else modulus_problem(points)
        if problem:
            raise ValueError(problem)
        return points

    @field_validator("weights")
    @classmethod
    def _weights_usable(cls, w: tuple[float, float]) -> tuple[float, float]:
        if not all(np.isfinite(v) and v >= 0 for v in w):
            raise ValueError(f"weights [w_flips, w_force] must be finite and non-negative, got {list(w)}")
        if not any(v > 0 for v in w):
            raise ValueError(f"at least one of the weights [w_flips, w_force] must be positive, got {list(w)}")
        return w


class PhotoConfig(_Strict):
    """``granforce fit-photo``: where the contacts are and what the fit may vary (docs/config.md)."""

    contacts: Optional[list[float]] = Field(None, min_length=1)
    surface_row: Optional[float] = None
    input_force_N: Optional[float] = Field(None, gt=0)
    channel: Literal["green", "red", "blue", "grey"] = "green"
    fit_angles: bool = False
    fit_positions: bool = True
    fit_intensity: bool = True
    i0: float = Field(1.0, gt=0)
    background: float = 0.0
    depth_px: Optional[float] = Field(None, gt=0)
    mask_radius_px: float = Field(4.0, ge=0)
    min_fringe_period_px: float = Field(4.0, ge=0)
    f_max_px: float = Field(600.0, gt=0)
    position_range_px: float = Field(10.0, gt=0)
    warm_start: bool = True


class GateObjective(_Strict):
    """``kind: gate`` (vibration scene): the gate error of the gains at ``output`` and ``omega``
    against a truth table (docs/vibration.md); minimised."""

    name: str
    kind: Literal["gate"]
    truth: Union[Literal["NAND", "AND", "OR", "XOR", "NOR"], dict[Literal["00", "01", "10", "11"], float]]
    omega: float = Field(gt=0)
    output: Optional[int] = Field(None, ge=1)
    measure: Literal["worst", "mean"] = "worst"
    round: Optional[int] = Field(None, ge=0, le=6)
    sense: Literal["min"] = "min"

    @field_validator("truth")
    @classmethod
    def _four_cases(cls, truth):
        if isinstance(truth, dict) and set(truth) != {"00", "01", "10", "11"}:
            raise ValueError(f"a truth table needs the four cases 00, 01, 10, 11, got {sorted(truth)}")
        return truth

    def targets(self) -> tuple:
        from granforce.vibration.gate import CASE_KEYS, TRUTH_TABLES

        if isinstance(self.truth, str):
            return tuple(float(v) for v in TRUTH_TABLES[self.truth])
        return tuple(float(self.truth[c]) for c in CASE_KEYS)

    @property
    def maximize(self) -> bool:
        return False


class GateOutput(_Strict):
    """A static gate's output: ``particle``'s force on ``wall``, or the force of ``contact`` [i, j]."""

    particle: Optional[int] = Field(None, ge=1)
    wall: Optional[Literal["bottom", "left", "right", "top"]] = None
    contact: Optional[_pair("[i, j]")] = None

    @model_validator(mode="after")
    def _one_output(self):
        if (self.particle is None) == (self.contact is None):
            raise ValueError("a gate output is a particle on a wall ({particle: N, wall: bottom}) or a contact "
                             "({contact: [i, j]}), one of the two")
        if self.contact is not None and self.wall is not None:
            raise ValueError("output.wall belongs to a particle's output, not to a contact's")
        if self.contact is not None:
            i, j = self.contact
            if i != int(i) or j != int(j) or i == j or min(i, j) < 1:
                raise ValueError(f"output.contact {[i, j]}: two different particle numbers")
        return self

    def bodies(self) -> tuple[int, int]:
        """(particle, body) 0-based, a wall as its code -1 - w (granforce.dem.geometry.boundary)."""
        if self.contact is not None:
            return int(self.contact[0]) - 1, int(self.contact[1]) - 1
        walls = ("left", "right", "bottom", "top")
        return self.particle - 1, -1 - walls.index(self.wall or "bottom")


class StaticGateObjective(_Strict):
    """``kind: gate`` on a static scene (docs/gates.md): the output force over the input cases
    against a truth table, by Welch et al.'s log ratio or the margin; maximised."""

    name: str
    kind: Literal["gate"]
    truth: Union[Literal["AND", "OR", "XOR", "NAND", "NOR", "XNOR"], dict[str, Literal[0, 1]]]
    output: GateOutput
    measure: Literal["welch", "margin"] = "welch"

    @property
    def maximize(self) -> bool:
        return True


def _gene(what: str, lo: float, hi: float):
    """A gene's bounds {min, max} or a fixed number."""
    class Bounds(_Strict):
        min: float = Field(ge=lo, le=hi)
        max: float = Field(ge=lo, le=hi)

        @model_validator(mode="after")
        def _ordered(self):
            if self.min > self.max:
                raise ValueError(f"{what}: min {self.min:g} is above max {self.max:g}")
            return self

    Bounds.__name__ = f"{what.capitalize()}Bounds"
    return Union[Annotated[float, Field(ge=lo, le=hi)], Bounds]


StiffnessGene = _gene("stiffness", 1e-3, 1e3)
ExpansionGene = _gene("expansion", -0.5, 0.5)


class ParticleGenes(_Strict):
    stiffness: Optional[StiffnessGene] = None
    expansion: Optional[ExpansionGene] = None


class DesignConfig(_Strict):
    """``design``: the design variables (docs/gates.md). ``stiffness: binary`` is the paper's
    soft/stiff pattern; {min, max} a continuous gene in k_soft, or a number (fixed); the same for
    ``expansion`` (a diameter D (1 + e)); ``particles`` sets either for single particles."""

    stiffness: Union[Literal["binary"], StiffnessGene] = "binary"
    expansion: ExpansionGene = 0.0
    particles: dict[int, ParticleGenes] = Field(default_factory=dict)

    @property
    def continuous(self) -> bool:
        return self.stiffness != "binary" or self.expansion != 0.0 or bool(self.particles)


class InputsConfig(_Strict):
    """``inputs``: the gate's input particles and how a bit is written into them (docs/gates.md)."""

    particles: list[int] = Field(min_length=1, max_length=4)
    encoding: Literal["stiffness", "size", "press"]
    off: float
    on: float

    @model_validator(mode="after")
    def _distinct(self):
        if len(set(self.particles)) != len(self.particles):
            raise ValueError(f"inputs.particles: each input is its own particle, got {self.particles}")
        if self.off == self.on:
            raise ValueError(f"inputs: off and on are both {self.on:g}, so no case differs from another")
        if self.encoding == "stiffness" and min(self.off, self.on) <= 0:
            raise ValueError("inputs: a stiffness encoding's off and on must be positive")
        if self.encoding == "size" and min(self.off, self.on) <= -1:
            raise ValueError("inputs: a size encoding's expansion must be above -1")
        return self


def _objective_kind(value) -> str:
    kind = value.get("kind") if isinstance(value, dict) else getattr(value, "kind", None)
    if kind != "gate":
        return "quantity"
    omega = value.get("omega") if isinstance(value, dict) else getattr(value, "omega", None)
    # a vibration gate is read at a drive's frequency; a static one has none
    return "gate" if omega is not None else "static_gate"


# a gate objective has keys of its own; the tag picks the model, so that an error names the
# key of the kind the user wrote
AnyObjective = Annotated[Union[Annotated[Objective, Tag("quantity")], Annotated[GateObjective, Tag("gate")],
                               Annotated[StaticGateObjective, Tag("static_gate")]],
                         Discriminator(_objective_kind)]


class ExecutorConfig(_Strict):
    kind: Literal["local", "dask"] = "local"
    address: Optional[str] = None


class Config(_Strict):
    scene: SceneConfig = Field(default_factory=SceneConfig)
    solver: SolverConfig = Field(default_factory=SolverConfig)
    objectives: list[AnyObjective] = Field(default_factory=list)
    load_cases: list[LoadCase] = Field(default_factory=list)
    constraints: Constraints = Field(default_factory=Constraints)
    afpo: AfpoConfig = Field(default_factory=AfpoConfig)
    gradient: GradientConfig = Field(default_factory=GradientConfig)
    switch: SwitchConfig = Field(default_factory=SwitchConfig)
    executor: ExecutorConfig = Field(default_factory=ExecutorConfig)
    photo: PhotoConfig = Field(default_factory=PhotoConfig)
    response: ResponseConfig = Field(default_factory=ResponseConfig)
    thermal: ThermalConfig = Field(default_factory=ThermalConfig)
    design: DesignConfig = Field(default_factory=DesignConfig)
    inputs: Optional[InputsConfig] = None
    protocol: Optional[ProtocolConfig] = None

    @model_validator(mode="after")
    def _protocol_fits_scene(self):
        """A search in place (``protocol``): refused in one line where it cannot be made."""
        if self.protocol is None:
            return self
        from granforce.config.protocol import protocol_problem

        problem = protocol_problem(self)
        if problem:
            raise ValueError(problem)
        return self

    @property
    def is_static_gate(self) -> bool:
        """A search or simulation of static gates (granforce.design.problems.static_gate)."""
        return any(isinstance(o, StaticGateObjective) for o in self.objectives) or self.inputs is not None

    @model_validator(mode="after")
    def _thermal_usable(self):
        problem = self.thermal.problem(self.scene.units.diameter_mm)
        if problem:
            raise ValueError(f"key 'thermal': {problem}")
        uses = self.constraints.thermal or any(getattr(q, "kind", None) == "power"
                                                 for q in [*self.objectives, *self.constraints.bounds])
        if uses and self.scene.is_vibration:
            raise ValueError("key 'thermal': the heat model holds soft/stiff patterns of the paper's scene, "
                             "not vibration designs")
        return self

    @model_validator(mode="after")
    def _response_fits_scene(self):
        if not self.scene.is_vibration:  # the paper's scene has no drives
            if "response" in self.model_fields_set:
                raise ValueError("key 'response': the paper's scene has no drives; response is read with the "
                                 "vibration scene only (scene.lattice, see configs/nand.yaml)")
            return self
        n = self.scene.n_particles
        for key in ("source", "output"):
            p = getattr(self.response, key)
            if not 1 <= p <= n:
                raise ValueError(f"response.{key}: particle {p} does not exist (particles are 1..{n})")
        if self.response.source == self.response.output:
            raise ValueError(f"response.output: particle {self.response.output} is the source")
        return self

    @model_validator(mode="after")
    def _objectives_fit_scene(self):
        names = [o.name for o in self.objectives]
        if len(set(names)) != len(names):
            raise ValueError(f"objective names must be unique, got {names}")
        self._check_load_cases()
        self._check_gates()
        for c, o in enumerate(self.objectives):
            if not isinstance(o, (GateObjective, StaticGateObjective)):
                self._check_quantity(o, f"objectives.{c}")
        for c, b in enumerate(self.constraints.bounds):
            self._check_quantity(b, f"constraints.bounds.{c}")
        n = self.scene.n_particles
        for p in self.constraints.fixed:
            if not 1 <= p <= n:
                raise ValueError(f"key 'constraints.fixed.{p}': {p} is not a particle number 1..{n}")
            if p in self.scene.vacancies:
                raise ValueError(f"key 'constraints.fixed.{p}': particle {p} is a vacancy (scene.vacancies)")
        if self.constraints.fixed or self.constraints.bounds:
            # build reads these sections, so it is imported here, once they are defined
            from granforce.config.build import check_satisfiable

            try:
                check_satisfiable(self)
            except UserError as exc:
                raise ValueError(str(exc).removeprefix("the config: ")) from None
        return self

    def _check_composed_objectives(self) -> None:
        """A composed scene's solver reports floor forces (granforce.dem.composed.batch): its
        patterns take the objectives made of those and of the pattern itself."""
        for o in list(self.objectives) + list(getattr(self.constraints, "bounds", None) or []):
            wall = o.wall or "bottom"
            if o.kind in ("contact", "power") or (o.kind == "force" and wall != "bottom"):
                what = f"kind {o.kind}" + (f" on the {wall} wall" if o.kind == "force" else "")
                raise ValueError(f"key 'objectives': {what} needs the paper solver's contact report; this scene "
                                 f"has {self.scene.composed_label}, whose patterns take force (on the bottom wall), "
                                 "count and flips objectives, or gate objectives with an inputs section "
                                 "(docs/scenes.md)")
        if self.constraints.thermal:
            raise ValueError(f"key 'constraints.thermal': the heat model holds patterns of the paper's scene; this "
                             f"scene has {self.scene.composed_label}")

    def _check_static_gates(self) -> None:
        statics = [isinstance(o, StaticGateObjective) for o in self.objectives]
        scene = self.scene
        n = scene.n_particles
        if scene.is_vibration and any(statics):
            raise ValueError("key 'objectives': a gate of the vibration scene is read at a drive's frequency; "
                             "give its omega (docs/vibration.md)")
        if self.design.continuous:
            if self.design.stiffness == "binary":
                raise ValueError("key 'design.stiffness': binary (soft/stiff bits) with continuous expansion genes "
                                 "is not served; give stiffness {min, max} or a number")
            if scene.is_vibration or scene.friction is not None:
                raise ValueError("key 'design': continuous genes run on a static frictionless scene "
                                 "(docs/gates.md); this one is " + ("the vibration scene" if scene.is_vibration
                                                                    else "a friction scene"))
            if self.constraints.fixed:
                raise ValueError("key 'constraints.fixed': fixes soft/stiff bits; a continuous design fixes a "
                                 "particle with design.particles.N.stiffness: VALUE")
            for p in self.design.particles:
                if not 1 <= p <= n:
                    raise ValueError(f"key 'design.particles.{p}': {p} is not a particle number 1..{n}")
            if not any(statics):
                raise ValueError("key 'design': continuous genes are searched with gate objectives (kind gate, "
                                 "with an inputs section; docs/gates.md)")
        if not any(statics) and self.inputs is None:
            if scene.is_composed:
                self._check_composed_objectives()
            return
        if self.inputs is None:
            raise ValueError("key 'objectives': a static gate needs an inputs section (its input particles)")
        if not all(statics):
            raise ValueError("key 'objectives': static gate objectives cannot be mixed with other kinds")
        if scene.is_vibration:
            raise ValueError("key 'inputs': the vibration scene's gates are driven (kind gate with omega, "
                             "docs/vibration.md)")
        if scene.friction is not None:
            raise ValueError("key 'inputs': a static gate is solved frictionless; remove scene.friction")
        if self.load_cases or len(scene.loads()) > 1:
            raise ValueError("key 'inputs': a gate's cases are its input cases; remove "
                             + ("load_cases" if self.load_cases else "the scene.load sweep"))
        for p in self.inputs.particles:
            if not 1 <= p <= n:
                raise ValueError(f"key 'inputs.particles': {p} is not a particle number 1..{n}")
            if p in scene.vacancies:
                raise ValueError(f"key 'inputs.particles': particle {p} is a vacancy (scene.vacancies)")
        if self.inputs.encoding == "press" and scene.boundary.top == "fixed":
            raise ValueError("key 'inputs.encoding': press adds a load to the packing, and boundary.top: fixed "
                             "holds it in a box of fixed size; a press needs a loaded top wall")
        if not self.design.continuous:
            # soft/stiff patterns as gates: presses on the paper's scene, solved by the paper solver
            # (granforce.design.problems.pattern_gate; docs/gates.md, "Gates on the paper's scene, certified")
            if self.inputs.encoding != "press" or scene.is_composed:
                raise ValueError("key 'design.stiffness': binary (soft/stiff patterns) takes gate inputs of "
                                 "encoding press on the paper's scene (Hertz contacts, side walls, a loaded top); "
                                 "give design.stiffness {min, max} for " + (f"the {self.inputs.encoding} encoding"
                                 if self.inputs.encoding != "press" else f"a scene of {scene.composed_label}"))
            if self.constraints.fixed or self.constraints.bounds or self.constraints.thermal:
                raise ValueError("key 'constraints': a soft/stiff gate searches and enumerates every pattern; "
                                 "remove the constraints")
            for c, o in enumerate(self.objectives):
                if o.output.contact is not None or (o.output.wall or "bottom") != "bottom":
                    raise ValueError(f"key 'objectives.{c}.output': a soft/stiff gate's output is a bottom disk's "
                                     "floor force, {particle: N, wall: bottom}")
        outputs = set()
        for c, o in enumerate(self.objectives):
            a, b = o.output.bodies()
            for p in (a, b) if b >= 0 else (a,):
                if not 0 <= p < n:
                    raise ValueError(f"key 'objectives.{c}.output': particle {p + 1} is not a particle number 1..{n}")
                if p + 1 in scene.vacancies:
                    raise ValueError(f"key 'objectives.{c}.output': particle {p + 1} is a vacancy")
            if b < 0:
                wall = o.output.wall or "bottom"
                touching = [q + 1 for q in scene.touching(wall)]
                if a + 1 not in touching:
                    raise ValueError(f"key 'objectives.{c}.output': particle {a + 1} does not touch the {wall} wall "
                                     f"(those that do: {touching})")
            outputs.add((a, b))
            cases = 2 ** len(self.inputs.particles)
            if isinstance(o.truth, dict) and len(o.truth) != cases:
                raise ValueError(f"key 'objectives.{c}.truth': {len(self.inputs.particles)} inputs make {cases} "
                                 f"cases, the table has {len(o.truth)}")
            if isinstance(o.truth, str) and len(self.inputs.particles) != 2:
                raise ValueError(f"key 'objectives.{c}.truth': {o.truth} takes two inputs, inputs.particles has "
                                 f"{len(self.inputs.particles)}; give a table")
        if len(outputs) > 1:
            raise ValueError("key 'objectives': the gate objectives of one config share one output")

    def _check_gates(self) -> None:
        self._check_static_gates()
        gates = [isinstance(o, GateObjective) for o in self.objectives]
        if not any(gates):
            if self.scene.is_vibration and self.objectives:
                raise ValueError("key 'objectives': the vibration scene takes objectives of kind gate only")
            return
        if not self.scene.is_vibration:
            raise ValueError("key 'objectives': kind gate needs the vibration scene (scene.lattice, see configs/nand.yaml)")
        if not all(gates):
            raise ValueError("key 'objectives': gate objectives cannot be mixed with other kinds")
        n = self.scene.n_particles
        for c, o in enumerate(self.objectives):
            out = o.output if o.output is not None else self.response.output
            if not 1 <= out <= n:
                raise ValueError(f"key 'objectives.{c}.output': particle {out} does not exist (particles are 1..{n})")
            if out == self.response.source:
                raise ValueError(f"key 'objectives.{c}.output': particle {out} is the source")

    def _check_load_cases(self) -> None:
        if not self.load_cases:
            return
        friction = self.scene.friction is not None
        composed = self.scene.is_composed
        box = composed and self.scene.boundary.top == "fixed"
        if box and friction:
            # granforce.dem.composed.friction relaxes a box once, as it is closed: there is no ramp
            # along which a case's presses could rise as they do under a free top
            raise ValueError(f"key 'load_cases': {self.scene.composed_label} with friction relaxes once, as the box "
                             "is closed; load cases run on it frictionless, or under a free top with friction")
        if box:
            for c, case in enumerate(self.load_cases):
                if case.top is not None:
                    raise ValueError(f"key 'load_cases.{c}.top' (case {case.name}): the box holds the top "
                                     "(boundary.top: fixed); a case in a box is its point loads")
        if len(self.scene.loads()) > 1 and not friction:
            raise ValueError("key 'load_cases': a scene.load sweep (start/stop/count) cannot be combined with "
                             "load_cases; give each case its 'top' load instead")
        names = [c.name for c in self.load_cases]
        if len(set(names)) != len(names):
            raise ValueError(f"key 'load_cases': case names must be unique, got {names}")
        n = self.scene.n_particles
        load = float(self.scene.loads()[0])
        if friction:
            # a friction scene's case is a ramp from the sweep's start to its own top (default the
            # sweep's stop), its presses raised with it (docs/solver.md, "Friction")
            ramp = self.scene.loads()
            if ramp.size < 2:
                raise ValueError("key 'load_cases': a friction scene's case is a ramp from scene.load's start in "
                                 "its count steps; give scene.load as {start, stop, count}")
            if self.scene.ensemble is not None:
                raise ValueError("key 'load_cases': a friction scene's load cases are ramped on the scene itself, "
                                 "not on the draws of scene.ensemble; remove one of them")
            for c, o in enumerate(self.objectives):
                if getattr(o, "kind", None) == "slope":
                    raise ValueError(f"key 'load_cases': a slope (objectives.{c}) is measured along the scene's own "
                                     "ramp, and a friction scene with load_cases ramps its cases instead; remove "
                                     "load_cases to value or search slopes")
            start, load = float(ramp[0]), float(ramp[-1])
            for c, case in enumerate(self.load_cases):
                top = case.top_load(load)
                if not (top - start) * (load - start) > 0:
                    raise ValueError(f"key 'load_cases.{c}.top' (case {case.name}): {top:g} must be "
                                     f"{'above' if load > start else 'below'} the ramp's start, scene.load.start = "
                                     f"{start:g}: a case is a ramp from there to its top")
        for c, case in enumerate(self.load_cases):
            for p in case.points:
                if not 1 <= p <= n:
                    raise ValueError(f"key 'load_cases.{c}.points.{p}': {p} is not a particle number 1..{n}")
                if p in self.scene.vacancies:
                    raise ValueError(f"key 'load_cases.{c}.points.{p}': particle {p} is a vacancy (scene.vacancies)")
            # in a box there is no F_i: its forces are in the law's units (docs/scenes.md)
            if not box and not case.f_in(load) > 0:
                raise ValueError(f"key 'load_cases.{c}' (case {case.name}): F_i = top - sum of the points' fy = "
                                 f"{case.f_in(load):g} must be positive")

    def _check_quantity(self, q: Quantity, key: str) -> None:
        n = self.scene.n_particles
        if q.case is not None:
            names = [c.name for c in self.load_cases]
            if q.case not in names:
                have = f"the cases are {', '.join(names)}" if names else "the config has no load_cases"
                raise ValueError(f"key '{key}.case': no load case named {q.case!r} ({have})")
        friction = self.scene.friction is not None
        if q.kind == "slope":
            if not friction:
                raise ValueError(f"key '{key}': a slope is measured along the frictional ramp; it needs "
                                 "scene.friction and a scene.load sweep")
            lo, hi = q.loads
            ramp = self.scene.loads()
            if not (ramp.size >= 2 and ramp[0] - 1e-12 <= lo < hi <= ramp[-1] + 1e-12):
                raise ValueError(f"key '{key}.loads': [{lo:g}, {hi:g}] must be an increasing range inside the "
                                 f"scene.load sweep ({ramp[0]:g} to {ramp[-1]:g})")
        elif friction and q.solved and not (q.kind == "force" and q.wall_name == "bottom"):
            # a friction scene's state is its path's end (the ramp's last, a box's one relaxation,
            # a switch in place's end): its force on the bottom wall is read there, or a slope along it
            raise ValueError(f"key '{key}': a friction scene's states follow the load path; measure it with "
                             f"kind slope, or a force on the bottom wall at the path's end, not {q.kind}"
                             + ("" if q.kind != "force" else f" on the {q.wall_name} wall"))
        if q.over is not None and self.scene.ensemble is None:
            raise ValueError(f"key '{key}.over': needs scene.ensemble (the draws it is taken over)")
        if q.particles is not None:
            touching = None
            if q.kind in ("force", "slope"):
                touching = [p + 1 for p in self.scene.touching(q.wall_name)]
            for p in q.particles:
                if not 1 <= p <= n:
                    raise ValueError(f"key '{key}.particles': particle {p} is not a particle number 1..{n}")
                if p in self.scene.vacancies:
                    raise ValueError(f"key '{key}.particles': particle {p} is a vacancy (scene.vacancies)")
                if touching is not None and p not in touching:
                    raise ValueError(f"key '{key}.particles': particle {p} does not touch the {q.wall_name} wall "
                                     f"(those that do: {touching})")
        if q.kind == "flips":
            bits = resolve_named(q.start) or q.start
            try:
                parse_genome(bits, n, what=f"key '{key}.start'")
            except UserError as exc:
                raise ValueError(str(exc)) from None
