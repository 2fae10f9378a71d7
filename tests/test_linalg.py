"""The banded Cholesky against dense numpy, and the band's width against the wall's reach."""
from __future__ import annotations

import numpy as np
import pytest

import granforce
from granforce.dem.linalg.banded import band_solve, factor
from granforce.dem.scene import lattice_scene
from granforce.dem.static.stability import dense_hessian, net_forces


def _banded_spd(m: int, w: int, rng: np.random.Generator, shift: float) -> np.ndarray:
    a = rng.standard_normal((m, m))
    a = a + a.T
    a[np.abs(np.subtract.outer(np.arange(m), np.arange(m))) >= w] = 0.0
    return a + shift * np.eye(m)


def _upper_band(a: np.ndarray, w: int) -> np.ndarray:
    m = a.shape[0]
    band = np.zeros((m, w))
    for c in range(m):
        for t in range(min(w, m - c)):
            band[c, t] = a[c + t, c]
    return band


@pytest.mark.parametrize("m, w", [(47, 12), (30, 1), (9, 9), (100, 25)])
def test_band_cholesky_solves_like_dense_numpy(m, w):
    rng = np.random.default_rng(m * 100 + w)
    a = _banded_spd(m, w, rng, shift=4.0 * w)
    b = rng.standard_normal(m)
    work = np.zeros((m, w))
    assert factor(_upper_band(a, w), work, 0.0, 0.0)
    x = b.copy()
    band_solve(work, x)
    np.testing.assert_allclose(x, np.linalg.solve(a, b), rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_positive_definiteness_by_factorisation_matches_eigenvalues(seed):
    # Sylvester: A + s I factors exactly when the smallest eigenvalue exceeds -s
    rng = np.random.default_rng(seed)
    a = _banded_spd(40, 8, rng, shift=0.0)
    lowest = np.linalg.eigvalsh(a)[0]
    work = np.zeros((40, 8))
    for s in (-lowest - 1e-6, -lowest + 1e-6):
        assert factor(_upper_band(a, 8), work, s, 0.0) == (lowest + s > 0)


def test_a_wall_resting_below_the_top_row_widens_the_band():
    # with the whole top row gone, the wall rests on row 4 (particles 14-17): their coupling
    # to the wall lies further from the diagonal than the pairs' band
    scene = lattice_scene(vacancies=tuple(range(18, 23)))
    g = np.random.default_rng(3).integers(0, 2, (6, scene.n)).astype(np.uint8)
    r = granforce.solve(scene, g)
    assert r.converged.all() and r.stable.all()
    for row in range(len(g)):
        f = net_forces(scene, g[row], r.q[row])
        assert np.abs(f[np.repeat(scene.active, 2).tolist() + [True]]).max() < 1e-10 * scene.load
        # the Hessian of the solved state is positive definite (a minimum, not a saddle)
        h = dense_hessian(scene, g[row], r.q[row])
        live = np.flatnonzero(np.append(np.repeat(scene.active, 2), True))
        assert np.linalg.eigvalsh(h[np.ix_(live, live)])[0] > 0
    assert np.abs(r.forces.sum(axis=1) - 1.0).max() < 1e-9


def test_the_lattice_band_path_computes_the_general_loops_bits():
    # the paper's band (11 off-diagonals) has its own unrolled loop; padded with an empty
    # twelfth diagonal the same matrix goes through the general loop, same arithmetic
    rng = np.random.default_rng(11)
    a = _banded_spd(47, 12, rng, shift=48.0)
    lattice = np.zeros((47, 12))
    general = np.zeros((47, 13))
    assert factor(_upper_band(a, 12), lattice, 0.0, 0.0)
    assert factor(_upper_band(a, 13), general, 0.0, 0.0)
    assert np.array_equal(lattice, general[:, :12]) and not general[:, 12].any()
