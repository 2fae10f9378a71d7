"""AFPO: its rules against analytic consequences, toy problems with known optima, and the real
cases at reduced budgets against the published optima (../shared/reference/paper_optima.csv)."""
from __future__ import annotations

import copy
import csv
from itertools import combinations

import numpy as np
import pytest

from conftest import REFERENCE
from granforce.search.afpo import Afpo, GenomeCache, mutate, reduce_population
from granforce.search.pareto import dominance_matrix
from granforce.genome import genome_to_str, parse_genome
from granforce.genome import NAMED_GENOMES

TOL = 2e-8  # the published values carry up to ~1e-8 (reference README)


def paper_optimum(name: str) -> float:
    with open(REFERENCE / "paper_optima.csv") as fh:
        return next(float(r["value"]) for r in csv.DictReader(fh) if r["name"] == name)


def onemax(genomes):
    return genomes.sum(axis=1, keepdims=True).astype(float), np.ones(len(genomes), bool)


# ---- mutation ----------------------------------------------------------------------------------

def test_mutation_is_a_binomial_conditioned_on_one_flip():
    n, p, rows = 23, 0.05, 200_000
    rng = np.random.default_rng(0)
    parents = rng.integers(0, 2, size=(rows, n), dtype=np.uint8)
    k = (mutate(parents, p, rng) != parents).sum(axis=1)
    assert k.min() >= 1
    from scipy.stats import binom

    z = 1 - (1 - p) ** n
    expected_mean = n * p / z
    assert k.mean() == pytest.approx(expected_mean, abs=5 * k.std() / np.sqrt(rows))
    for j in (1, 2, 3):
        pj = binom.pmf(j, n, p) / z
        assert np.mean(k == j) == pytest.approx(pj, abs=5 * np.sqrt(pj * (1 - pj) / rows))


# ---- cache -------------------------------------------------------------------------------------

def test_cache_solves_each_distinct_genome_once():
    calls = []

    def evaluator(g):
        calls.append(g.copy())
        return onemax(g)

    rng = np.random.default_rng(1)
    base = rng.integers(0, 2, size=(6, 10), dtype=np.uint8)
    batch1 = base[[0, 1, 1, 2, 0]]
    batch2 = base[[2, 3, 3, 4, 5, 0]]
    cache = GenomeCache(10, 1)
    o1, _ = cache.evaluate(batch1, np.arange(5), 0, evaluator)
    o2, _ = cache.evaluate(batch2, np.arange(5, 11), 1, evaluator)
    solved = np.concatenate(calls)
    assert len(calls) == 2                                   # one batch per call
    assert len(solved) == len(np.unique(solved, axis=0)) == 6
    assert cache.solves == 6 and cache.hits == 11 - 6
    np.testing.assert_array_equal(o1[:, 0], batch1.sum(axis=1))
    np.testing.assert_array_equal(o2[:, 0], batch2.sum(axis=1))


def test_cache_remembers_failures():
    def evaluator(g):
        return np.zeros((len(g), 1)), g[:, 0] == 1

    cache = GenomeCache(3, 1)
    g = np.array([[0, 0, 0], [1, 0, 0], [0, 0, 0]], np.uint8)
    obj, conv = cache.evaluate(g, np.arange(3), 0, evaluator)
    assert conv.tolist() == [False, True, False]
    assert np.isnan(obj[0, 0]) and np.isnan(obj[2, 0])
    cache.evaluate(g, np.arange(3, 6), 1, evaluator)
    assert cache.solves == 2 and cache.failures == 1


# ---- selection ---------------------------------------------------------------------------------

def _removal_frequencies(costs, trials=6000):
    rng = np.random.default_rng(7)
    ids = np.arange(len(costs))
    removed = np.zeros(len(costs))
    for _ in range(trials):
        keep = reduce_population(np.asarray(costs, float), ids, len(costs) - 1, rng)
        removed[np.setdiff1d(ids, keep)] += 1
    return removed / trials


def test_tournaments_pick_uniformly_among_deciding_pairs():
    """A dominates B, C, D; C dominates D; B is incomparable with C and D. Of the six pairs,
    four decide (AB, AC, AD, CD), so one removal takes D with probability 1/2, B and C 1/4."""
    costs = [(0, -3.0), (1, -2.0), (2, -2.5), (3, -2.4)]
    freq = _removal_frequencies(costs)
    se = np.sqrt(0.25 * 0.75 / 6000)
    assert freq[0] == 0
    assert freq[1] == pytest.approx(0.25, abs=5 * se)
    assert freq[2] == pytest.approx(0.25, abs=5 * se)
    assert freq[3] == pytest.approx(0.5, abs=5 * se)


