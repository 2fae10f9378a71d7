"""Saddles are not equilibria: the README's pattern 1278 of random_search_case1.csv has a saddle
at O1 = 0.194689 between its two stable states. It is located here by an independent solver
(scipy's hybrid root finder on the force balance, with a finite-difference Jacobian)."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize as so

import granforce
from granforce.dem.scene import Scene
from granforce.dem.static.stability import dense_hessian, is_stable, net_forces
from granforce.dem.status import SADDLE
from granforce.design.objectives import evaluate, paper_objectives

GENOME = "00101101011010010110110"
O1 = paper_objectives()[1]


def _fd_hessian(scene, g, q, h=1e-8):
    cols = [-(net_forces(scene, g, q + h * e) - net_forces(scene, g, q - h * e)) / (2 * h) for e in np.eye(q.size)]
    j = np.array(cols).T
    return 0.5 * (j + j.T)


def _o1(scene, g, q):
    r = scene.radius[:5]
    y = q[1:10:2]
    k = scene.stiffness(g)[:5]
    d = np.clip(r - y, 0, None)
    return evaluate([O1], g[None], (k * np.sqrt(r) * d**1.5 / scene.load)[None])[0, 0]


@pytest.fixture(scope="module")
def states(scene):
    g = granforce.parse_genome(GENOME)
    r = granforce.solve(scene, GENOME)
    assert r.multistable[0]
    q_published = r.q[0]
    # the other stable state, from the probe's start (a uniformly pre-compressed lattice)
    from granforce.dem.relax.protocol import precompressed

    q_start = precompressed(scene.q0, scene.radius, scene.stiffness(g).astype(float), scene.load, scene.width, 5)
    other = granforce.solve(Scene(scene.rows, scene.radius, q_start, scene.mass, scene.active, scene.width,
                                  scene.k_ratio, scene.load, scene.bottom), GENOME,
                            granforce.SolverSettings(method="fire", probe=False))
    q_other = other.q[0]
    start = 0.9 * q_published + 0.1 * q_other
    sol = so.root(lambda q: net_forces(scene, g, q), start, jac=lambda q: -_fd_hessian(scene, g, q), method="hybr",
                  tol=1e-14)
    return g, q_published, q_other, sol.x


def test_independent_root_finder_finds_the_readme_saddle(scene, states):
    g, _, _, q_saddle = states
    assert np.abs(net_forces(scene, g, q_saddle)).max() < 1e-14
    assert abs(_o1(scene, g, q_saddle) - 0.194689) < 1e-6
    assert np.linalg.eigvalsh(_fd_hessian(scene, g, q_saddle))[0] < 0


def test_analytic_hessian_matches_finite_differences(scene, states):
    g, q_published, _, q_saddle = states
    for q in (q_published, q_saddle):
        h = dense_hessian(scene, g, q)
        np.testing.assert_allclose(h, _fd_hessian(scene, g, q), atol=1e-7 * np.abs(h).max())


def test_stability_check_agrees_with_eigenvalues(scene, states):
    g, q_published, q_other, q_saddle = states
    for q in (q_published, q_other, q_saddle):
        lowest = np.linalg.eigvalsh(_fd_hessian(scene, g, q))[0]
        assert is_stable(scene, g, q)[0] == (lowest > 0)
    assert not is_stable(scene, g, q_saddle)[0]


@pytest.mark.parametrize("method", ["newton", "fire", "md"])
def test_a_solve_started_on_the_saddle_is_not_reported_as_converged(scene, states, method):
    """Every force there is already ~1e-16: without the Hessian test any relaxer would stop."""
    g, _, _, q_saddle = states
    at_saddle = Scene(scene.rows, scene.radius, q_saddle, scene.mass, scene.active, scene.width, scene.k_ratio,
                      scene.load, scene.bottom)
    r = granforce.solve(at_saddle, GENOME, granforce.SolverSettings(method=method, probe=False))
    assert not r.converged[0]
    assert r.status[0] == SADDLE
    assert "saddle" in r.reason(0)
