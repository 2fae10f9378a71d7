"""Gradient design of a soft/stiff pattern: greedy flips ranked by the adjoint's first-order gain.

At the current pattern one adjoint solve (granforce.dem.static.adjoint) gives dO/dk_p for every particle,
so the first-order change of the objective when particle p flips is dO/dk_p (k_new - k_old). The
flips (or, under count bounds, soft-stiff swaps) are tried truly in the order of that prediction,
and the first one that is better (feasibility first, then the objective) becomes the pattern. A
step that tries ``candidates`` unsolved moves without a gain kicks: ``kick`` random bits of the
best pattern so far flip, and the search goes on from there (iterated local search; every draw
from one seeded generator). Patterns already solved cost nothing again, so the kick and the
ranking never pay twice for a pattern, which is the tabu.

Why flips and not a continuous relaxation (k_p in [1, k_ratio], L-BFGS-B, then binarise and
polish): the solvers take patterns, not moduli in between, and a flip changes k_p by the whole
factor of 3, so the objective of the rounded relaxed optimum is not the relaxed one; the greedy
flips are exact about that, as every move they keep is truly solved. The relaxation was not
tried (docs/design.md, "Gradient design", says what was measured).

An evaluation is one solve of one pattern (all its load cases) or one adjoint (a sparse
factorisation of the Hessian at a solved state), each counted as one whatever it costs, so a
budget says how many times the physics was asked. No finite differences are taken.

The whole state after a step is the current and best patterns, the current state q, the
generator and the archive of every pattern solved, so granforce.pipeline.gradient_run writes it as one
run-file generation and a killed run resumes bitwise.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# a contact of the shielded particle within this fraction of its largest force can overtake it
# after one flip, so it enters the prediction (the max of their linearisations, not the max's)
NEAR = 0.25
# swaps considered under count bounds: pairs of the best-predicted flips each way
SWAP_POOL = 40
# a kick that keeps landing on solved patterns or breaking a constraint is redrawn this often
KICK_DRAWS = 200


@dataclass(frozen=True)
class LinearModel:
    """The objective near a state: ``agg`` over pieces of value + dk . (k_new - k), where agg is
    the max for a contact's largest force and the identity for one piece."""

    values: np.ndarray   # (c,)
    dk: np.ndarray       # (c, n)

    def predict(self, dks: np.ndarray) -> np.ndarray:
        """Predicted objective of each move, ``dks`` (m, n) its change of the moduli."""
        return (self.values[None, :] + dks @ self.dk.T).max(axis=1)


def linear_model(spec, scene, k: np.ndarray, q: np.ndarray) -> LinearModel | None:
    """The first-order model of ``spec`` at state q (moduli k), or None where the adjoint has no
    derivative to give (a particle that lost its wall contact, a count objective, a Hessian
    that is singular at q)."""
    try:
        return _linear_model(spec, scene, k, q)
    except RuntimeError as exc:
        # SuperLU's "exactly singular": a disk held by a single frictionless contact can move
        # across it at no cost (granforce.dem.static.adjoint pins only disks with none), so the state
        # has no unique response and no first-order model; this pattern's moves go in random order
        if "singular" not in str(exc):
            raise
        return None


def _linear_model(spec, scene, k: np.ndarray, q: np.ndarray) -> LinearModel | None:
    from granforce.dem.static import adjoint as adj

    if spec.kind == "force" or (spec.kind == "contact" and spec.measure == "sum"):
        s = adj.sensitivity(scene, k, q, spec)
        if s.reason:
            return None
        return LinearModel(np.array([s.value]), np.nan_to_num(s.dk)[None, :])   # a rattler's modulus enters nothing
    if spec.kind != "contact":
        return None
    n, n_dof = scene.n, scene.n_dof
    f_in = float(getattr(scene, "f_in", scene.load))
    scene, sc, _, _ = adj.carrying(scene, k, q)
    rows = np.flatnonzero(np.isin(sc.i, spec.particles) | np.isin(sc.j, spec.particles))
    if rows.size == 0:
        return None
    top = sc.force[rows].max()
    near = rows[sc.force[rows] >= (1.0 - NEAR) * top]
    dq, dk = adj.contact_gradients(sc, near, n_dof, n)
    lam = _adjoint_solve(scene, k, q, sc, dq.T)
    dk = dk + lam.T @ adj.force_derivatives(sc, n_dof, n)
    return LinearModel(sc.force[near] / f_in, dk / f_in)


