"""Analytic limits, checked on random patterns (hypothesis)."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

import granforce
from granforce.dem.geometry.contacts import contact_network
from granforce.genome import mirror_genome

ROWS = (5, 4, 5, 4, 5)
SCENE = granforce.paper_scene()
genomes = st.lists(st.integers(0, 1), min_size=23, max_size=23).map(lambda b: np.array(b, dtype=np.uint8))


@settings(max_examples=25, deadline=None)
@given(genomes)
def test_bottom_forces_balance_the_load(g):
    # frictionless vertical side walls carry no vertical force: the bottom row carries F_i
    r = granforce.solve(SCENE, g)
    assert r.converged[0]
    assert abs(r.forces[0].sum() - 1.0) < 1e-10


@settings(max_examples=20, deadline=None)
@given(genomes)
def test_mirroring_each_row_mirrors_the_forces(g):
    r = granforce.solve(SCENE, np.stack([g, mirror_genome(g, ROWS)]))
    assert r.converged.all()
    if r.doubt.any() or r.multistable.any():
        return  # a mirrored path may pick the mirrored other state; nothing analytic to compare
    np.testing.assert_allclose(r.forces[1], r.forces[0][::-1], rtol=0, atol=1e-10)


@settings(max_examples=15, deadline=None)
@given(genomes)
def test_contact_network_is_in_equilibrium_with_third_law(g):
    r = granforce.solve(SCENE, g)
    q = r.q[0]
    net = contact_network(q, SCENE.stiffness(g), SCENE.radius, SCENE.active, SCENE.width)
    n = SCENE.n
    total = np.zeros((n, 2))
    wall_y = 0.0
    for i, j, f, nrm in zip(net.i, net.j, net.force, net.normal):
        total[i] -= f * nrm            # j pushes i along -normal ...
        if j >= 0:
            total[j] += f * nrm        # ... and i pushes j equally and oppositely
        elif j == -4:
            wall_y += f
    assert np.abs(total).max() < 1e-10 * SCENE.load * 10
    assert abs(wall_y - SCENE.load) < 1e-10 * SCENE.load


@settings(max_examples=10, deadline=None)
@given(genomes)
def test_forces_approach_a_load_independent_limit(g):
    """Hertz contacts are homogeneous, so in the small-displacement limit F_o/F_i does not
    depend on the load. The correction is geometric (contact normals turn as the packing
    compresses), of the order of the displacements, i.e. of load^(2/3): measured here, about
    0.1-0.3 load^(2/3): 2e-4 at 1e-4 and 5e-3 at the paper's 1e-2 (see docs/solver.md)."""
    limit = granforce.solve(granforce.paper_scene(1e-7), g)
    for load in (1e-5, 1e-4, 1e-2):
        r = granforce.solve(granforce.paper_scene(load), g)
        if r.doubt[0] or r.multistable[0] or limit.doubt[0]:
            return
        assert r.converged[0]
        assert np.abs(r.forces[0] - limit.forces[0]).max() < load ** (2 / 3)


def test_wall_travel_scales_as_load_to_the_two_thirds():
    g = "00100011001010100110001"
    travel = []
    for load in (1e-6, 8e-6):
        s = granforce.paper_scene(load)
        r = granforce.solve(s, g)
        travel.append(s.q0[-1] - r.q[0, -1])
    assert abs(travel[1] / travel[0] - 4.0) < 4e-3
