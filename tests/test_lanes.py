"""The SIMD-lane kernels must give the one-genome kernels' bits, lane for lane.

The reference each time is the one-genome code path (granforce.dem.forces, linalg, fire,
protocol with lanes off), an independent implementation of the same arithmetic: equality is
exact, not to a tolerance, because a result must not depend on which genomes share a batch.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

import granforce
from granforce.dem.geometry.contacts import SKIN, band_width, build_pairs
from granforce.dem.relax.fire import fire_relax, fire_state
from granforce.dem.relax.flow import FIRST_STEP, GROWTH
from granforce.dem.forces import forces_energy, forces_energy_stiffness, pair_constants
from granforce.dem.relax.lane_fire import FIRE_LANES, LANE_FALLBACK, MIN_BATCH, fire_lanes
from granforce.dem.relax.lane_flow import FLOW_LANES, flow_lanes
from granforce.dem.relax.lanes import (
    cholesky_lanes, forces_lanes, forces_stiffness_lanes, pair_constants_lanes, solve_lanes, wall_candidates,
)
from granforce.dem.linalg.banded import band_cholesky, band_solve
from granforce.dem.relax.md import md_timestep
from granforce.dem.relax.protocol import _flow_start
from tests.conftest import DATA, MULTI_EQUILIBRIUM

HARD = [c["genome"] for c in json.loads((DATA / "fire_md_basins.json").read_text())["patterns"]]
HARD += [g for _, _, g in MULTI_EQUILIBRIUM]


@pytest.fixture(scope="module")
def scene():
    return granforce.paper_scene()


def _stiffness(scene, genomes):
    g = np.stack([granforce.parse_genome(x, scene.n) for x in genomes])
    return np.ascontiguousarray(scene.stiffness(g), dtype=float)


def _lists(scene, q):
    pairs = np.zeros((12 * scene.n + 16, 2), np.int64)
    npairs = build_pairs(q, scene.radius, scene.active, SKIN, pairs, np.zeros(scene.n_dof))
    walls = np.zeros((4 * scene.n, 2), np.int64)
    nwalls = wall_candidates(q, scene.radius, scene.active, scene.width, walls)
    return pairs, npairs, walls, nwalls


def test_force_and_factor_kernels_match_the_one_genome_kernels(scene):
    rng = np.random.default_rng(3)
    lanes = 13  # not a vector width: the remainder loop must be exact too
    genomes = ["".join(map(str, r)) for r in rng.integers(0, 2, (lanes, scene.n))]
    k = _stiffness(scene, genomes)
    fired = granforce.solve(scene, genomes, granforce.SolverSettings(method="fire", tol=1e-3))
    q = fired.q + rng.normal(0.0, 2e-3, fired.q.shape)  # some contacts open, others deeper
    pairs, npairs, walls, nwalls = _lists(scene, scene.q0)
    m, nb = scene.n_dof, band_width(pairs, npairs, scene.q0, scene.radius, scene.active)
    cl = np.zeros((pairs.shape[0], lanes))
    pair_constants_lanes(np.ascontiguousarray(k.T), scene.radius, pairs, npairs, cl)
    f, band, energy, need = np.zeros((m, lanes)), np.zeros((m, nb, lanes)), np.zeros(lanes), np.zeros(lanes, np.int64)
    ql, kl = np.ascontiguousarray(q.T), np.ascontiguousarray(k.T)
    forces_stiffness_lanes(ql, kl, scene.radius, pairs, cl, npairs, walls, nwalls, scene.width, scene.fext, f, band,
                           energy, need)
    f_only = np.zeros((m, lanes))
    forces_lanes(ql, kl, scene.radius, pairs, cl, npairs, walls, nwalls, scene.width, scene.fext, f_only)
    factor = band.copy()
    failed = np.zeros(lanes, np.bool_)
    cholesky_lanes(factor, np.zeros(lanes), np.zeros(lanes), failed)
    x = f.copy()
    solve_lanes(factor, x)
    opened = 0
    for g in range(lanes):
        c = np.zeros(pairs.shape[0])
        pair_constants(k[g], scene.radius, pairs, npairs, c)
        assert np.array_equal(c[:npairs], cl[:npairs, g])
        f1, b1 = np.zeros(m), np.zeros((m, nb))
        e1, need1 = forces_energy_stiffness(q[g], k[g], scene.radius, scene.active, pairs, c, npairs, scene.width,
                                            scene.fext, f1, b1)
        f2 = np.zeros(m)
        forces_energy(q[g], k[g], scene.radius, scene.active, pairs, c, npairs, scene.width, scene.fext, f2)
        assert np.array_equal(f1, f[:, g]) and np.array_equal(b1, band[:, :, g]) and e1 == energy[g]
        assert np.array_equal(f2, f_only[:, g]) and need1 == need[g] == 0
        pivot = band_cholesky(b1, 0.0, 0.0)
        assert (pivot >= 0) == failed[g]
        if pivot < 0:
            band_solve(b1, f1)
            assert np.array_equal(b1, factor[:, :, g]) and np.array_equal(f1, x[:, g])
        opened += int(np.sum(np.array([np.hypot(q[g, 2 * j] - q[g, 2 * i], q[g, 2 * j + 1] - q[g, 2 * i + 1])
                                       for i, j in pairs[:npairs]]) >= 1.0))
    assert opened > 0  # the test saw open candidate pairs, which lanes must add as exact zeros


@pytest.mark.parametrize("tol", [1e-3, 1e-12])
def test_fire_lanes_run_fire_relax_bit_for_bit(scene, tol):
    rng = np.random.default_rng(11)
    genomes = HARD + ["".join(map(str, r)) for r in rng.integers(0, 2, (2 * FIRE_LANES + 5, scene.n))]
    k = _stiffness(scene, genomes)
    rows, m = len(genomes), scene.n_dof
    out = [np.zeros((rows, m)), np.zeros((rows, m)), np.zeros((rows, m)), np.zeros((rows, 7)),
           np.zeros(rows, np.int64), np.zeros(rows, np.int64), np.zeros(rows)]
    dt0 = md_timestep(scene.k_ratio)
    tol_abs = tol * scene.load
    fire_lanes(scene.q0, scene.mass, k, scene.radius, scene.active, scene.width, scene.fext, scene.f_in, dt0, tol_abs,
               2_000_000, *out)
    q_l, v_l, ref_l, st_l, status_l, steps_l, res_l = out
    assert np.all(status_l != LANE_FALLBACK)  # the paper's scene stays on the common path
    pairs = np.zeros((12 * scene.n + 16, 2), np.int64)
    c, ref, f = np.zeros(pairs.shape[0]), np.zeros(m), np.zeros(m)
    for g in range(rows):
        q, v, st = scene.q0.copy(), np.zeros(m), fire_state(dt0, scene.load)
        status, steps, res, _ = fire_relax(q, v, st, scene.mass, k[g], scene.radius, scene.active, pairs, c, -1, ref,
                                           SKIN, scene.width, scene.fext, tol_abs, 2_000_000, f)
        assert (status, steps, res) == (status_l[g], steps_l[g], res_l[g]), genomes[g]
        assert np.array_equal(q, q_l[g]) and np.array_equal(v, v_l[g]) and np.array_equal(st, st_l[g])
        assert np.array_equal(ref, ref_l[g])


def test_flow_lanes_run_the_flow_start_bit_for_bit(scene):
    rng = np.random.default_rng(12)
    genomes = HARD + ["".join(map(str, r)) for r in rng.integers(0, 2, (2 * FLOW_LANES + 31, scene.n))]
    k = _stiffness(scene, genomes)
    rows, m = len(genomes), scene.n_dof
    q_l, status_l, steps_l = np.zeros((rows, m)), np.zeros(rows, np.int64), np.zeros(rows, np.int64)
    tol_abs = 1e-3 * scene.load
    flow_lanes(scene.q0, k, scene.radius, scene.active, scene.width, scene.fext, tol_abs, FIRST_STEP, GROWTH, q_l,
               status_l, steps_l)
    assert np.all(status_l != LANE_FALLBACK)
    pairs = np.zeros((12 * scene.n + 16, 2), np.int64)
    for g in range(rows):
        status, steps, q = _flow_start(scene.q0, k[g], scene.radius, scene.active, scene.width, scene.fext, tol_abs,
                                       pairs, np.zeros(pairs.shape[0]), np.zeros(m))
        assert (status, steps) == (status_l[g], steps_l[g]) and np.array_equal(q, q_l[g]), genomes[g]


@pytest.mark.parametrize("method", ["newton", "fire"])
def test_solve_in_lanes_gives_the_one_genome_results(scene, method):
    rng = np.random.default_rng(13)
    genomes = HARD + ["".join(map(str, r)) for r in rng.integers(0, 2, (150, scene.n))]
    with_lanes = granforce.solve(scene, genomes, granforce.SolverSettings(method=method))
    without = granforce.solve(scene, genomes, granforce.SolverSettings(method=method, lanes=False))
    for field in ("q", "forces", "alt_forces", "status", "residual", "iterations", "stable", "multistable", "doubt",
                  "decided_by_md"):
        assert np.array_equal(getattr(with_lanes, field), getattr(without, field), equal_nan=field != "status"
                              and getattr(without, field).dtype.kind == "f"), field
    if method == "newton":
        assert with_lanes.doubt.any()  # md decided some: the lanes' results feed that path too


def test_a_batch_too_small_for_lanes_is_handed_back_whole(scene):
    rows = MIN_BATCH - 1
    k = _stiffness(scene, ["".join(map(str, r)) for r in np.random.default_rng(14).integers(0, 2, (rows, scene.n))])
    m = scene.n_dof
    out = [np.zeros((rows, m)), np.zeros((rows, m)), np.zeros((rows, m)), np.zeros((rows, 7)),
           np.zeros(rows, np.int64), np.zeros(rows, np.int64), np.zeros(rows)]
    fire_lanes(scene.q0, scene.mass, k, scene.radius, scene.active, scene.width, scene.fext, scene.f_in,
               md_timestep(scene.k_ratio), 1e-5, 2_000_000, *out)
    assert np.all(out[4] == LANE_FALLBACK)
