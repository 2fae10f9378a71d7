"""The default solver against the 15,000 values the paper's authors published
(../shared/reference, damped MD to a 1e-11 force tolerance: compare at 2e-8 absolute)."""
from __future__ import annotations

import numpy as np
import pytest

import granforce
from granforce.design.objectives import evaluate, paper_objectives
from tests.conftest import MULTI_EQUILIBRIUM, read_published

SPECS = {s.name: s for s in paper_objectives()}


def _objective(scene, genomes, name, settings=None):
    r = granforce.solve(scene, genomes, settings)
    assert r.converged.all(), [r.reason(i) for i in np.flatnonzero(~r.converged)]
    assert r.stable.all()
    assert not r.rearranged.any()  # every published pattern keeps the lattice's contact network
    return evaluate([SPECS[name]], r.genomes, r.forces)[:, 0], r


@pytest.mark.parametrize("name", ["O0", "O1", "O2"])
def test_published_sample(scene, name):
    genomes, published = read_published(name)
    rows = np.arange(0, len(genomes), 50)  # 100 rows of each file in CI
    values, _ = _objective(scene, [genomes[i] for i in rows], name)
    np.testing.assert_allclose(values, published[rows], rtol=0, atol=2e-8)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["O0", "O1", "O2"])
def test_published_all(scene, name):
    genomes, published = read_published(name)
    values, _ = _objective(scene, genomes, name)
    np.testing.assert_allclose(values, published, rtol=0, atol=2e-8)


@pytest.mark.parametrize("name,row,genome", MULTI_EQUILIBRIUM)
def test_multi_equilibrium_patterns_reach_the_published_state(scene, name, row, genome):
    genomes, published = read_published(name)
    assert genomes[row] == genome
    for method in ("newton", "fire"):
        values, r = _objective(scene, [genome], name, granforce.SolverSettings(method=method))
        assert abs(values[0] - published[row]) < 2e-8, method


# the other stable state the reference README lists for four of the five patterns
README_OTHER_STABLE = {1521: 0.243167, 1278: 0.194480, 1451: 0.173563, 3075: 0.177792}


@pytest.mark.parametrize("name,row,genome", MULTI_EQUILIBRIUM[:4])
def test_second_stable_state_is_reported_not_hidden(scene, name, row, genome):
    """The probe finds the README's other stable state, the pattern is flagged multistable,
    and the reported value stays the protocol's (md decides)."""
    genomes, published = read_published(name)
    values, r = _objective(scene, [genome], name)
    assert r.multistable[0] and r.doubt[0]
    other = evaluate([SPECS[name]], r.genomes, r.alt_forces)[0, 0]
    assert abs(values[0] - published[row]) < 2e-8
    assert abs(other - README_OTHER_STABLE[row]) < 1e-6


@pytest.mark.parametrize("name,row,genome", MULTI_EQUILIBRIUM[1:2])
def test_paper_md_reaches_the_published_state(scene, name, row, genome):
    genomes, published = read_published(name)
    values, _ = _objective(scene, [genome], name, granforce.SolverSettings(method="md", tol=1e-11))
    assert abs(values[0] - published[row]) < 2e-8