def test_reduction_keeps_the_whole_front_and_the_size():
    rng = np.random.default_rng(3)
    for _ in range(30):
        m, target = 40, 20
        costs = np.column_stack([rng.integers(0, 6, m), -rng.integers(0, 6, m)]).astype(float)
        ids = rng.permutation(m)
        keep = reduce_population(costs, ids, target, rng)
        # brute force: who is dominated by anyone (identical costs: the lower id wins)
        front = [i for i in range(m) if not any(
            (np.all(costs[j] <= costs[i]) and (np.any(costs[j] < costs[i]) or ids[j] < ids[i])) for j in range(m) if j != i)]
        if len(front) <= target:
            assert len(keep) == target and set(front) <= set(keep.tolist())
        else:
            assert len(keep) == target and set(keep.tolist()) <= set(front)


def test_identical_individuals_keep_the_lower_id():
    rng = np.random.default_rng(0)
    keep = reduce_population(np.array([[2.0, -1.0], [2.0, -1.0]]), np.array([9, 4]), 1, rng)
    assert keep.tolist() == [1]


def test_oversized_front_keeps_the_age_ignored_front_first():
    # ten members, each younger and worse than the next: all on the (age, fitness) front
    ages = np.arange(10, dtype=float)
    fitness = np.arange(10, dtype=float)
    costs = np.column_stack([ages, -fitness])
    keep = reduce_population(costs, np.arange(10), 4, np.random.default_rng(0))
    assert len(keep) == 4 and 9 in keep  # the fittest (the only age-ignored optimum) survives
    assert not dominance_matrix(costs[keep]).any()


# ---- the run -----------------------------------------------------------------------------------

def _run(evaluator, seed, P=20, G=30, n=23, maximize=(True,)):
    algo = Afpo(n, P, maximize, evaluator, np.random.default_rng(seed))
    algo.initial()
    history = [copy.deepcopy(algo.population)]
    for _ in range(G - 1):
        algo.step()
        history.append(copy.deepcopy(algo.population))
    return algo, history


def test_age_rules():
    """Ages: gen-0 survivors are as old as the generation; a child is one older than its parent
    was; the only age-0 member of a later generation is its random newcomer (parent -1)."""
    algo, history = _run(onemax, seed=5)
    for g, pop in enumerate(history):
        assert len(pop) == 20 and len(np.unique(pop.ids)) == 20
        assert pop.ages.max() <= g
        if g == 0:
            assert (pop.ages == 0).all() and (pop.parents == -1).all()
            continue
        prev = history[g - 1]
        prev_age = dict(zip(prev.ids.tolist(), prev.ages.tolist()))
        young = pop.ages == 0
        assert young.sum() == 1 and pop.parents[young][0] == -1
        for ident, age, parent in zip(pop.ids, pop.ages, pop.parents):
            if ident in prev_age:
                assert age == prev_age[ident] + 1            # survivors age by one
            elif parent >= 0:
                assert age == prev_age[parent] + 1            # children inherit the aged age
        born = pop.ids >= prev.ids.max() + 1
        assert (pop.ids[born] >= g * 20).all()


def test_same_seed_same_run_and_seeds_differ():
    a, ha = _run(onemax, seed=11, G=15)
    b, hb = _run(onemax, seed=11, G=15)
    c, hc = _run(onemax, seed=12, G=15)
    for x, y in zip(ha, hb):
        np.testing.assert_array_equal(x.genomes, y.genomes)
        np.testing.assert_array_equal(x.ages, y.ages)
    assert any(not np.array_equal(x.genomes, z.genomes) for x, z in zip(ha, hc))


def test_toy_optima():
    """OneMax (optimum: 23 ones) and the distance to a hidden target (optimum 0)."""
    algo, _ = _run(onemax, seed=2, P=20, G=200)
    assert algo.population.objectives.max() == 23
    target = parse_genome("01101001011101000110101")

    def distance(g):
        return (g != target).sum(axis=1, keepdims=True).astype(float), np.ones(len(g), bool)

    algo, _ = _run(distance, seed=3, P=20, G=200, maximize=(False,))
    assert algo.population.objectives.min() == 0
    assert genome_to_str(algo.population.genomes[np.argmin(algo.population.objectives[:, 0])]) == genome_to_str(target)


