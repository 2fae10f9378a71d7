"""The photoelastic fit recovers the forces of synthetic camera images (pixel-integrated,
noisy, quantised): the issue's target is 1% of the largest force at 2% noise."""
from __future__ import annotations

import numpy as np
import pytest

from granforce.experiments.photo.fit import FitOptions, fit_frames, fit_image
from granforce.experiments.photo.model import PhotoParams
from granforce.experiments.photo.synth import SynthSpec, default_contacts, synth_frames, synth_image

X = default_contacts(5, 600)  # 110 px apart in a 600 x 150 image


def _truth(f, phi=0.0):
    f = np.asarray(f, float)
    return f / (f * np.cos(phi)).sum()


@pytest.mark.parametrize("f, seed", [
    ([50.0, 100.0, 235.0, 75.0, 40.0], 1),      # C*-like: F_o,3 / F_i = 0.47
    ([300.0, 20.0, 5.0, 180.0, 90.0], 2),       # strong edges, a nearly empty middle
    ([0.0, 140.0, 60.0, 140.0, 400.0], 3),      # a contact that carries nothing
])
def test_forces_within_one_percent_of_the_largest_at_two_percent_noise(f, seed):
    img = synth_image(PhotoParams(f, X, 0.0, 0.8, 0.05), SynthSpec(noise=0.02, seed=seed))
    start = X + np.random.default_rng(seed).uniform(-3, 3, 5)   # contacts located by eye
    fit = fit_image(img, FitOptions(surface=10.0, contacts=tuple(start)))
    truth = _truth(f)
    assert fit.success, fit.message
    assert np.max(np.abs(fit.fractions - truth)) < 0.01 * truth.max()
    np.testing.assert_allclose(fit.params.x[np.array(f) > 20], X[np.array(f) > 20], atol=0.3)
    assert fit.params.i0 == pytest.approx(0.8, abs=0.01)
    assert fit.params.background == pytest.approx(0.05, abs=0.005)
    # the residual is the noise: 2% of i0, plus the 8-bit rounding
    assert fit.residual_rms == pytest.approx(np.hypot(0.016, 1 / 255 / np.sqrt(12)), rel=0.1)


def test_tilted_forces_and_their_angles():
    f = np.array([90.0, 160.0, 250.0, 120.0, 60.0])
    phi = np.deg2rad([8.0, -5.0, 3.0, -10.0, 6.0])
    img = synth_image(PhotoParams(f, X, phi, 0.8, 0.05), SynthSpec(noise=0.02, seed=4))
    fit = fit_image(img, FitOptions(surface=10.0, contacts=tuple(X + 1.5), fit_angles=True))
    truth = _truth(f, phi)
    assert fit.success, fit.message
    assert np.max(np.abs(fit.fractions - truth)) < 0.01 * truth.max()
    np.testing.assert_allclose(np.rad2deg(fit.params.phi), np.rad2deg(phi), atol=1.0)
    # the vertical components carry the input force
    assert float((fit.fractions * np.cos(fit.params.phi)).sum()) == pytest.approx(1.0, abs=1e-12)


def test_standard_errors_match_the_scatter_over_noise_draws():
    # the fit's 1-sigma errors against the spread of f over independent noise draws (16-bit,
    # so that the noise is the only error); a smaller image of three contacts keeps it quick
    f = np.array([60.0, 200.0, 90.0])
    x = default_contacts(3, 330)
    opt = FitOptions(surface=10.0, contacts=tuple(x))
    fits = [fit_image(synth_image(PhotoParams(f, x, 0.0, 0.8, 0.05),
                                  SynthSpec(shape=(100, 330), noise=0.05, seed=s, bits=16)), opt) for s in range(12)]
    spread = np.std([r.params.f for r in fits], axis=0, ddof=1)
    formal = np.mean([r.f_err for r in fits], axis=0)
    pooled = np.sqrt(np.mean((spread / formal) ** 2))   # 33 degrees of freedom: about +-15%
    assert 0.7 < pooled < 1.4
    assert np.max(np.abs(np.mean([r.params.f for r in fits], axis=0) - f)) < 3 * formal.max()


def test_a_loading_ramp_warm_starts_frame_by_frame():
    f = np.array([70.0, 130.0, 320.0, 100.0, 50.0])
    frames = synth_frames(PhotoParams(f, X, 0.0, 0.8, 0.05), SynthSpec(noise=0.02, seed=5), 4)
    fits = list(fit_frames(frames, FitOptions(surface=10.0, contacts=tuple(X))))
    assert [r.warm for r in fits] == [False, True, True, True]
    for k, r in enumerate(fits):
        assert r.success, r.message
        np.testing.assert_allclose(r.params.f, f * (k + 1) / 4, atol=0.01 * f.max())


def test_fixed_amplitude_and_columns():
    f = np.array([50.0, 100.0, 235.0, 75.0, 40.0])
    img = synth_image(PhotoParams(f, X, 0.0, 0.6, 0.1), SynthSpec(noise=0.02, seed=6))
    fit = fit_image(img, FitOptions(surface=10.0, contacts=tuple(X), fit_positions=False, fit_intensity=False,
                                    i0=0.6, background=0.1))
    assert fit.params.i0 == 0.6 and np.all(fit.params.x == X)
    assert np.max(np.abs(fit.fractions - _truth(f))) < 0.01 * _truth(f).max()


def test_an_unloaded_boundary_is_reported_as_no_fit():
    # no force, no fringes: the amplitude is not measurable and f means nothing
    img = synth_image(PhotoParams([0.0, 0.0, 0.0], X[1:4], 0.0, 0.8, 0.05), SynthSpec(noise=0.02, seed=8))
    fit = fit_image(img, FitOptions(surface=10.0, contacts=tuple(X[1:4])))
    assert not fit.success and "no fringe pattern" in fit.message
