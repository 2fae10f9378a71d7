"""Every soft/stiff pattern of a scene, mirror pairs solved once, with certified optima.

Pattern index <-> genome: bit p of the index (least significant first) is character p of the
genome, i.e. particle p+1 (1 = stiff). The mirror image of a pattern reverses each row.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Callable, Sequence

import numpy as np

from granforce.dem.scene import Scene
from granforce.dem.solve import SolverSettings, solve
from granforce.design.objectives import POWER_COLUMN, ObjectiveSpec
from granforce.search.pareto import hypervolume_2d
from granforce.genome import genome_to_str, mirror_permutation

# The default solver agrees with md to about 1e-10 (granforce bench, docs/performance.md);
# every pattern within this margin of an optimum is re-solved with md.
CERTIFY_MARGIN = 1e-8
TIE_TOL = 1e-9
CHUNK = 1 << 15


def genomes_of(indices: np.ndarray, n: int) -> np.ndarray:
    return ((np.asarray(indices, dtype=np.int64)[:, None] >> np.arange(n)) & 1).astype(np.uint8)


def index_of(genome: np.ndarray) -> int:
    return int(indices_of(np.asarray(genome)[None, :])[0])


def indices_of(genomes: np.ndarray) -> np.ndarray:
    """The pattern index of each row of a (g, n) genome stack (the inverse of genomes_of)."""
    g = np.asarray(genomes, dtype=np.int64)
    return (g << np.arange(g.shape[1])).sum(axis=1)


def mirror_indices(indices: np.ndarray, rows: Sequence[int]) -> np.ndarray:
    perm = mirror_permutation(rows)
    idx = np.asarray(indices, dtype=np.int64)
    out = np.zeros_like(idx)
    for p, mp in enumerate(perm):
        out |= ((idx >> p) & 1) << int(mp)
    return out


def canonical_indices(n: int, rows: Sequence[int]) -> np.ndarray:
    """One index of every mirror pair (the smaller), palindromes included once."""
    idx = np.arange(1 << n, dtype=np.int64)
    return idx[idx <= mirror_indices(idx, rows)]


@dataclass(frozen=True, eq=False)
class Enumeration:
    rows: tuple[int, ...]
    forces: np.ndarray       # (2^n, n_bottom) F_o,p / F_i; NaN where not converged
    converged: np.ndarray    # (2^n,)
    flagged: np.ndarray      # (2^n,) another equilibrium was seen (the solver's doubt flag)
    multistable: np.ndarray  # (2^n,)
    solved: int              # patterns actually solved (mirror pairs once)
    seconds: float
    extra: dict = field(default_factory=dict)  # per-particle contact-report columns, see ``column_key``
    feasible: np.ndarray | None = None         # (2^n,) the patterns the constraints allow (None: all)
    symmetric: bool = True                      # mirror pairs were solved once (scene and constraints symmetric)

    @property
    def allowed(self) -> np.ndarray:
        return np.ones(self.forces.shape[0], bool) if self.feasible is None else self.feasible


def column_key(spec: ObjectiveSpec, p: int) -> str:
    """The name of the enumeration column a quantity reads for (0-based) particle p (a
    holding power is the pattern's, whatever p)."""
    if spec.kind == "power":
        return POWER_COLUMN
    if spec.kind == "contact":
        return f"contact_{spec.measure}_{p + 1}"
    return f"wall_{spec.wall}_{p + 1}"


def _mirror_key(key: str, rows) -> str:
    """The column that holds ``key``'s value of the mirror pattern (the heat model is as
    mirror-symmetric as the lattice, so a holding power is its mirror image's)."""
    if key == POWER_COLUMN:
        return key
    head, p = key.rsplit("_", 1)
    mp = int(mirror_permutation(rows)[int(p) - 1]) + 1
    head = {"wall_left": "wall_right", "wall_right": "wall_left"}.get(head, head)
    return f"{head}_{mp}"


def columns_needed(specs, rows=None) -> list[str]:
    """The columns the quantities read; with ``rows``, their mirror columns too (for a case
    that is read off its mirror image's enumeration)."""
    keys = {column_key(s, p) for s in specs if s.needs_loads for p in s.particles}
    keys |= {POWER_COLUMN for s in specs if s.kind == "power"}
    if rows is not None:
        keys |= {_mirror_key(k, rows) for k in keys}
    return sorted(keys)


def _column_values(key: str, loads) -> np.ndarray:
    if key == POWER_COLUMN:
        return loads.extra[key]
    head, p = key.rsplit("_", 1)
    p = int(p) - 1
    if head == "contact_max":
        return loads.contact_max[:, p]
    if head == "contact_sum":
        return loads.contact_sum[:, p]
    return loads.wall(head.removeprefix("wall_"))[:, p]


def estimate_seconds(scene: Scene, settings: SolverSettings, threads: int, sample: int | None = None,
                     seed: int = 0) -> float:
    """Wall time to solve one of every mirror pair on ``threads`` threads, timed on a random
    sample. The sample is a full lane chunk per thread: a smaller one skips the SIMD lanes that
    the enumeration's chunks run in, and overestimated it 3-4 times (1.3 h against about 25 min)."""
    from granforce.dem.relax.batch import LANE_CHUNK

    sample = sample or LANE_CHUNK * max(1, threads)
    g = np.random.default_rng(seed).integers(0, 2, (sample, scene.n)).astype(np.uint8)
    solve(scene, g[:2], settings)
    t = time.perf_counter()
    solve(scene, g, settings)
    return (time.perf_counter() - t) / sample * (1 << scene.n) / 2


@dataclass(frozen=True, eq=False)
class SolvedRows:
    """What the solves of a run of consecutive patterns, in the enumeration's solving order
    (``solving_order``), gave: enough to fill the table without solving them again, so that a
    killed enumeration continues where it stopped (granforce.io.enumerate_progress)."""
    forces: np.ndarray        # (rows, n_bottom) F_o,p / F_i; NaN where not converged
    converged: np.ndarray     # (rows,)
    doubt: np.ndarray         # (rows,) another equilibrium was seen
    multistable: np.ndarray   # (rows,)
    columns: dict             # every column the table or its mirror half reads, by name
    seconds: float = 0.0      # solving time of these rows

    @property
    def count(self) -> int:
        return int(self.converged.size)


def solving_order(scene: Scene, constraints=None) -> tuple[np.ndarray, np.ndarray | None, bool]:
    """The patterns an enumeration solves, in order (one of every mirror pair where the scene
    and the constraints are mirror-symmetric); the patterns allowed (None: all); symmetric."""
    total = 1 << scene.n
    feasible = None
    symmetric = mirror_symmetric(scene) and (constraints is None or constraints_symmetric(constraints, scene.rows))
    if constraints is not None and not constraints.empty:
        feasible = np.zeros(total, bool)
        for idx in constraints.feasible_indices():
            feasible[idx] = True
        todo = np.flatnonzero(feasible)
    else:
        todo = np.arange(total, dtype=np.int64)
    if symmetric:
        todo = todo[todo <= mirror_indices(todo, scene.rows)]
    return todo, feasible, symmetric


def column_sources(columns: Sequence[str], rows, symmetric: bool) -> list[str]:
    """The columns a solve must report for a table with ``columns``: with mirror pairs solved
    once, the mirror image's value at a particle is this pattern's at the mirrored particle."""
    keys = set(columns)
    if symmetric:
        keys |= {_mirror_key(k, rows) for k in columns}
    return sorted(keys)


def enumerate_patterns(scene: Scene, settings: SolverSettings | None = None,
                       progress: Callable[[int, int], None] | None = None, chunk: int = CHUNK,
                       executor=None, columns: Sequence[str] = (), constraints=None,
                       done: SolvedRows | None = None,
                       keep: Callable[[int, SolvedRows], None] | None = None, thermal=None) -> Enumeration:
    """Solve every pattern (every one the ``constraints`` allow), mirror pairs once where the
    scene and the constraints are mirror-symmetric; ``columns`` (see ``column_key``) are kept
    from each state's contact report beside the bottom-wall forces. ``done``: the first rows of
    the solving order, solved before (a resumed run); ``keep(start, rows)`` is handed the rows
    of every chunk once it is solved; ``thermal``: the heat model's constants, where a column is
    the holding power."""
    from granforce.dem.geometry.network import particle_loads

    settings = settings or SolverSettings()
    run = solve if executor is None else (lambda sc, g, st: executor.solve(sc, g, st))
    n = scene.n
    total = 1 << n
    forces = np.full((total, scene.n_bottom), np.nan)
    converged = np.zeros(total, bool)
    flagged = np.zeros(total, bool)
    multi = np.zeros(total, bool)
    extra = {key: np.full(total, np.nan) for key in columns}
    todo, feasible, symmetric = solving_order(scene, constraints)
    sources = column_sources(columns, scene.rows, symmetric)

    def store(idx, rows: SolvedRows):
        everyone = np.ones(idx.size, bool)
        targets = [(idx, everyone, rows.forces, {k: k for k in columns})]
        if symmetric:
            mirrored = mirror_indices(idx, scene.rows)
            # a palindrome is its own mirror image: it keeps its own solve's values, which the
            # mirrored ones equal only to round-off (the solver is mirror-symmetric to round-off)
            targets.append((mirrored, mirrored != idx, rows.forces[:, ::-1],
                            {k: _mirror_key(k, scene.rows) for k in columns}))
        for target, mask, values, keys in targets:
            target = target[mask]
            forces[target] = values[mask]
            converged[target] = rows.converged[mask]
            flagged[target] = rows.doubt[mask]
            multi[target] = rows.multistable[mask]
            for key, source in keys.items():
                extra[key][target] = rows.columns[source][mask]

    first = 0
    before = 0.0
    if done is not None and done.count:
        first, before = done.count, done.seconds
        store(todo[:first], done)
        if progress:
            progress(first, todo.size)
    t0 = time.perf_counter()
    for start in range(first, todo.size, chunk):
        t_chunk = time.perf_counter()
        idx = todo[start:start + chunk]
        genomes = genomes_of(idx, n)
        r = run(scene, genomes, settings)
        loads = particle_loads(scene, genomes, r.q) if columns else None
        if POWER_COLUMN in sources:
            from granforce.design.heat import holding_power

            loads.extra[POWER_COLUMN] = holding_power(thermal, scene, genomes, r.q)[0]
        # a state past the contact law's range is no value, as a saddle is none (docs/solver.md)
        rows = SolvedRows(np.where(r.usable[:, None], r.forces, np.nan), r.usable, r.doubt, r.multistable,
                          {key: np.where(r.usable, _column_values(key, loads), np.nan) for key in sources},
                          time.perf_counter() - t_chunk)
        store(idx, rows)
        if keep:
            keep(start, rows)
        if progress:
            progress(min(start + chunk, todo.size), todo.size)
    return Enumeration(tuple(scene.rows), forces, converged, flagged, multi, int(todo.size),
                       before + time.perf_counter() - t0, extra, feasible, symmetric)


def solved_cases(scenes: Sequence[Scene]) -> list[int]:
    """The load cases an enumeration solves: a case that is the mirror image of an earlier one
    is read off that case's table instead."""
    return [c for c, sc in enumerate(scenes) if not any(mirror_cases(scenes[d], sc) for d in range(c))]


def enumerate_cases(scenes: Sequence[Scene], specs, settings: SolverSettings | None = None,
                    progress: Callable[[int, int], None] | None = None, chunk: int = CHUNK, executor=None,
                    constraints=None, done: dict | None = None,
                    keep: Callable[[int, int, SolvedRows], None] | None = None) -> list[Enumeration]:
    """Every load case's enumeration (``enumerate_patterns``), keeping the columns that the
    objectives ``specs`` read, of this case and of the mirror-image cases read off it. ``done``:
    {case: SolvedRows} of a resumed run; ``keep(case, start, rows)`` gets every solved chunk."""
    enums = []
    solved = solved_cases(scenes)
    for c, sc in enumerate(scenes):
        if c not in solved:
            twin = next(d for d in range(c) if mirror_cases(scenes[d], sc))
            enums.append(mirrored_enumeration(enums[twin]))
            continue
        mine = [s for s in specs if s.solved and s.case == c]
        later = [s for s in specs if s.solved and s.case > c and mirror_cases(sc, scenes[s.case])]
        cols = sorted(set(columns_needed(mine)) | set(columns_needed(later, sc.rows)))
        thermal = next((s.thermal for s in specs if s.kind == "power"), None)
        enums.append(enumerate_patterns(sc, settings, progress, chunk=chunk, executor=executor, columns=cols,
                                        constraints=constraints, done=(done or {}).get(c),
                                        keep=None if keep is None else partial(keep, c), thermal=thermal))
    return enums


def mirror_symmetric(scene: Scene) -> bool:
    """The scene and its loads are their own mirror image (the lattice always is; vacancies,
    diameters and point loads, their fx reversed, must be too)."""
    perm = mirror_permutation(scene.rows)
    n = scene.n
    x, y = scene.q0[0:2 * n:2], scene.q0[1:2 * n:2]
    # the positions too: a scene from a file of disks (rows (n,)) is a lattice's mirror only by chance
    if not (np.allclose(scene.width - x[perm], x, rtol=0, atol=1e-12) and np.array_equal(y[perm], y)):
        return False
    modulus = getattr(scene, "modulus", None)
    if modulus is not None and not np.array_equal(modulus[perm], modulus):
        return False
    points = getattr(scene, "points", None)
    same_points = points is None or bool(np.array_equal(points[perm] * np.array([-1.0, 1.0]), points))
    return bool(np.array_equal(scene.active, scene.active[perm]) and np.array_equal(scene.radius, scene.radius[perm])
                and same_points)


def mirror_cases(a: Scene, b: Scene) -> bool:
    """Scene b is scene a's mirror image (the same lattice and top load, the point loads
    mirrored with their fx reversed): b's value of a pattern is a's of the mirror pattern."""
    perm = mirror_permutation(a.rows)
    pa = getattr(a, "points", None)
    pb = getattr(b, "points", None)
    pa = np.zeros((a.n, 2)) if pa is None else pa
    pb = np.zeros((b.n, 2)) if pb is None else pb
    return bool(a.load == b.load and np.array_equal(a.radius, b.radius) and np.array_equal(a.active, b.active)
                and np.array_equal(a.radius, a.radius[perm]) and np.array_equal(a.active, a.active[perm])
                and np.array_equal(pb, pa[perm] * np.array([-1.0, 1.0])))


def mirrored_enumeration(enum: Enumeration) -> Enumeration:
    """The enumeration of the mirror-image scene, read off ``enum`` without a solve: pattern
    i there is pattern mirror(i) here, every per-particle column at the mirrored particle."""
    total = enum.forces.shape[0]
    m = mirror_indices(np.arange(total, dtype=np.int64), enum.rows)
    extra = {key: enum.extra[_mirror_key(key, enum.rows)][m] for key in enum.extra
             if _mirror_key(key, enum.rows) in enum.extra}
    return Enumeration(enum.rows, enum.forces[m][:, ::-1], enum.converged[m], enum.flagged[m], enum.multistable[m],
                       0, 0.0, extra, None if enum.feasible is None else enum.feasible[m], enum.symmetric)


def constraints_symmetric(constraints, rows) -> bool:
    """The constraints allow a pattern exactly when they allow its mirror image."""
    perm = mirror_permutation(rows)
    fixed = constraints.fixed
    if any(fixed.get(int(perm[p])) != bit for p, bit in fixed.items()):
        return False
    for b in constraints.sums:
        if not (set(perm[b.sites].tolist()) == set(b.sites.tolist())
                and np.array_equal(b.ref[perm][b.sites], b.ref[b.sites])):
            return False
    return True


@dataclass
class Certificate:
    name: str
    value: float
    genome: str
    mirror: str | None              # None where the scene, loads or constraints are not mirror-symmetric
    ties: int                       # patterns within TIE_TOL of the optimum (a mirror pair counts 2)
    candidates: int                 # patterns within CERTIFY_MARGIN re-solved with md
    md_max_difference: float        # largest |default - md| among them
    how: str
    top: list = field(default_factory=list)  # [(genome, value)] best few after certification


def _md_values(scene, indices, spec, settings):
    from granforce.design.evaluate import simulate_genomes

    if not spec.solved:
        return pattern_values(spec, np.asarray(indices, np.int64))
    md = replace(settings, method="md", tol=1e-12, probe=False)
    # ``scene`` is the spec's own load case, the only one solved here
    sim = simulate_genomes(scene, genomes_of(indices, scene.n), md, [replace(spec, case=0)])
    return sim.objectives[:, 0]


def _site_mask(particles) -> int:
    return int(sum(1 << int(p) for p in particles))


def pattern_values(spec: ObjectiveSpec, idx: np.ndarray) -> np.ndarray:
    """A count or flips quantity straight from pattern indices (bit p = particle p, 1 = stiff)."""
    idx = np.asarray(idx, np.int64)
    if spec.kind == "flips":
        return np.bitwise_count(idx ^ index_of(spec.start)).astype(float)
    stiff = np.bitwise_count(idx & _site_mask(spec.particles)).astype(float)
    return stiff if spec.of == "stiff" else len(spec.particles) - stiff


def certify_optimum(scene: Scene, enum: Enumeration, spec: ObjectiveSpec, settings: SolverSettings | None = None,
                    margin: float = CERTIFY_MARGIN) -> Certificate:
    """The optimum of a force objective, its ties, certified by md on every close candidate."""
    settings = settings or SolverSettings()
    values = objective_values(spec, enum)
    sign = 1.0 if spec.maximize else -1.0
    score = np.where(np.isnan(values), -np.inf, sign * values)
    best = np.nanmax(score)
    close = np.flatnonzero(score >= best - margin)
    unconverged = np.flatnonzero(~enum.converged & enum.allowed)
    cand = np.unique(np.concatenate([close, unconverged]))
    md_vals = _md_values(scene, cand, spec, settings)
    diff = np.abs(md_vals - values[cand])
    md_score = np.where(np.isnan(md_vals), -np.inf, sign * md_vals)
    md_best = np.max(md_score)
    winners = cand[md_score >= md_best - TIE_TOL]
    winner = int(winners.min())
    mirror = int(mirror_indices(np.array([winner]), scene.rows)[0]) if enum.symmetric else None
    if mirror is not None and not enum.allowed[mirror]:   # a table read under constraints that break the symmetry
        mirror = None
    order = np.argsort(-md_score)[:10]
    what = "mirror-distinct patterns" if enum.symmetric else "patterns"
    allowed = "" if enum.feasible is None else " the constraints allow"
    # a mirrored load case solves nothing itself: its values are its mirror image's (mirrored_enumeration)
    source = (f"default solver on all {solves_behind(enum)} {what}{allowed}" if enum.solved else
              f"default solver on the mirror-image load case, read off its table{allowed}")
    how = (f"{source}; the {cand.size} patterns within "
           f"{margin:g} of the optimum (and any unconverged) re-solved with md from the touching lattice")
    return Certificate(spec.name, float(sign * md_best), genome_to_str(genomes_of([winner], scene.n)[0]),
                       None if mirror is None else genome_to_str(genomes_of([mirror], scene.n)[0]),
                       int(winners.size), int(cand.size),
                       float(np.nanmax(diff)) if np.isfinite(diff).any() else 0.0, how,
                       [(genome_to_str(genomes_of([cand[i]], scene.n)[0]), float(md_vals[i])) for i in order])


def solves_behind(enum: Enumeration) -> int:
    """How many of the default solver's solves the allowed patterns' values rest on (one of each
    mirror pair where the table solved pairs once). A table read under constraints, or narrowed
    by bounds, rests on fewer solves than the run that made it did (``enum.solved``)."""
    if enum.feasible is None:
        return enum.solved
    idx = np.flatnonzero(enum.feasible)
    if enum.symmetric:
        idx = np.unique(np.minimum(idx, mirror_indices(idx, enum.rows)))
    return int(idx.size)


def _power_column(spec: ObjectiveSpec, enum: Enumeration) -> np.ndarray:
    if POWER_COLUMN not in enum.extra:
        from granforce.errors import UserError

        raise UserError(f"{spec.name}: the enumeration holds no holding power (enumerate with a power objective "
                        "or constraints.thermal in the config)")
    return enum.extra[POWER_COLUMN]


def within_bounds(enum: Enumeration, bounds) -> Enumeration:
    """The enumeration with only the patterns whose solved quantities lie within ``bounds``
    ((spec, lo, hi), kind power: a holding power, inf where a pattern cannot be held) allowed."""
    ok = enum.allowed.copy()
    for spec, lo, hi in bounds:
        v = _power_column(spec, enum)
        ok &= (v >= lo) & (v <= hi)
    return replace(enum, feasible=ok)


def objective_values(spec: ObjectiveSpec, enum: Enumeration) -> np.ndarray:
    """Every pattern's value of a quantity; NaN where not solved, not converged or not allowed."""
    from granforce.design.objectives import geometric_mean

    if not spec.solved:
        values = pattern_values(spec, np.arange(enum.forces.shape[0], dtype=np.int64))
    elif spec.kind == "force" and spec.wall == "bottom":
        values = geometric_mean(enum.forces[:, list(spec.particles)])
    elif spec.kind == "power":
        values = _power_column(spec, enum)
    else:
        missing = [column_key(spec, p) for p in spec.particles if column_key(spec, p) not in enum.extra]
        if missing:
            from granforce.errors import UserError

            raise UserError(f"objective {spec.name}: the enumeration holds no column {missing[0]} (enumerate with "
                            "this objective in the config, or a config that lists it)")
        cols = np.column_stack([enum.extra[column_key(spec, p)] for p in spec.particles])
        values = geometric_mean(cols) if spec.kind == "force" else cols.max(axis=1)
    if enum.feasible is not None:
        values = np.where(enum.feasible, values, np.nan)
    return values


def exact_front(scene: Scene, enum: Enumeration, force_spec: ObjectiveSpec, start: np.ndarray,
                settings: SolverSettings | None = None, margin: float = CERTIFY_MARGIN) -> list[dict]:
    """The exact Pareto front of (force up, flips from ``start`` down), as the paper's Cases
    III and IV pose it: entries {genome, flips, value}."""
    from granforce.design.objectives import ObjectiveSpec as Spec

    flips = Spec("flips", "flips", start=np.asarray(start, np.uint8), maximize=False)
    front = pareto_front(scene, [enum], [force_spec, flips], settings, margin)
    return [{"genome": p["genome"], "flips": p["objectives"]["flips"], "value": p["objectives"][force_spec.name]}
            for p in front]


def _signed(spec, values):
    """Costs (minimised) of a quantity's values; +inf where not a value."""
    return np.where(np.isnan(values), np.inf, -values if spec.maximize else values)


def pareto_front(scenes, enums, specs, settings: SolverSettings | None = None,
                 margin: float = CERTIFY_MARGIN) -> list[dict]:
    """The exact Pareto front of two objectives over every allowed pattern, each value
    md-certified: ``scenes``/``enums`` per load case (a Scene and an Enumeration may be given
    for one case). With a count or flips objective: for each of its values the best of the
    other, md re-solving every pattern within ``margin`` of that best, kept where it beats
    every better count. With two solved objectives: every pattern that no other beats by more
    than ``margin`` in both is re-solved with md, and the front is taken over md's values.
    Entries are {genome, objectives: {name: value}}, from the best count or flips value on
    (with two solved objectives, from the best of the first)."""
    settings = settings or SolverSettings()
    scenes = scenes if isinstance(scenes, (list, tuple)) else [scenes]
    a, b = specs
    enum0 = enums[0]
    n = scenes[0].n
    vals = [objective_values(s, enums[s.case] if s.solved else enum0) for s in specs]
    allowed = enum0.allowed & np.isfinite(vals[0]) & np.isfinite(vals[1])
    idx = np.flatnonzero(allowed)
    if idx.size == 0:
        return []
    cost = [_signed(s, v[idx]) for s, v in zip(specs, vals)]
    integer = [c for c, s in enumerate(specs) if s.integer]
    if integer:
        ci = integer[0]
        co = 1 - ci
        levels = np.unique(cost[ci])
        rows = []
        best = np.inf
        for level in levels:
            at = np.flatnonzero(cost[ci] == level)
            top = cost[co][at].min()
            cand = idx[at[cost[co][at] <= top + margin]]
            md = _md_values(scenes[specs[co].case], cand, specs[co], settings)
            md_cost = _signed(specs[co], md)
            k = int(np.argmin(md_cost))
            if md_cost[k] < best - TIE_TOL:
                rows.append((int(cand[k]), {specs[ci].name: float(vals[ci][cand[k]]), specs[co].name: float(md[k])}))
                best = md_cost[k]
    else:
        order = np.argsort(cost[0], kind="stable")
        c0, c1 = cost[0][order], cost[1][order]
        prefix = np.minimum.accumulate(c1)
        # the best c1 among patterns better than this one by more than margin in c0
        better = np.searchsorted(c0, c0 - margin, side="left")
        beaten = np.where(better > 0, prefix[np.maximum(better - 1, 0)], np.inf) < c1 - margin
        cand = idx[order[~beaten]]
        md = [_md_values(scenes[s.case], cand, s, settings) for s in specs]
        mc = [_signed(s, v) for s, v in zip(specs, md)]
        from granforce.search.pareto import non_dominated

        keep = np.flatnonzero(non_dominated(np.column_stack(mc), cand))
        keep = keep[np.lexsort((mc[1][keep], mc[0][keep]))]
        rows = [(int(cand[k]), {specs[0].name: float(md[0][k]), specs[1].name: float(md[1][k])}) for k in keep]
    out = []
    for i, objectives in rows:
        for s in specs:
            if s.integer:
                objectives[s.name] = int(round(objectives[s.name]))
        out.append({"genome": genome_to_str(genomes_of([i], n)[0]), "objectives": objectives})
    return out


def front_hypervolume(front: Sequence[dict], ref_flips: float = 24.0, ref_value: float = 0.0) -> float:
    """Area a (flips down, value up) front dominates above the reference point."""
    if not front:
        return 0.0
    flips = np.array([p["flips"] for p in front], float)
    value = np.array([p["value"] for p in front], float)
    return hypervolume_2d(flips, value, ref_flips, ref_value)