def test_failed_solves_never_enter_the_population():
    def evaluator(g):
        return g.sum(axis=1, keepdims=True).astype(float), g[:, 0] == 0   # bit 0 set: "no convergence"

    algo, history = _run(evaluator, seed=4, P=16, G=200)
    assert all((pop.genomes[:, 0] == 0).all() for pop in history)
    assert algo.cache.failures > 0
    assert algo.population.objectives.max() == 22


# ---- the real cases at reduced budgets ---------------------------------------------------------

@pytest.mark.parametrize("config,name,objective,P,G", [
    ("configs/feasibility.yaml", "C*", "O0", 50, 60),
    ("configs/case1.yaml", "C1*", "O1", 50, 100),
    ("configs/case2.yaml", "C2*", "O2", 50, 100),
])
def test_reduced_budget_reaches_the_published_optimum(config, name, objective, P, G):
    """P = 50 with G = 60 (feasibility) or G = 100 (Cases I, II) reached the optimum in 9, 10
    and 9 of seeds 1-10 (docs/afpo.md); seed 2, then seed 1, is tried."""
    from conftest import ROOT
    from granforce.config import load_config
    from granforce.pipeline.evolve import evolve

    cfg, text = load_config(ROOT / config)
    target = paper_optimum(name)
    got = []
    for seed in (2, 1):
        s = evolve(cfg, text, seed, None, population=P, generations=G)
        got.append(s.best["objectives"][objective])
        if abs(got[-1] - target) < TOL:
            break
    assert got[-1] == pytest.approx(target, abs=TOL)
    mirror = {"C1*": {NAMED_GENOMES["C1*"], NAMED_GENOMES["C1*m"]}}.get(name, {NAMED_GENOMES[name]})
    assert s.best["genome"] in mirror


@pytest.mark.parametrize("case,start_name,seed", [("case3", "C1*m", 1), ("case4", "C2*", 2)])
def test_bi_objective_front_at_few_flips_is_exact(case, start_name, seed):
    """Cases III and IV at a reduced budget (P = 50, G = 60): the archive front at 0 to 3 flips
    equals the exact best over all 1 + 23 + 253 + 1771 genomes within three flips of the start
    (brute force)."""
    from conftest import ROOT
    from granforce.config import load_config, objective_specs, scene_from_config, solver_settings
    from granforce.pipeline.evolve import evolve
    from granforce.design.evaluate import simulate_genomes

    cfg, text = load_config(ROOT / f"configs/{case}.yaml")
    s = evolve(cfg, text, seed, None, population=50, generations=60)
    start = parse_genome(NAMED_GENOMES[start_name])
    assert s.start == NAMED_GENOMES[start_name]
    near = [start.copy()]
    for k in (1, 2, 3):
        for pos in combinations(range(23), k):
            g = start.copy()
            g[list(pos)] ^= 1
            near.append(g)
    near = np.array(near)
    sim = simulate_genomes(scene_from_config(cfg), near, solver_settings(cfg), objective_specs(cfg))
    value = sim.objectives[:, 0]
    nflips = (near != start).sum(axis=1)
    front = {p.flips: p for p in s.front_archive}
    best_so_far = -np.inf
    for k in (0, 1, 2, 3):
        exact = max(best_so_far, np.nanmax(value[nflips == k]))
        if exact > best_so_far:
            assert front[k].value == pytest.approx(exact, abs=1e-12)
            assert (parse_genome(front[k].genome) != start).sum() == k
        best_so_far = exact
    # the front is sorted by flips and strictly rises
    fl = [p.flips for p in s.front_archive]
    vals = [p.value for p in s.front_archive]
    assert fl == sorted(fl) and all(b > a for a, b in zip(vals, vals[1:]))
    # every final-population point is matched or beaten by the archive front
    for p in s.front_final:
        assert max(q.value for q in s.front_archive if q.flips <= p.flips) >= p.value


# ---- full budgets (make validate) --------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("config,name,objective", [
    ("configs/feasibility.yaml", "C*", "O0"),
    ("configs/case1.yaml", "C1*", "O1"),
    ("configs/case2.yaml", "C2*", "O2"),
])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_paper_budget_ends_on_the_published_optimum(config, name, objective, seed):
    """The paper's budgets (feasibility P = 50, G = 250; Cases I, II P = 100, G = 500) end on
    the published optimum for seeds 1-3 (C1* or its exactly tied mirror C1*m for O1)."""
    from conftest import ROOT
    from granforce.config import load_config
    from granforce.pipeline.evolve import evolve

    cfg, text = load_config(ROOT / config)
    s = evolve(cfg, text, seed, None)
    assert s.best["objectives"][objective] == pytest.approx(paper_optimum(name), abs=TOL)
    mirror = {"C1*": {NAMED_GENOMES["C1*"], NAMED_GENOMES["C1*m"]}}.get(name, {NAMED_GENOMES[name]})
    assert s.best["genome"] in mirror
    assert 0 < s.first_generation_of_best < cfg.afpo.generations


