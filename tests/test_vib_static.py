"""The vibration scene and its static state (granforce.vibration): geometry, equilibrium, the
pinned translation, flags. Checked against an independent numpy implementation of the
harmonic energy and the published designs of ../shared/reference/gecco2023."""
from __future__ import annotations

import csv

import numpy as np
import pytest

from conftest import REFERENCE
from granforce.dem import status as st
from granforce.errors import UserError
from granforce.vibration import static_state, stiffness_tenths, vib_scene
from granforce.vibration.linear import dense_hessian

GECCO = REFERENCE / "gecco2023"


def published_designs():
    with open(GECCO / "configs.csv") as fh:
        return {r["name"]: r for r in csv.DictReader(fh)}


def tenths_of(row):
    return stiffness_tenths([float(v) for v in row["stiffness"].split()], 30)


def energy_numpy(scene, q, k_tenths):
    """Slow, independent: every pair under the minimum image, both walls."""
    k = k_tenths / 10.0
    x, y = q[0::2], q[1::2]
    D, R = scene.diameter, scene.diameter / 2
    e = 0.0
    for i in range(scene.n):
        for d in (y[i], scene.ly - y[i]):
            if d < R:
                e += 0.5 * k[i] * (1 - d / R) ** 2
        for j in range(i + 1, scene.n):
            dx = x[j] - x[i]
            dx -= scene.lx * np.round(dx / scene.lx)
            r = np.hypot(dx, y[j] - y[i])
            if r < D:
                kij = k[i] if k_tenths[i] == k_tenths[j] else k[i] * k[j] / (k[i] + k[j])
                e += 0.5 * kij * (1 - r / D) ** 2
    return e


def test_lattice_geometry_and_inflated_diameter():
    s = vib_scene(rows=5, columns=6, spacing=0.1, compression=0.1)
    d0 = 0.1
    lx, ly = 6 * d0, 4 * np.sqrt(3) / 2 * d0 + d0
    phi0 = 30 * np.pi * d0 ** 2 / 4 / (lx * ly)
    assert s.lx == pytest.approx(lx) and s.ly == pytest.approx(ly)
    assert s.diameter == pytest.approx(d0 * np.sqrt(1 + 0.1 / phi0), rel=1e-15)
    # particle 6r + c + 1 (1-based) at x = (c + (r mod 2)/2) d0, y = (r sqrt3/2 + 1/2) d0
    r, c = 3, 4
    i = 6 * r + c
    assert s.q0[2 * i] == pytest.approx((c + 0.5) * d0)
    assert s.q0[2 * i + 1] == pytest.approx((r * np.sqrt(3) / 2 + 0.5) * d0)


@pytest.mark.parametrize("name", ["nand_s1", "nand_s3", "poly"])
def test_static_state_is_a_minimum_up_to_the_periodic_translation(name):
    scene = vib_scene()
    t = tenths_of(published_designs()[name])
    state = static_state(scene, t)
    assert state.converged, state.reason
    assert state.residual < 1e-11
    # FIRE has no net x force and Newton is re-centred: the mean x is the lattice's
    assert np.mean(state.q[0::2]) == pytest.approx(np.mean(scene.q0[0::2]), abs=1e-13)
    # the independent energy has zero gradient there (central differences)
    h = 1e-7
    grad = np.empty(scene.n_dof)
    for a in range(scene.n_dof):
        qp, qm = state.q.copy(), state.q.copy()
        qp[a] += h
        qm[a] -= h
        grad[a] = (energy_numpy(scene, qp, t) - energy_numpy(scene, qm, t)) / (2 * h)
    assert np.abs(grad).max() < 1e-6
    # exactly one zero mode, the uniform x translation; every other mode positive
    H = dense_hessian(scene, state, t)
    lam, vec = np.linalg.eigh(H)
    assert abs(lam[0]) < 1e-8 * lam[-1] and lam[1] > 1e-3
    trans = np.zeros(scene.n_dof)
    trans[0::2] = 1 / np.sqrt(scene.n)
    assert abs(vec[:, 0] @ trans) == pytest.approx(1.0, abs=1e-9)


def test_hessian_matches_independent_finite_differences():
    scene = vib_scene()
    t = tenths_of(published_designs()["nand_b"])
    state = static_state(scene, t)
    H = dense_hessian(scene, state, t)
    h = 1e-5
    rng = np.random.default_rng(3)
    for a in rng.choice(scene.n_dof, 6, replace=False):
        for b in rng.choice(scene.n_dof, 6, replace=False):
            def e(da, db):
                q = state.q.copy()
                q[a] += da
                q[b] += db
                return energy_numpy(scene, q, t)
            fd = (e(h, h) - e(h, -h) - e(-h, h) + e(-h, -h)) / (4 * h * h)
            assert fd == pytest.approx(H[a, b], abs=1e-4 * np.abs(H).max())


def test_unconverged_state_carries_its_flag_and_residual():
    from granforce.vibration import Drives, linear_gains

    scene = vib_scene()
    t = tenths_of(published_designs()["nand_s1"])
    state = static_state(scene, t, handover=1e-30, max_fire=20, max_newton=1)
    assert not state.converged and state.status in (st.MAX_STEPS, st.STALLED)
    assert state.residual > 1e-6
    g = linear_gains(scene, state, t, Drives(3, 29, 2), [10.0], [27])
    assert np.isnan(g).all()


def test_equal_same_differs_from_series_only_between_equal_disks():
    # all 30 stiffnesses distinct: no pair is 'same', so the two rules are one
    distinct = 10 + 3 * np.arange(30)
    same, series = vib_scene(pair_stiffness="equal_same"), vib_scene(pair_stiffness="series")
    a, b = static_state(same, distinct), static_state(series, distinct)
    assert np.array_equal(a.q, b.q)
    # all equal: equal_same scales the whole energy by k, so the geometry does not depend on k,
    # while series halves the pairs against the walls and the geometry moves
    u2, u7 = static_state(same, np.full(30, 20)), static_state(same, np.full(30, 70))
    assert np.allclose(u2.q, u7.q, atol=1e-13)
    s2 = static_state(series, np.full(30, 20))
    assert np.abs(s2.q - u2.q).max() > 1e-4
    H2, H7 = dense_hessian(same, u2, np.full(30, 20)), dense_hessian(same, u7, np.full(30, 70))
    assert np.allclose(H7, 3.5 * H2, rtol=1e-10, atol=1e-9)


def test_stiffness_input_is_checked():
    with pytest.raises(UserError, match="expected 30"):
        stiffness_tenths([5.0] * 29, 30)
    with pytest.raises(UserError, match="outside"):
        stiffness_tenths([5.0] * 29 + [10.5], 30)
    with pytest.raises(UserError, match="multiple of 0.1"):
        stiffness_tenths([5.0] * 29 + [5.05], 30)
    assert stiffness_tenths([9.1] * 30, 30)[0] == 91