def _adjoint_solve(scene, k, q, sc, rhs: np.ndarray) -> np.ndarray:
    """H lambda = rhs (n_dof, m), one factorisation for every column; rattlers and vacancies
    pinned as granforce.dem.static.adjoint.sensitivity pins them (``scene`` and ``sc`` those of
    granforce.dem.static.adjoint.carrying: disks held by a single contact are vacancies there)."""
    from scipy.sparse.linalg import splu

    from granforce.dem.static.adjoint import forceless, hessian

    n_dof = scene.n_dof
    rattlers, _ = forceless(scene, sc)
    free = np.ones(n_dof, bool)
    for p in np.r_[rattlers, np.flatnonzero(~scene.active)].astype(int):
        free[[2 * p, 2 * p + 1]] = False
    h = hessian(scene, k, q)[free][:, free].tocsc()
    lam = np.zeros((n_dof, rhs.shape[1]))
    lam[free] = splu(h).solve(np.ascontiguousarray(rhs[free]))
    return lam


@dataclass
class Candidate:
    genome: np.ndarray
    predicted: float


def moves(genome: np.ndarray, model: LinearModel | None, scene, constraints, maximize: bool,
          rng: np.random.Generator) -> list[np.ndarray]:
    """The neighbours of ``genome`` the constraints allow, best predicted first: single flips,
    and under count or flip bounds soft-stiff swaps as well (a pattern at a bound has no single
    flip that keeps it). Ties in the prediction (no model: all of them) go in a random order."""
    n = genome.size
    k = scene.stiffness(genome[None, :])[0].astype(float)
    flipped = scene.stiffness(1 - genome[None, :])[0].astype(float)
    delta = flipped - k                                  # the change of k_p when p flips
    free = np.ones(n, bool) if constraints is None else constraints.free
    singles = np.flatnonzero(free)
    dks = np.zeros((singles.size, n))
    dks[np.arange(singles.size), singles] = delta[singles]
    sign = 1.0 if maximize else -1.0
    shuffle = rng.permutation(singles.size)
    score = sign * (model.predict(dks) if model is not None else np.zeros(singles.size))
    genomes = np.repeat(genome[None, :], singles.size, axis=0)
    genomes[np.arange(singles.size), singles] ^= 1
    if constraints is not None and constraints.sums:
        # swaps: the best-predicted flips to stiff with the best to soft
        order = np.lexsort((shuffle, -score))
        up = [p for p in singles[order] if genome[p] == 0][:SWAP_POOL]
        down = [p for p in singles[order] if genome[p] == 1][:SWAP_POOL]
        if up and down:
            a, b = np.meshgrid(up, down, indexing="ij")
            a, b = a.ravel(), b.ravel()
            sd = np.zeros((a.size, n))
            sd[np.arange(a.size), a] = delta[a]
            sd[np.arange(a.size), b] = delta[b]
            sg = np.repeat(genome[None, :], a.size, axis=0)
            sg[np.arange(a.size), a] ^= 1
            sg[np.arange(a.size), b] ^= 1
            genomes = np.concatenate([genomes, sg])
            score = np.concatenate([score, sign * (model.predict(sd) if model is not None else np.zeros(a.size))])
            shuffle = np.concatenate([shuffle, singles.size + rng.permutation(a.size)])
        ok = constraints.satisfied(genomes)
        genomes, score, shuffle = genomes[ok], score[ok], shuffle[ok]
    order = np.lexsort((shuffle, -score))
    return [genomes[i] for i in order]


