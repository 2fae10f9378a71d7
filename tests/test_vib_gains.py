"""Gains of the vibration scene against the published ones (../shared/reference/gecco2023,
the authors' driven MD at A = 1e-3), and the linear response against md in the
small-amplitude limit."""
from __future__ import annotations

import csv

import numpy as np
import pytest

from conftest import REFERENCE
from granforce.vibration import Drives, linear_gains, md_gains, static_state, stiffness_tenths, vib_scene
from granforce.vibration.linear import band_ldlt, band_ldlt_solve, dense_hessian, dynamic_terms
from granforce.vibration.md import DT_RATIO

GECCO = REFERENCE / "gecco2023"
CASES = ("g00", "g01", "g10", "g11")


def _rows(name):
    with open(GECCO / name) as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def designs():
    scene = vib_scene()
    out = {}
    for r in _rows("configs.csv"):
        t = stiffness_tenths([float(v) for v in r["stiffness"].split()], 30)
        out[r["name"]] = (t, Drives(3, int(r["input1"]), int(r["input2"])), static_state(scene, t))
    return scene, out


def published(design, omega=None, output=None):
    """{(omega, output): [g00, g01, g10, g11]} from both CSV files (0-based outputs)."""
    got = {}
    for f in ("frequency_sweep.csv", "output_sweep.csv"):
        for r in _rows(f):
            if r["config"] == design and (omega is None or float(r["omega"]) == omega) \
                    and (output is None or int(r["output"]) == output):
                got[(float(r["omega"]), int(r["output"]))] = np.array([float(r[c]) for c in CASES])
    return got


def gap(g, pub):
    return np.abs(g - pub) / np.maximum(pub, 0.05)


def issue_set():
    """The issue's measure: both frequency sweeps and the poly output sweep at w = 20."""
    sets = [("nand_s1", None, 27), ("nand_s3", None, 27), ("poly", 20.0, None)]
    return [(d, key, pub) for d, w, o in sets for key, pub in published(d, w, o).items()
            if not (d == "poly" and key[0] != 20.0)]


def evaluate(method, scene, designs, picks, **kw):
    gaps = []
    for design, keys in picks.items():
        t, drives, state = designs[design]
        assert state.converged
        omegas = sorted({w for w, _ in keys})
        for w in omegas:
            outs = sorted(o for ww, o in keys if ww == w)
            fn = linear_gains if method == "linear" else md_gains
            g = fn(scene, state, t, drives, [w], outs, **kw)[0]
            for j, o in enumerate(outs):
                gaps.append(gap(g[j], keys[(w, o)]))
    return np.concatenate(gaps)


def test_md_reproduces_the_published_gains(designs):
    """The same protocol: what is left is the CSV's 6 significant digits."""
    scene, ds = designs
    picks = {}
    for design, (w, o), pub in issue_set():
        if o == 27 and w not in (1, 5, 10, 17, 23, 31, 40, 54):
            continue  # a subset of the frequency sweeps keeps this test short
        picks.setdefault(design, {})[(w, o)] = pub
    picks["nand_b"] = published("nand_b", 10.0)
    g = evaluate("md", scene, ds, picks)
    assert g.size > 150
    assert np.median(g) <= 0.005
    assert g.max() < 1e-4


def test_linear_response_against_the_published_gains(designs):
    scene, ds = designs
    picks = {}
    for design, key, pub in issue_set():
        picks.setdefault(design, {})[key] = pub
    g = evaluate("linear", scene, ds, picks)
    assert g.size == 2 * 54 * 4 + 27 * 4
    assert np.median(g) <= 0.02
    # modelling the authors' integrator (its lagged drag) closes most of the rest
    gv = evaluate("linear", scene, ds, picks, dt=scene.diameter / DT_RATIO)
    assert np.median(gv) < 0.25 * np.median(g)


def test_complex_band_factorisation_against_a_dense_solve(designs):
    scene, ds = designs
    t, drives, state = ds["nand_s3"]
    m, w = scene.n_dof, scene.reach
    # into the band's (slot) order, where the matrix is banded
    order = np.empty(m, dtype=int)
    order[2 * scene.slot] = 2 * np.arange(scene.n)
    order[2 * scene.slot + 1] = 2 * np.arange(scene.n) + 1
    H = dense_hessian(scene, state, t)[np.ix_(order, order)]
    assert np.abs(np.triu(H, w + 1)).max() == 0
    A = H + np.diag(np.full(m, dynamic_terms(np.array([13.0]), 1.0)[0]))
    band = np.zeros((m, w + 1), dtype=complex)
    for off in range(w + 1):
        band[:m - off, off] = np.diag(A, off)
    b = np.random.default_rng(0).standard_normal(m) + 1j
    x = b.copy()
    band_ldlt(band)
    band_ldlt_solve(band, x)
    assert np.allclose(x, np.linalg.solve(A, b), rtol=1e-10, atol=1e-12)


def _on_bin(scene, steps, m):
    """A frequency on a bin of the FFT window: no leakage, so md's gain is its steady state."""
    return 2 * np.pi * np.fft.rfftfreq(steps - steps // 2, scene.diameter / DT_RATIO)[m]


def test_linear_is_the_small_amplitude_limit_of_md(designs):
    """At A = 1e-6 md is linear; it then differs from the continuous equations only by its
    integrator (an added mass -B dt, first order in dt), and from the steady state of that
    integrator only by the finite run's transients."""
    scene, ds = designs
    t, drives, state = ds["nand_s1"]
    outs = [27, 5, 12, 20]
    for m in (21, 42):
        w = _on_bin(scene, 10_000, m)
        g_md = md_gains(scene, state, t, drives, [w], outs, amplitude=1e-6)[0]
        g_lin = linear_gains(scene, state, t, drives, [w], outs)[0]
        g_verlet = linear_gains(scene, state, t, drives, [w], outs, dt=scene.diameter / DT_RATIO)[0]
        assert np.abs(g_md - g_verlet).max() / g_md.max() < 1e-3
        assert 1e-3 < np.abs(g_md - g_lin).max() / g_md.max() < 0.05
    # a longer run: the transients decay as exp(-B t / 2), and the floor drops with them
    w = _on_bin(scene, 40_000, 84)
    g_md = md_gains(scene, state, t, drives, [w], outs, amplitude=1e-6, steps=40_000)[0]
    g_verlet = linear_gains(scene, state, t, drives, [w], outs, dt=scene.diameter / DT_RATIO)[0]
    assert np.abs(g_md - g_verlet).max() / g_md.max() < 2e-5
