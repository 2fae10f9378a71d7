"""The contact report of a solved state (granforce.dem.geometry.network) against what it must obey:
force balance on every particle, Newton's third law, the validated bottom-wall forces, and the
independent brute-force network of granforce.dem.geometry.contacts."""
from __future__ import annotations

import numpy as np
import pytest

import granforce
from granforce.dem.geometry.contacts import contact_network
from granforce.dem.geometry.network import WALL_CODES, contact_list, particle_loads, touching_wall


@pytest.fixture(scope="module")
def solved():
    scene = granforce.paper_scene()
    genomes = np.random.default_rng(7).integers(0, 2, (12, 23)).astype(np.uint8)
    genomes[0] = granforce.parse_genome("00100011001010100110001")  # C*
    result = granforce.solve(scene, genomes)
    assert result.converged.all()
    return scene, genomes, result


def test_bottom_wall_forces_are_the_solvers_bit_for_bit(solved):
    scene, genomes, result = solved
    loads = particle_loads(scene, genomes, result.q)
    assert np.array_equal(loads.wall("bottom")[:, :5], result.forces)
    assert np.all(loads.wall("bottom")[:, 5:] == 0.0)


def test_force_balance_on_every_particle_and_the_top_wall(solved):
    scene, genomes, result = solved
    contacts, loads = contact_list(scene, genomes, result.q)
    for g in range(len(genomes)):
        sl = contacts.of(g)
        i, j, f, nrm = contacts.i[sl], contacts.j[sl], contacts.force[sl], contacts.normal[sl]
        net = np.zeros((23, 2))
        # the force on i points against the normal (i towards j), on j along it: the third law
        np.add.at(net, i, -f[:, None] * nrm)
        np.add.at(net, j[j >= 0], f[j >= 0, None] * nrm[j >= 0])
        assert np.abs(net).max() < 1e-10   # / F_i; the solve's tolerance is 1e-12
        top = f[j == WALL_CODES["top"]].sum()
        bottom = f[j == WALL_CODES["bottom"]].sum()
        assert top == pytest.approx(1.0, abs=1e-10) and bottom == pytest.approx(1.0, abs=1e-10)


def test_contacts_match_the_brute_force_network(solved):
    scene, genomes, result = solved
    contacts, loads = contact_list(scene, genomes, result.q)
    for g in (0, 5):
        net = contact_network(result.q[g], scene.stiffness(genomes[g]), scene.radius, scene.active, scene.width)
        ref = {(int(a), int(b)): float(f) / scene.load for a, b, f in zip(net.i, net.j, net.force)}
        sl = contacts.of(g)
        got = {(int(a), int(b)): float(f) for a, b, f in zip(contacts.i[sl], contacts.j[sl], contacts.force[sl])}
        assert got.keys() == ref.keys()
        assert max(abs(got[k] - ref[k]) for k in ref) < 1e-12
        # per particle: the largest and the summed contact force, walls included
        for p in range(23):
            mine = [v for (a, b), v in ref.items() if p in (a, b)]
            assert loads.contact_max[g, p] == pytest.approx(max(mine), rel=1e-12)
            assert loads.contact_sum[g, p] == pytest.approx(sum(mine), rel=1e-12)


def test_particles_touching_each_wall_of_the_paper_lattice():
    rows = (5, 4, 5, 4, 5)
    assert touching_wall(rows, "bottom") == [0, 1, 2, 3, 4]
    assert touching_wall(rows, "top") == [18, 19, 20, 21, 22]
    assert touching_wall(rows, "left") == [0, 9, 18]     # particles 1, 10, 19
    assert touching_wall(rows, "right") == [4, 13, 22]   # particles 5, 14, 23


def test_side_wall_forces_touch_only_the_long_rows_ends(solved):
    scene, genomes, result = solved
    loads = particle_loads(scene, genomes, result.q)
    for wall in ("left", "right"):
        others = np.setdiff1d(np.arange(23), touching_wall(scene.rows, wall))
        assert np.all(loads.wall(wall)[:, others] == 0.0)
    # the side walls balance each other horizontally
    assert np.allclose(loads.wall("left").sum(axis=1), loads.wall("right").sum(axis=1), atol=1e-10)
