"""A press gate's search restricted to mirror-symmetric patterns (docs/gates.md, "Gates on the
paper's scene, certified").

Where the scene is its own mirror image, the two inputs are mirror images of each other, the
output disk sits on the mirror axis and the truth table does not change when the inputs swap
(all six named gates), a pattern and its mirror image have the same outputs in every case, case
"01" of one being case "10" of the other. The patterns that are their own mirror image are then
a search space of their own: one gene per orbit of the mirror (a disk on the axis, or a disk and
its image), 13 genes for the paper's 23 disks, 2^13 = 8,192 patterns in place of 2^23. A
symmetric optimum lies in it (AND's does: granforce's certified best AND of the paper's scene is
its own mirror image, an isolated peak whose best neighbour is 17% lower, which neither search
of all 2^23 patterns reaches); an asymmetric one (XOR's) does not, so this is a second search,
not a replacement.

The problem wraps granforce.design.problems.pattern_gate.PatternGateProblem: a design is the
orbit genes, expanded to the whole pattern (``expand``) before every solve, so each value is that
of a full pattern solved as the unrestricted search solves it.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from granforce.design.problems.plain import PlainProblem
from granforce.errors import UserError


def mirror_orbits(rows, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(representatives (m,), orbit of each particle (n,)): an orbit's representative its lower
    particle, orbits in the order of their representatives."""
    from granforce.genome import mirror_permutation

    perm = np.asarray(mirror_permutation(rows))[:n]
    reps = np.flatnonzero(perm >= np.arange(n))
    index = {int(p): o for o, p in enumerate(reps)}
    orbit = np.array([index[int(min(p, perm[p]))] for p in range(n)])
    return reps, orbit


def refuse_asymmetric(problem) -> None:
    """A UserError naming what breaks the symmetry the mirror search needs, else None."""
    from granforce.design.exhaustive import mirror_symmetric
    from granforce.design.gate_measures import truth_table
    from granforce.genome import mirror_permutation

    scene = problem.scene
    perm = np.asarray(mirror_permutation(scene.rows))
    a, b = (int(p) for p in problem.inputs.particles)
    out = int(problem.output[0])
    if not mirror_symmetric(scene):
        raise UserError("a mirror search needs a scene that is its own mirror image (vacancies, sizes and moduli)")
    if perm[a] != b:
        raise UserError(f"a mirror search needs inputs that are mirror images: particles {a + 1} and {b + 1} are not")
    if perm[out] != out:
        raise UserError(f"a mirror search needs its output on the mirror axis: particle {out + 1} is not")
    cases = list(problem.cases)
    for s in problem.specs:
        t = dict(zip(cases, truth_table(s.truth, cases)))
        if t["01"] != t["10"]:
            raise UserError(f"a mirror search needs a truth table that is the same with the inputs swapped: "
                            f"{s.name}'s is not")


class OrbitStiffness:
    """moves()'s view of a case's scene: the modulus of each orbit's representative (both disks of
    an orbit have the same, as the scene is its own mirror image)."""

    def __init__(self, scene, reps: np.ndarray, orbit: np.ndarray):
        self.scene, self.reps, self.orbit = scene, reps, orbit

    def stiffness(self, genomes: np.ndarray) -> np.ndarray:
        g = np.atleast_2d(np.asarray(genomes))[:, self.orbit]
        return self.scene.stiffness(g)[:, self.reps]


@dataclass(eq=False)
class MirrorPatternGate(PlainProblem):
    """``inner`` (a PatternGateProblem) over its mirror-symmetric patterns: a design is one bit per
    mirror orbit (module doc)."""

    inner: object
    reps: np.ndarray = field(init=False)
    orbit: np.ndarray = field(init=False)
    GENOME_KIND = "pattern"

    def __post_init__(self):
        refuse_asymmetric(self.inner)
        self.reps, self.orbit = mirror_orbits(self.inner.scene.rows, self.inner.n)
        # the orbit incidence: a first-order change of the orbit gene moves every member's modulus
        self.incidence = np.zeros((self.inner.n, self.reps.size))
        self.incidence[np.arange(self.inner.n), self.orbit] = 1.0
        self.scenes = {c: OrbitStiffness(s, self.reps, self.orbit) for c, s in self.inner.scenes.items()}

    def __getattr__(self, name):
        # specs, cases, names, maximize, primary, settings, output, ... are the inner problem's
        if name in ("inner", "reps", "orbit", "incidence", "scenes"):
            raise AttributeError(name)
        return getattr(self.inner, name)

    @property
    def n(self) -> int:
        return int(self.reps.size)

    @property
    def constraints(self):
        return None

    @property
    def value_bounds(self) -> list:
        return []

    def expand(self, genes: np.ndarray) -> np.ndarray:
        """The whole patterns ((m, n) uint8) of orbit genes ((m, orbits) or (orbits,))."""
        return np.asarray(genes, np.uint8)[..., self.orbit]

    def case_results(self, genes: np.ndarray) -> dict:
        return self.inner.case_results(self.expand(np.atleast_2d(genes)))

    def evaluator(self, genes: np.ndarray, progress=None):
        return self.inner.evaluator(self.expand(np.atleast_2d(genes)), progress)

    def afpo(self, population: int, rng, rate: float):
        from granforce.search.afpo import Afpo

        return Afpo(self.n, population, self.maximize, self.evaluator, rng, rate, constraints=None)
