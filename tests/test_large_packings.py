"""A large packing gets the default's verdict: at 410 disks the default solve is not flagged
doubt, and its state is md's (the paper's protocol, run here) to 1e-6 F_i."""
from __future__ import annotations

import numpy as np

import granforce
from granforce.dem.scene import lattice_scene
from granforce.dem.solve import trusted_move


def test_a_410_disk_solve_is_md_s_state_without_doubt():
    L = 20
    rows = tuple(L if r % 2 == 0 else L - 1 for r in range(21))
    scene = lattice_scene(rows=rows, load=0.002 * L)
    assert scene.n == 410
    genomes = np.random.default_rng(41).integers(0, 2, (2, scene.n)).astype(np.uint8)
    default = granforce.solve(scene, genomes, granforce.SolverSettings(tol=1e-8))
    md = granforce.solve(scene, genomes, granforce.SolverSettings(method="md", tol=1e-8))
    assert default.converged.all() and md.converged.all()
    assert not default.doubt.any()
    assert np.abs(default.forces - md.forces).max() < 1e-6


def test_the_trusted_move_is_the_papers_up_to_23_disks():
    assert trusted_move(0.05, 23) == 0.05 and trusted_move(0.05, 5) == 0.05
    assert trusted_move(0.05, 410) == 0.05 * (410 / 23) ** 1.5


def test_where_the_static_newton_fails_the_reported_state_is_mds_and_says_so():
    # two Newton iterations cannot reach 1e-8 F_i from the pre-compressed lattice, so md decides;
    # there is no static answer to doubt, but the reported state is md's (decided_by_md)
    rows = tuple(10 if r % 2 == 0 else 9 for r in range(11))
    scene = lattice_scene(rows=rows, load=0.002 * 10)
    genomes = np.random.default_rng(7).integers(0, 2, (2, scene.n)).astype(np.uint8)
    starved = granforce.solve(scene, genomes, granforce.SolverSettings(tol=1e-8, max_newton=2))
    md = granforce.solve(scene, genomes, granforce.SolverSettings(method="md", tol=1e-8))
    assert starved.converged.all() and md.converged.all()
    assert starved.decided_by_md.all() and not starved.doubt.any()
    assert np.abs(starved.forces - md.forces).max() < 1e-6
