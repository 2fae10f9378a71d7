"""Numerical stability on hard scenes (the table in docs/solver.md). Each solve must converge,
or come back flagged with a specific reason; never a NaN, never a hang (every relaxer has a
step cap)."""
from __future__ import annotations

import numpy as np
import pytest

import granforce
from granforce.dem.geometry.contacts import contact_network, rattlers
from granforce.dem.scene import lattice_scene

RNG = np.random.default_rng(7)


def _solve(scene, n=4, **kw):
    g = RNG.integers(0, 2, (n, scene.n)).astype(np.uint8)
    r = granforce.solve(scene, g, granforce.SolverSettings(**kw))
    assert np.isfinite(r.q).all() and np.isfinite(r.residual).all()
    return r


def _balanced(r, scene):
    # every converged, non-rearranged solve puts the whole load on the bottom row
    ok = r.converged & ~r.rearranged
    assert np.abs(r.forces[ok].sum(axis=1) - 1.0).max(initial=0) < 1e-9


@pytest.mark.parametrize("k_ratio", [1.0, 3.0, 10.0, 100.0])
def test_stiffness_ratios_converge(k_ratio):
    scene = lattice_scene(k_ratio=k_ratio)
    r = _solve(scene)
    assert r.converged.all() and r.stable.all()
    _balanced(r, scene)


@pytest.mark.parametrize("load", [1e-6, 1e-4, 1e-2, 0.1])
def test_loads_converge(load):
    scene = lattice_scene(load=load)
    r = _solve(scene)
    assert r.converged.all() and r.stable.all()
    _balanced(r, scene)


def test_vacancies_converge_and_leave_reported_rattlers():
    scene = lattice_scene(vacancies=(7,))
    r = _solve(scene)
    assert r.converged.all() and r.stable.all()
    _balanced(r, scene)
    # without particles 4 and 18, particle 19 (top-left) loses every load path: a rattler,
    # which carries no force, is pinned in the Newton solve, and does not spoil stability
    holed = lattice_scene(vacancies=(3, 17))
    g = np.zeros(holed.n, np.uint8)
    res = granforce.solve(holed, g)
    assert res.converged[0] and res.stable[0]
    net = contact_network(res.q[0], holed.stiffness(g), holed.radius, holed.active, holed.width)
    assert rattlers(net, holed.active).tolist() == [18]
    assert abs(res.forces[0].sum() - 1.0) < 1e-10


def test_a_caged_particle_between_two_collinear_contacts_is_a_saddle_not_an_equilibrium():
    # with its four diagonal neighbours removed, the middle particle of row 3 sits between two
    # compressed horizontal contacts: exact left-right symmetry keeps every relaxer there
    scene = lattice_scene(vacancies=(6, 7, 15, 16))
    r = granforce.solve(scene, np.zeros(scene.n, np.uint8))
    assert not r.converged[0] and not r.stable[0]
    assert "saddle" in r.reason(0)


def test_polydispersity_two_percent():
    scene = lattice_scene(polydispersity=0.02, seed=11)
    r = _solve(scene)
    assert r.converged.all() and r.stable.all()


def test_lattice_of_about_115_particles():
    scene = lattice_scene(rows=(12, 11) * 5)
    r = _solve(scene, n=2)
    assert r.converged.all() and r.stable.all()
    _balanced(r, scene)


@pytest.mark.parametrize("kw", [dict(k_ratio=1000.0), dict(load=1e-8), dict(load=0.3)])
def test_extreme_scenes_converge_or_say_why(kw):
    scene = lattice_scene(**kw)
    r = _solve(scene)
    for i in range(len(r)):
        assert r.converged[i] or r.reason(i) != "converged"
    if kw.get("load") == 0.3:
        assert r.rearranged.any()  # the dynamic load step collapses rows at this load


@pytest.mark.slow
def test_lattice_of_1000_particles():
    scene = lattice_scene(rows=(32, 31) * 16)
    r = _solve(scene, n=1)
    assert r.converged[0] or r.reason(0) != "converged"
    _balanced(r, scene)


def test_step_cap_prevents_a_hang():
    scene = lattice_scene(load=1e-8)
    r = _solve(scene, n=2, method="md", max_steps=100)
    assert not r.converged.any()
    assert (r.iterations <= 100).all()