def _published_front_union(case: str) -> dict:
    """Best published value at each flip count over the authors' five final populations."""
    best: dict = {}
    with open(REFERENCE / "pareto_final_populations.csv") as fh:
        for r in csv.DictReader(fh):
            if r["case"] == case:
                k, v = int(r["flips"]), float(r["objective"])
                best[k] = max(best.get(k, -np.inf), v)
    return best


@pytest.mark.slow
@pytest.mark.parametrize("case", ["case3", "case4"])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_paper_budget_bi_objective_front(case, seed):
    """P = 100, G = 500: the archive front has 20 distinct points (0-19 flips) and matches or
    beats, at every flip count, the best of the authors' five final populations."""
    from conftest import ROOT
    from granforce.config import load_config
    from granforce.search.pareto import hypervolume_2d
    from granforce.pipeline.evolve import evolve

    cfg, text = load_config(ROOT / f"configs/{case}.yaml")
    s = evolve(cfg, text, seed, None)
    assert len(s.front_archive) >= 20
    ours = {p.flips: p.value for p in s.front_archive}
    pub = _published_front_union(case)
    for k, v in pub.items():
        reach = max(val for f, val in ours.items() if f <= k)
        assert reach >= v - TOL, (k, reach, v)
    pub_hv = hypervolume_2d(list(pub), list(pub.values()), 24, 0.0)
    assert s.hypervolume_archive >= pub_hv - 1e-7
    # against the exact front of the exhaustive enumeration (granforce/reproduce/data/certified_enumeration.json)
    import json

    exact = json.loads((ROOT / "granforce" / "reproduce" / "data" / "certified_enumeration.json").read_text())[f"front_{case}"]["front"]
    exact_hv = hypervolume_2d([p["flips"] for p in exact], [p["value"] for p in exact], 24, 0.0)
    assert s.hypervolume_archive >= 0.999 * exact_hv


# ---- Ctrl-C inside a long generation -------------------------------------------------------------

def _stop_asked(seconds_ago: float):
    import time

    from granforce.search.stop import listening

    return listening(lambda: time.monotonic() - seconds_ago)


def test_a_large_batch_is_evaluated_in_chunks_and_stops_between_them():
    from granforce.search.afpo import EVALUATE_CHUNK

    g = np.unpackbits(np.arange(3000, dtype=">u4").view(np.uint8).reshape(-1, 4), axis=1)[:, -23:]
    sizes = []

    def evaluator(batch):
        sizes.append(len(batch))
        return batch.sum(axis=1, keepdims=True).astype(float), np.ones(len(batch), bool)

    obj, conv = GenomeCache(23, 1).evaluate(g, np.arange(3000), 0, evaluator)
    assert sizes == [EVALUATE_CHUNK, EVALUATE_CHUNK, 3000 - 2 * EVALUATE_CHUNK]
    np.testing.assert_array_equal(obj[:, 0], [bin(i).count("1") for i in range(3000)])
    sizes.clear()
    with _stop_asked(10.0), pytest.raises(KeyboardInterrupt):
        GenomeCache(23, 1).evaluate(g, np.arange(3000), 0, evaluator)
    assert sizes == [EVALUATE_CHUNK]   # the rest of the generation was never solved


def test_tournaments_stop_when_a_stop_has_waited_past_the_grace():
    rng = np.random.default_rng(3)
    costs = np.column_stack([rng.integers(0, 9, 400).astype(float), rng.random(400)])
    with _stop_asked(10.0), pytest.raises(KeyboardInterrupt):
        reduce_population(costs, np.arange(400), 200, np.random.default_rng(0))
    with _stop_asked(10.0), pytest.raises(KeyboardInterrupt):
        dominance_matrix(costs)
    # a stop asked just now lets a short generation finish, as it always did
    with _stop_asked(0.0):
        kept = reduce_population(costs, np.arange(400), 200, np.random.default_rng(0))
    np.testing.assert_array_equal(kept, reduce_population(costs, np.arange(400), 200, np.random.default_rng(0)))
