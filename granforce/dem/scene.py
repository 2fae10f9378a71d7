"""The scene: disks on a triangular lattice between fixed side and bottom walls and a free
top wall under a constant load, and optionally a constant external force on any particle (a
point load). Lengths are in units of the (mean) diameter D, stiffnesses in units of k_soft,
forces in units of k_soft D^2, y up (a press is a negative fy).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Mapping, Sequence, Union

import numpy as np

from granforce.dem.geometry.boundary import Boundary
from granforce.dem.laws import Laws

SQRT3 = np.sqrt(3.0)
# a frictional run hands its friction to its solver (granforce.dem.friction.ramp), which adds it to these
# laws: the scene itself stays the one every frictionless solve and search shares
HERTZ = Laws("hertz", "series")
WALLS_FREE_TOP = Boundary("walls", "free")


@dataclass(frozen=True, eq=False)
class Scene:
    """Everything a solve needs besides the genome.

    Degrees of freedom are interleaved, q = (x_0, y_0, x_1, y_1, ..., Y_wall), particles in the
    genome order (left to right, bottom to top), which keeps the stiffness matrix banded.
    """

    rows: tuple[int, ...]
    radius: np.ndarray          # (n,)
    q0: np.ndarray              # (2n+1,) initial state: exactly touching lattice, wall touching
    mass: np.ndarray            # (2n+1,) per degree of freedom
    active: np.ndarray          # (n,) bool: False at a vacancy
    width: float
    k_ratio: float
    load: float                 # the top wall's load
    bottom: np.ndarray = field(default=None)  # (rows[0],) particle indices of the bottom row
    points: np.ndarray = field(default=None)  # (n, 2) external force on each particle (fx, fy)
    # (n,) each particle's soft modulus in units of k_soft (a disk file's stiffness column,
    # granforce.dem.disks); None: every particle's is 1, the lattice's
    modulus: np.ndarray = field(default=None)
    # the start q0 is a state solved under load (a disk file's, as ``pack`` writes), not a
    # touching one: the static solvers start from it as md does (granforce.dem.static.large)
    loaded_start: bool = False

    def __post_init__(self):
        points = np.zeros((self.n, 2)) if self.points is None else np.array(self.points, dtype=np.float64)
        if points.shape != (self.n, 2):
            raise ValueError(f"points has shape {points.shape}, the scene needs ({self.n}, 2)")
        points.setflags(write=False)
        object.__setattr__(self, "points", points)

    @property
    def f_in(self) -> float:
        """The load F_i that forces and tolerances are relative to: the top wall's load plus
        every point load's downward part (horizontal parts do not enter it)."""
        return float(self.load - self.points[:, 1].sum())

    @property
    def has_points(self) -> bool:
        return bool(np.any(self.points != 0.0))

    @property
    def fext(self) -> np.ndarray:
        """The external force on every degree of freedom, (2n+1,): the point loads, interleaved
        like q, and -load on the top wall. The energy has the term -fext . q."""
        f = np.zeros(self.n_dof)
        f[0:2 * self.n] = self.points.reshape(-1)
        f[2 * self.n] = -self.load
        return f

    @property
    def laws(self) -> Laws:
        return HERTZ

    @property
    def boundary(self) -> Boundary:
        return WALLS_FREE_TOP

    @property
    def n(self) -> int:
        return int(self.radius.size)

    @property
    def n_dof(self) -> int:
        return 2 * self.n + 1

    @property
    def n_bottom(self) -> int:
        return int(self.rows[0]) if self.bottom is None else int(self.bottom.size)

    def stiffness(self, genome: np.ndarray) -> np.ndarray:
        """Per-particle k (units of k_soft) for one genome or a stack of them."""
        k = np.where(np.asarray(genome) != 0, self.k_ratio, 1.0)
        return k if self.modulus is None else k * self.modulus

    def same_as(self, other: "Scene") -> bool:
        """Every number a solve reads is the same, bit for bit (the dataclass's own == would
        compare arrays elementwise)."""
        arrays = ("radius", "q0", "mass", "active", "bottom", "points")
        return (tuple(self.rows) == tuple(other.rows) and self.width == other.width and self.k_ratio == other.k_ratio
                and self.load == other.load and self.loaded_start == other.loaded_start
                and all(np.array_equal(getattr(self, a), getattr(other, a)) for a in arrays)
                and (self.modulus is None) == (other.modulus is None)
                and (self.modulus is None or np.array_equal(self.modulus, other.modulus)))

    def with_load(self, load: float) -> "Scene":
        """The same scene, point loads included, under another top-wall load."""
        return replace(self, load=float(load))

    def with_loads(self, top: float, points: Union[Mapping[int, Sequence[float]], np.ndarray, None] = None) -> "Scene":
        """The same scene under top-wall load ``top`` and point loads ``points``: a mapping
        {0-based particle index: (fx, fy)} or an (n, 2) array (None: no point loads). Raises
        ValueError, naming the value, for a point on a vacancy or outside the scene, or where
        the case's F_i (``top`` minus the points' fy) is not positive."""
        arr = np.zeros((self.n, 2))
        if points is None:
            pass
        elif isinstance(points, Mapping):
            for index, force in points.items():
                i = int(index)
                if i != index or not 0 <= i < self.n:
                    raise ValueError(f"point load on particle index {index!r}: the scene has particles 0..{self.n - 1}")
                fx, fy = (float(v) for v in force)
                arr[i] = (fx, fy)
        else:
            arr = np.array(points, dtype=np.float64)
            if arr.shape != (self.n, 2):
                raise ValueError(f"point loads have shape {arr.shape}, the scene needs ({self.n}, 2)")
        if not np.all(np.isfinite(arr)):
            raise ValueError("point loads must be finite numbers")
        loaded = np.flatnonzero(np.any(arr != 0.0, axis=1))
        on_vacancy = loaded[~self.active[loaded]]
        if on_vacancy.size:
            raise ValueError(f"point load on particle index {int(on_vacancy[0])}, which is a vacancy")
        top = float(top)
        if not (np.isfinite(top) and top > 0.0):
            raise ValueError(f"top-wall load {top!r} must be a positive number")
        scene = replace(self, load=top, points=arr)
        if not scene.f_in > 0.0:
            raise ValueError(f"F_i = top - sum(fy) = {scene.f_in!r} must be positive (top {top!r})")
        return scene


