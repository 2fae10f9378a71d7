"""The composed scene: disks of any sizes, a boundary (side walls or a periodic x; a free top
wall under a load or a fixed one), a contact law and a pair rule, each chosen on its own
(docs/scenes.md, "One scene model"). Built from the paper's lattice, a disk file's scene or the
vibration scene, so that each is one combination of the same four choices.

Lengths are in units of the (mean) diameter D, stiffnesses in k_soft, forces in k_soft D under
the linear and harmonic laws and k_soft D^2 under Hertz's (the law's own units). In a fixed box
there is no input force F_i to divide by: forces are reported in those units.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from granforce.dem.geometry.boundary import Boundary
from granforce.dem.laws import Laws
from granforce.dem.laws.normal import LAW_CODES, PAIR_RULE_CODES


@dataclass(frozen=True, eq=False)
class ComposedScene:
    radius: np.ndarray            # (n,)
    positions: np.ndarray         # (2n,) the start, interleaved (x_0, y_0, ...)
    active: np.ndarray            # (n,) bool: False at a vacancy
    boundary: Boundary
    laws: Laws
    width: float                  # the side walls at x = 0 and width, or the period of x
    height: float | None = None   # a fixed top wall's y; None under a free top
    top_start: float | None = None  # a free top wall's start y
    load: float = 0.0             # a free top wall's load
    points: np.ndarray = field(default=None)  # (n, 2) point loads (fx, fy)
    k_ratio: float = 3.0          # k_stiff / k_soft of a binary genome
    modulus: np.ndarray = field(default=None)  # (n,) each particle's soft modulus (None: 1)
    bottom: np.ndarray = field(default=None)   # (b,) the particles whose floor force is reported
    rows: tuple | None = None

    def __post_init__(self):
        if self.laws.frictional:
            raise ValueError("the composed static solver is frictionless: a frictional scene ramps "
                             "(granforce.dem.friction.ramp)")
        if self.boundary.top == "fixed" and self.height is None:
            raise ValueError("a fixed top wall needs a height")
        if self.boundary.top == "free":
            if self.top_start is None:
                raise ValueError("a free top wall needs its start y (top_start)")
            if not self.load > 0.0:
                raise ValueError(f"a free top wall needs a positive load, got {self.load!r}")
        points = np.zeros((self.n, 2)) if self.points is None else np.array(self.points, dtype=np.float64)
        if points.shape != (self.n, 2):
            raise ValueError(f"points has shape {points.shape}, the scene needs ({self.n}, 2)")
        object.__setattr__(self, "points", points)
        if self.bottom is None:
            object.__setattr__(self, "bottom", np.arange(self.n)[self.active])

    @property
    def n(self) -> int:
        return int(self.radius.size)

    @property
    def n_bottom(self) -> int:
        """How many particles' floor forces are reported (the paper solver's name for it)."""
        return int(self.bottom.size)

    @property
    def free_top(self) -> bool:
        return self.boundary.top == "free"

    @property
    def periodic(self) -> bool:
        return self.boundary.x == "periodic"

    @property
    def n_dof(self) -> int:
        return 2 * self.n + (1 if self.free_top else 0)

    @property
    def law_code(self) -> int:
        return LAW_CODES[self.laws.normal]

    @property
    def rule_code(self) -> int:
        return PAIR_RULE_CODES[self.laws.pair_rule]

    @property
    def q0(self) -> np.ndarray:
        q = np.empty(self.n_dof)
        q[:2 * self.n] = self.positions
        if self.free_top:
            q[2 * self.n] = self.top_start
        return q

    @property
    def fext(self) -> np.ndarray:
        f = np.zeros(self.n_dof)
        f[:2 * self.n] = self.points.reshape(-1)
        if self.free_top:
            f[2 * self.n] = -self.load
        return f

    @property
    def f_in(self) -> float | None:
        """The input force forces are relative to, where the scene has one (a free top's load
        plus the points' downward parts, or the points' alone); None in a box with no load."""
        f = (self.load if self.free_top else 0.0) - float(self.points[:, 1].sum())
        return f if f > 0.0 else None

    def stiffness(self, genome) -> np.ndarray:
        """Per-particle k of a binary genome (1 stiff), in units of k_soft."""
        k = np.where(np.asarray(genome) != 0, self.k_ratio, 1.0)
        return k if self.modulus is None else k * self.modulus

    def with_radius(self, radius) -> "ComposedScene":
        return replace(self, radius=np.asarray(radius, dtype=np.float64))


def composed_from_scene(scene, *, laws: Laws | None = None, boundary: Boundary | None = None,
                        height: float | None = None, width: float | None = None) -> "ComposedScene":
    """The paper's lattice or a disk file's scene (granforce.dem.scene.Scene) as a composed
    scene, with another law, boundary or box where given (a fixed top needs ``height``)."""
    boundary = scene.boundary if boundary is None else boundary
    free = boundary.top == "free"
    return ComposedScene(
        radius=np.asarray(scene.radius, dtype=np.float64), positions=np.asarray(scene.q0[:2 * scene.n], dtype=np.float64),
        active=np.asarray(scene.active, dtype=np.bool_), boundary=boundary,
        laws=scene.laws if laws is None else laws, width=float(scene.width if width is None else width),
        height=None if free else float(height), top_start=float(scene.q0[2 * scene.n]) if free else None,
        load=float(scene.load) if free else 0.0, points=scene.points, k_ratio=float(scene.k_ratio),
        modulus=scene.modulus, bottom=np.asarray(scene.bottom if scene.bottom is not None else np.arange(scene.rows[0])),
        rows=tuple(scene.rows))


def composed_from_vibration(vib) -> "ComposedScene":
    """The vibration scene (granforce.dem.periodic.scene.VibScene) as a composed scene: equal
    disks, periodic x, fixed top, harmonic law, its pair rule. Its stiffnesses are the design's
    (tenths / 10), so ``stiffness`` of a binary genome does not apply."""
    from granforce.dem.periodic.scene import RULE_NAMES

    n = vib.n
    return ComposedScene(
        radius=np.full(n, 0.5 * vib.diameter), positions=np.asarray(vib.q0, dtype=np.float64),
        active=np.ones(n, dtype=np.bool_), boundary=Boundary("periodic", "fixed"),
        laws=Laws("harmonic", RULE_NAMES[vib.pair_rule]), width=float(vib.lx), height=float(vib.ly),
        bottom=np.arange(vib.columns))