def kick(best: np.ndarray, bits: int, constraints, rng: np.random.Generator, seen) -> np.ndarray:
    """``bits`` random free bits of ``best`` flipped, within the constraints, preferring a
    pattern not solved before (``seen(genome) -> bool``)."""
    n = best.size
    free = np.flatnonzero(np.ones(n, bool) if constraints is None else constraints.free)
    bits = max(1, min(bits, free.size))
    child = best
    for _ in range(KICK_DRAWS):
        child = best.copy()
        child[rng.choice(free, size=bits, replace=False)] ^= 1
        if (constraints is None or constraints.satisfied(child)[0]) and not seen(child):
            return child
    if constraints is not None and not constraints.satisfied(child)[0]:
        return constraints.sample(rng, 1)[0]
    return child


@dataclass
class Step:
    """What one generation of the design did."""

    solves: int = 0
    adjoints: int = 0
    hits: int = 0
    failures: int = 0
    accepted: bool = False
    kicked: bool = False


@dataclass
class Archive:
    """Every pattern solved, in order, with the run's evaluation count at its solve (its id)."""

    n: int
    k: int
    genomes: list = field(default_factory=list)
    objectives: list = field(default_factory=list)
    converged: list = field(default_factory=list)
    generation: list = field(default_factory=list)
    evaluation: list = field(default_factory=list)
    index: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.genomes)

    def add(self, genome, obj, conv, gen, evaluation) -> None:
        self.index[genome.tobytes()] = len(self.genomes)
        self.genomes.append(np.asarray(genome, np.uint8).copy())
        self.objectives.append(np.asarray(obj, float))
        self.converged.append(bool(conv))
        self.generation.append(int(gen))
        self.evaluation.append(int(evaluation))

    def get(self, genome):
        at = self.index.get(genome.tobytes())
        return None if at is None else self.objectives[at]

    def load(self, genomes, objectives, converged, generation, ids) -> None:
        for r in range(len(genomes)):
            self.add(np.asarray(genomes[r], np.uint8), objectives[r], converged[r], generation[r], ids[r])

    def arrays(self, since: int = 0):
        if len(self.genomes) - since <= 0:
            return (np.zeros((0, self.n), np.uint8), np.zeros((0, self.k)), np.zeros(0, bool),
                    np.zeros(0, np.int64), np.zeros(0, np.int64))
        sl = slice(since, None)
        return (np.stack(self.genomes[sl]).astype(np.uint8), np.stack(self.objectives[sl]),
                np.array(self.converged[sl], bool), np.array(self.generation[sl], np.int64),
                np.array(self.evaluation[sl], np.int64))


def evaluations_to_best(objectives: np.ndarray, evaluations: np.ndarray, ok: np.ndarray, value: float,
                        maximize: bool) -> int:
    """The evaluation count at which a run first held ``value`` (its final best): the first
    feasible archive row that reaches it, ``evaluations`` the count at each row's solve."""
    col = np.asarray(objectives, float)
    hit = np.flatnonzero(ok & ((col >= value) if maximize else (col <= value)))
    return int(evaluations[hit[0]]) if hit.size else int(evaluations[-1])


class StaticPhysics:
    """What the design asks of a frictionless problem (granforce.design.problems.patterns): a
    pattern's solve (every load case) and the adjoint's model at its state q."""

    def __init__(self, problem):
        self.prob = problem
        self.spec = problem.specs[problem.primary]

    def solve(self, genome: np.ndarray):
        """(objectives row, converged, q of the objective's case)."""
        from granforce.design.evaluate import simulate_genomes

        prob = self.prob
        sim = simulate_genomes(prob.scenes, genome[None, :], prob.settings, prob.specs, bounds=prob.value_bounds)
        obj = np.column_stack([sim.objectives, sim.bound_values]) if prob.value_bounds else sim.objectives
        conv = bool(sim.converged[0])   # converged and within the contact law's range in every case
        return np.where(conv, obj[0], np.nan), conv, sim.results[self.spec.case].q[0].copy()

    def model(self, genome: np.ndarray, q) -> LinearModel | None:
        from granforce.dem.composed.scene import ComposedScene

        scene = self.scene()
        k = scene.stiffness(genome[None, :])[0].astype(float)
        if isinstance(scene, ComposedScene):
            from granforce.design.sensitivity.composed import composed_linear_model

            return composed_linear_model(self.spec, scene, k, q, self.solve_options())
        return linear_model(self.spec, scene, k, q)

    def scene(self):
        """The scene of the objective's load case, whose state the model is taken at."""
        return self.prob.scenes[self.spec.case]

    def solve_options(self) -> dict:
        """The composed solver's keywords (granforce.dem.composed.static.static_state)."""
        return self.prob.settings.options()

    def stored(self, q) -> np.ndarray:
        """The state as the run file keeps it (gradient/q)."""
        return q

    def restored(self, genome: np.ndarray, q):
        """The state a resumed run rebuilds its model from: the stored q itself."""
        return q


