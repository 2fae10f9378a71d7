"""Patterns where FIRE from the touching lattice ends in another basin than the paper's md.

Found by solving all 2^23 patterns three ways and running md wherever the three disagreed
(tests/data/fire_md_basins.json says how). The default must report md's state, and say that
it doubted. Four of the 18 (no soft mode, and the static start agrees with FIRE) are seen
only by the gradient flow, which is why every state now gets it.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

import granforce
from conftest import DATA

CASES = json.loads((DATA / "fire_md_basins.json").read_text())["patterns"]


@pytest.fixture(scope="module")
def scene():
    return granforce.paper_scene()


def test_the_cases_are_real_basin_differences():
    # the published md state differs from FIRE's by far more than any solver tolerance
    for c in CASES:
        assert np.abs(np.subtract(c["md"], c["fire"])).max() > 1e-4


@pytest.mark.parametrize("case", CASES, ids=[c["genome"] for c in CASES])
def test_default_reports_md_state_where_fire_goes_elsewhere(scene, case):
    r = granforce.solve(scene, case["genome"])
    assert r.converged[0] and r.stable[0]
    np.testing.assert_allclose(r.forces[0], case["md"], atol=1e-9)
    assert r.doubt[0]


def test_fire_alone_lands_elsewhere(scene):
    # the plain relaxer keeps its own basin: the reason the default asks for a second opinion
    genomes = [c["genome"] for c in CASES[:4]]
    r = granforce.solve(scene, genomes, granforce.SolverSettings(method="fire"))
    for row, c in enumerate(CASES[:4]):
        np.testing.assert_allclose(r.forces[row], c["fire"], atol=1e-8)


# md's creep limit against md run to the end. Each pattern here is one where a cheaper
# continuation (a hand-over at 1e-3 or 3e-4 F_i, or steps growing by 1.5) lands in another
# basin; with a mirror each, to catch a left-right bias.
CREEPERS = ["00100110000010000110100", "00101111100011111010100", "00111011101100100101000",
            "11100100101110100111100"]


@pytest.mark.parametrize("genome", CREEPERS + [g[::-1] for g in CREEPERS])
def test_md_decides_lands_where_md_run_to_the_end_lands(scene, genome):
    from granforce.dem.relax.md import md_timestep
    from granforce.dem.relax.protocol import md_decides

    full = granforce.solve(scene, genome, granforce.SolverSettings(method="md", tol=1e-12))
    assert full.converged[0]
    k = scene.stiffness(granforce.parse_genome(genome, scene.n)[None, :])[0].astype(float)
    q = scene.q0.copy()
    cap = 12 * scene.n + 16
    status, steps, res, npairs = md_decides(
        q, scene.mass, k, scene.radius, scene.active, scene.width, scene.fext, scene.f_in, md_timestep(scene.k_ratio),
        1e-12 * scene.load, 2_000_000, np.zeros((cap, 2), np.int64), np.zeros(cap), np.zeros(q.size),
        np.zeros(q.size))
    assert status == 0 and res <= 1e-12 * scene.load
    # md's creep ends on the same state: positions to round-off over md's last steps
    assert np.abs(q - full.q[0]).max() < 1e-8
    assert steps < full.iterations[0] / 2


def test_a_probe_stopped_near_the_reported_state_would_have_ended_there(scene):
    # the second opinion's Newton stops once every coordinate is within SAME_STATE of the
    # state it checks; run on to the end instead, it must land on that state whenever it was
    # stopped (the multi-equilibrium patterns, where it lands elsewhere, must not stop)
    from conftest import MULTI_EQUILIBRIUM
    from granforce.dem.relax.protocol import SAME_STATE, _polish, precompressed
    from granforce.dem.status import AT_REFERENCE, CONVERGED

    genomes = [g for _, _, g in MULTI_EQUILIBRIUM] + [c["genome"] for c in CASES]
    genomes += ["".join(map(str, row)) for row in np.random.default_rng(5).integers(0, 2, (40, scene.n))]
    solved = granforce.solve(scene, genomes)
    stopped_somewhere = ran_elsewhere = 0
    for row, genome in enumerate(genomes):
        k = scene.stiffness(granforce.parse_genome(genome, scene.n)[None, :])[0].astype(float)
        runs = []
        for near in (SAME_STATE, 0.0):
            q = precompressed(scene.q0, scene.radius, k, scene.load, scene.width, scene.n_bottom)
            cap = 12 * scene.n + 16
            status, iters, res, npairs = _polish(q, k, scene.radius, scene.active, np.zeros((cap, 2), np.int64),
                                                 np.zeros(cap), -1, np.zeros(q.size), scene.width, scene.fext,
                                                 1e-12 * scene.load, 60, solved.q[row], near)
            runs.append((status, iters, q))
        (st_near, it_near, _), (st_full, it_full, q_full) = runs
        assert st_full == CONVERGED
        landed = np.abs(q_full - solved.q[row]).max() < 1e-7
        if st_near == AT_REFERENCE:
            assert landed, genome
            assert it_near < it_full
            stopped_somewhere += 1
        if not landed:
            ran_elsewhere += 1
    assert stopped_somewhere > len(genomes) // 2 and ran_elsewhere


def test_md_decides_follows_a_creep_longer_than_mds_step_cap(scene):
    # md from the touching lattice still creeps at the solver's 2,000,000-step cap, and Newton
    # from that state does not get out (60 iterations, residual still 1e-6 F_i); md given
    # 20,000,000 steps ends where md_decides ends, which is the default's reported state
    genome = "11100010011010010011100"
    capped = granforce.solve(scene, genome, granforce.SolverSettings(method="md", tol=1e-12))
    assert not capped.converged[0]
    full = granforce.solve(scene, genome, granforce.SolverSettings(method="md", tol=1e-12, max_steps=20_000_000))
    assert full.converged[0]
    from granforce.dem.forces import bottom_forces
    from granforce.dem.relax.protocol import _polish

    k = scene.stiffness(granforce.parse_genome(genome, scene.n)[None, :])[0].astype(float)
    q = capped.q[0].copy()
    cap = 12 * scene.n + 16
    status, _, _, _ = _polish(q, k, scene.radius, scene.active, np.zeros((cap, 2), np.int64), np.zeros(cap), -1,
                              np.zeros(q.size), scene.width, scene.fext, 1e-12 * scene.load, 60)
    jumped = np.zeros(scene.n_bottom)
    bottom_forces(q, k, scene.radius, scene.active, scene.bottom.astype(np.int64), jumped)
    assert status != 0 or np.abs(jumped / scene.load - full.forces[0]).max() > 1e-3
    r = granforce.solve(scene, genome)
    assert r.doubt[0]
    np.testing.assert_allclose(r.forces[0], full.forces[0], atol=1e-9)
