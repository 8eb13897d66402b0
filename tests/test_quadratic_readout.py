"""The quadratic readout (``analysis.pca.readout: quadratic``): a window's factors predicted from its latent
mean and the pairwise products of its coordinates; one reading for the claims' code, the slider file and
the app."""

from dataclasses import replace

import numpy as np
import pytest

from walkvae.analysis import pca, stats
from walkvae.analysis.codes import slider_code
from walkvae.synthesis.decode import SliderBasis

NAMES = ("step_left", "step_right", "turning", "cos_phase", "sin_phase")


def _jointly_encoded(rng, n=4000):
    """Latents that carry the mean step linearly and the left-right difference only as the product of two
    coordinates (a leg is known only by how two latent dims move together), plus the turning and the phase
    linearly: the case where a linear readout of one leg leaks the other."""
    mean_step, a, b = rng.normal(size=(3, n))
    left, right = 0.6 + 0.06 * mean_step + 0.04 * a * b, 0.6 + 0.06 * mean_step - 0.04 * a * b
    turning, phi = 20.0 * rng.normal(size=n), rng.uniform(0, 2 * np.pi, n)
    factors = np.c_[left, right, turning, np.cos(phi), np.sin(phi)]
    mu = np.c_[mean_step, a, b, turning / 20.0, np.cos(phi), np.sin(phi)] + 0.02 * rng.normal(size=(n, 6))
    sliders = pca.fit_regression_sliders(mu, factors[:, :3], factors[:, 3:], NAMES)
    return mu, factors, sliders


def test_quadratic_terms_are_the_upper_triangle_of_products_in_row_major_order():
    z = np.array([[1.0, 2.0, 3.0], [0.5, -1.0, 4.0]])
    np.testing.assert_allclose(pca.quadratic_terms(z)[0], [1, 2, 3, 4, 6, 9])
    assert pca.quadratic_terms(np.zeros((4, 7, 20))).shape == (4, 7, 210)


def test_a_quadratic_readout_separates_legs_that_only_a_product_of_latents_tells_apart():
    """Held-out windows: the linear (regression) readout of the left step leans on the mean step and so
    carries the right leg (partial ρ with it given the left far above the 0.2 of C1); the quadratic one
    reads each leg on its own."""
    rng = np.random.default_rng(0)
    mu, factors, sliders = _jointly_encoded(rng)
    test_mu, test_factors, _ = _jointly_encoded(np.random.default_rng(1))
    left, right = test_factors[:, 0], test_factors[:, 1]
    linear = replace(sliders, readout=pca.regression_readout(mu, factors, sliders))
    quadratic = replace(sliders, **pca.quadratic_readout(mu, factors, sliders, ridge=1e-4))
    read_linear, read_quadratic = (pca.latent_to_sliders(s, test_mu) for s in (linear, quadratic))
    assert abs(stats.partial_spearman(read_linear[:, 0], right, left)) > 0.4
    assert abs(stats.partial_spearman(read_quadratic[:, 0], right, left)) < 0.2
    assert abs(stats.partial_spearman(read_quadratic[:, 0], left, right)) > 0.8
    assert stats.spearman(read_quadratic[:, 2], test_factors[:, 2]) > 0.99  # the linear factors stay read


def test_the_ridge_shrinks_the_quadratic_readout_towards_the_constant():
    rng = np.random.default_rng(2)
    mu, factors, sliders = _jointly_encoded(rng, n=1500)
    loose, tight = (pca.quadratic_readout(mu, factors, sliders, ridge=r) for r in (0.0, 1e3))
    assert np.abs(tight["readout_quadratic"]).max() < 0.01 * np.abs(loose["readout_quadratic"]).max()
    read = replace(sliders, **tight)
    np.testing.assert_allclose(pca.latent_to_sliders(read, mu).mean(axis=0), 0.0, atol=0.02)  # factor SDs


def test_a_quadratic_readout_survives_the_slider_file_and_reads_the_same_in_the_app(tmp_path):
    rng = np.random.default_rng(3)
    mu, factors, sliders = _jointly_encoded(rng, n=1000)
    quadratic = replace(sliders, **pca.quadratic_readout(mu, factors, sliders, ridge=1e-3))
    path = tmp_path / "sliders.npz"
    pca.save_sliders(quadratic, path)
    loaded = pca.load_sliders(path)
    expected = pca.latent_to_sliders(quadratic, mu[:50])
    np.testing.assert_allclose(pca.latent_to_sliders(loaded, mu[:50]), expected, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(SliderBasis.load(path).from_latent(mu[:50]), expected, rtol=1e-4, atol=1e-4)
    linear_only = replace(quadratic, readout_quadratic=None, readout_offset=None)
    assert not np.allclose(pca.latent_to_sliders(linear_only, mu[:50]), expected, atol=1e-3)


def test_the_claims_code_of_a_slider_file_encodes_through_its_quadratic_readout(monkeypatch):
    rng = np.random.default_rng(4)
    mu, factors, sliders = _jointly_encoded(rng, n=800)
    quadratic = replace(sliders, **pca.quadratic_readout(mu, factors, sliders, ridge=1e-3))
    monkeypatch.setattr("walkvae.analysis.codes.encode", lambda model, x, batch_size: (x, None))
    code = slider_code("vae_sliders", None, None, quadratic)
    np.testing.assert_allclose(code.encode(mu[:20]), pca.latent_to_sliders(quadratic, mu[:20]))


@pytest.mark.parametrize(
    ("drop", "bad", "message"),
    [
        ("readout_offset", None, "a quadratic readout needs all of"),
        (None, ("readout_quadratic", np.zeros((5, 5))), "readout_quadratic has shape"),
        (None, ("readout", np.zeros((3, 5))), "readout has shape"),
    ],
)
def test_a_slider_file_with_a_broken_readout_is_refused_by_name(tmp_path, drop, bad, message):
    rng = np.random.default_rng(5)
    mu, factors, sliders = _jointly_encoded(rng, n=600)
    path = tmp_path / "sliders.npz"
    pca.save_sliders(replace(sliders, **pca.quadratic_readout(mu, factors, sliders, ridge=1e-3)), path)
    arrays = dict(np.load(path))
    if drop:
        arrays.pop(drop)
    if bad:
        arrays[bad[0]] = bad[1]
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match=rf"{path}: {message}"):
        pca.load_sliders(path)