class InPlacePhysics(StaticPhysics):
    """The design under the in-place protocol (granforce.design.problems.in_place, frictionless):
    a pattern's state is its switch in place from the protocol's start, and the model the static
    adjoint at that end state. The end is a minimum of the pattern's own energy, so its response
    to the moduli is the fresh state's formula taken at the state the switch reached."""

    def solve(self, genome: np.ndarray):
        q, forces, ok = self.prob.start.end_state(genome)
        conv = bool(ok and np.isfinite(forces).all())
        row = self.prob.values_of(genome[None, :], forces[None, :], np.array([conv]))[0]
        return row, conv, q

    def scene(self):
        return self.prob.scene

    def solve_options(self) -> dict:
        return self.prob.start.options


def physics_of(problem):
    """The design's physics for ``problem``: a composed scene with friction relaxes along its path
    (granforce.design.friction.gradient), a protocol in place switches from its start, every
    other scene solves statically."""
    if hasattr(problem, "relax"):
        from granforce.design.friction.gradient import FrictionalPhysics

        return FrictionalPhysics(problem)
    if hasattr(problem, "start") and hasattr(problem.start, "end_state"):
        return InPlacePhysics(problem)
    return StaticPhysics(problem)


class GreedyAdjoint:
    """One design run over ``problem`` (granforce.design.problems.patterns.PatternProblem: its scenes, settings, specs,
    value bounds and pattern constraints), advanced a step at a time."""

    def __init__(self, problem, rng: np.random.Generator, budget: int, candidates: int = 8,
                 kick_bits: int | None = None):
        self.prob = problem
        self.rng = rng
        self.budget = int(budget)
        self.candidates = int(candidates)
        n = problem.n
        self.kick_bits = int(kick_bits) if kick_bits else max(2, n // 10)
        self.constraints = None if problem.constraints is None or problem.constraints.empty else problem.constraints
        self.spec = problem.specs[problem.primary]
        self.maximize = bool(problem.maximize[problem.primary])
        self.archive = Archive(n, len(problem.names))
        self.evaluations = 0
        self.cache_hits = 0
        self.not_converged = 0
        self.adjoints = 0
        self.generation = -1
        self.current = self.best = None       # uint8 patterns
        self.current_obj = self.best_obj = None
        self.current_q = None                 # the current pattern's state in the objective's case (physics')
        self.model = None
        self.stalls = 0                       # steps since the current pattern last improved
        self.physics = physics_of(problem)

    # ---- comparisons -----------------------------------------------------------------------

    def _key(self, obj: np.ndarray) -> tuple:
        """Smaller is better: (not converged, bound violation, objective in its sense)."""
        from granforce.search.afpo import bound_violation

        if obj is None or np.isnan(obj).any():
            return (1, 0.0, 0.0)
        v = float(bound_violation(obj[None, :], self.prob.k, self.prob.bound_limits)[0]) if self.prob.value_bounds else 0.0
        x = float(obj[self.prob.primary])
        return (0, v, -x if self.maximize else x)

    def better(self, a, b) -> bool:
        return self._key(a) < self._key(b)

    # ---- evaluations -----------------------------------------------------------------------

    @property
    def left(self) -> int:
        return self.budget - self.evaluations

    def _solve(self, genome: np.ndarray, step: Step):
        """(objectives row, the objective's state or None); NaN row where not converged."""
        row, conv, state = self.physics.solve(genome)
        self.evaluations += 1
        step.solves += 1
        if not conv:
            self.not_converged += 1
            step.failures += 1
        self.archive.add(genome, row, conv, self.generation, self.evaluations)
        return row, (state if conv else None)

    def _adjoint(self, genome: np.ndarray, q, step: Step):
        self.evaluations += 1
        self.adjoints += 1
        step.adjoints += 1
        return self.model_at(genome, q)

    def model_at(self, genome: np.ndarray, state) -> LinearModel | None:
        """The first-order model at pattern ``genome``'s state (uncounted: _adjoint counts it)."""
        return self.physics.model(genome, state)

    def _become(self, genome, obj, q, step: Step) -> None:
        self.current, self.current_obj, self.current_q = genome, obj, q
        if self.best is None or self.better(obj, self.best_obj):
            self.best, self.best_obj = genome, obj
        self.model = self._adjoint(genome, q, step) if self.left > 0 and q is not None else None

    # ---- the design ------------------------------------------------------------------------

    def initial(self, start: np.ndarray | None) -> Step:
        """Generation 0: the start pattern (or a seeded random one), solved, and its adjoint; a
        start that does not converge is replaced by random patterns until one does."""
        from granforce.search.afpo import MAX_INITIAL_ROUNDS

        self.generation = 0
        step = Step()
        genome = start
        for _ in range(MAX_INITIAL_ROUNDS):
            if genome is None:
                genome = self._random()
            obj, q = self._solve(genome, step)
            if q is not None or self.left <= 0:
                break
            genome = None
        else:
            raise RuntimeError(f"none of {MAX_INITIAL_ROUNDS} start patterns converged; check the solver settings")
        self._become(genome, obj, q, step)
        return step

    def _random(self) -> np.ndarray:
        if self.constraints is None:
            return self.rng.integers(0, 2, size=self.prob.n, dtype=np.uint8)
        return self.constraints.sample(self.rng, 1)[0]

    def step(self) -> Step:
        """Try the best-predicted moves truly; the first better one is taken (the archive answers
        the ones solved before). ``candidates`` unsolved tries without a gain end in a kick."""
        self.generation += 1
        step = Step()
        tried = 0
        for g in moves(self.current, self.model, self.prob.scenes[self.spec.case], self.constraints,
                       self.maximize, self.rng):
            known = self.archive.get(g)
            if known is not None:
                step.hits += 1
                self.cache_hits += 1
                if self.better(known, self.current_obj):
                    # solved before (its state is not kept): solve it again only for its adjoint
                    if self.left < 2:
                        return step
                    obj, q = self._solve_again(g, step)
                    self._become(g, obj, q, step)
                    step.accepted = True
                    self.stalls = 0
                    return step
                continue
            if tried >= self.candidates or self.left <= 0:
                break
            tried += 1
            obj, q = self._solve(g, step)
            if q is not None and self.better(obj, self.current_obj):
                self._become(g, obj, q, step)
                step.accepted = True
                self.stalls = 0
                return step
        if self.left <= 0:
            return step
        # no ranked move helped: kick from the best pattern so far
        self.stalls += 1
        step.kicked = True
        g = kick(self.best, self.kick_bits, self.constraints, self.rng, lambda x: self.archive.get(x) is not None)
        known = self.archive.get(g)
        if known is not None:
            if np.isnan(known).any() or self.left < 2:
                return step
            obj, q = self._solve_again(g, step)
        else:
            obj, q = self._solve(g, step)
        if q is not None:
            self._become(g, obj, q, step)
        return step

    def _solve_again(self, genome, step: Step):
        """A solved pattern's state, solved again (counted: it is a solve); the archive keeps
        its first row."""
        _, _, state = self.physics.solve(genome)
        self.evaluations += 1
        step.solves += 1
        return self.archive.get(genome), state

    @property
    def done(self) -> bool:
        return self.left <= 0