def lattice_scene(
    rows: Sequence[int] = (5, 4, 5, 4, 5),
    k_ratio: float = 3.0,
    load: float = 0.01,
    polydispersity: float = 0.0,
    seed: int = 0,
    top_wall_mass: float | None = None,
    vacancies: Sequence[int] = (),
) -> Scene:
    """Rows from the bottom; long rows touch both side walls, short rows are centred.

    ``vacancies`` are 0-based particle indices removed from the packing (their genome bits are
    ignored). ``polydispersity`` is the relative standard deviation of the diameters, drawn
    from a seeded Generator and clipped to +-3 std; sites stay on the monodisperse lattice.
    """
    rows = tuple(int(r) for r in rows)
    long = max(rows)
    n = sum(rows)
    x = np.empty(n)
    y = np.empty(n)
    p = 0
    for j, r in enumerate(rows):
        offset = 0.5 if r == long else 1.0
        x[p:p + r] = offset + np.arange(r)
        y[p:p + r] = 0.5 + j * SQRT3 / 2
        p += r
    diam = np.ones(n)
    if polydispersity > 0:
        rng = np.random.default_rng(seed)
        diam = 1.0 + polydispersity * np.clip(rng.standard_normal(n), -3, 3)
    radius = diam / 2
    active = np.ones(n, dtype=np.bool_)
    for v in vacancies:
        active[v] = False
    q0 = np.empty(2 * n + 1)
    q0[0:2 * n:2] = x
    q0[1:2 * n:2] = y
    q0[2 * n] = np.max((y + radius)[active])
    mass = np.ones(2 * n + 1)
    mass[2 * n] = float(long if top_wall_mass is None else top_wall_mass)
    bottom = np.arange(rows[0])
    return Scene(rows, radius, q0, mass, active, float(long), float(k_ratio), float(load), bottom)


def paper_scene(load: float = 0.01) -> Scene:
    """The scene of the paper and of ../shared/reference: 23 disks, k_stiff = 3 k_soft."""
    return lattice_scene(load=load)
