"""Phase-coupled sliders: a factor slider whose latent step turns with the stride phase, fitted from the
training means' factor × phase products, on latents and a decoder whose left-step direction rotates with
the phase."""

from dataclasses import replace

import numpy as np
import pytest

from walkvae.analysis import claims, codes, decouple, pca
from walkvae.synthesis.decode import SliderBasis

NAMES = ("step_left", "step_right", "turning", "cos_phase", "sin_phase")
LATENT = 8
SQRT_HALF = np.sqrt(0.5)  # the SD of cos φ (and sin φ) over a uniform phase


def rotating_world(n: int = 4000, seed: int = 0):
    """Training means ``[n, 8]`` and their factors ``[n, 5]``: left step 0.6 m + 5 cm per score u, encoded
    along z0 · (0.3 + cos φ) + z5 · sin φ (a left step early in the clip lies in z0, half a stride later in
    z5); right step in z1, turning in z2, the phase in (z3, z4)."""
    rng = np.random.default_rng(seed)
    u, v, w = rng.standard_normal((3, n))
    phase = rng.uniform(0, 2 * np.pi, n)
    mu = np.zeros((n, LATENT))
    mu[:, 0], mu[:, 5] = u * (0.3 + np.cos(phase)), u * np.sin(phase)
    mu[:, 1], mu[:, 2], mu[:, 3], mu[:, 4] = v, w, np.cos(phase), np.sin(phase)
    mu[:, 6:] = 0.01 * rng.standard_normal((n, 2))
    factors = np.stack([0.6 + 0.05 * u, 0.6 + 0.05 * v, 25.0 * w, np.cos(phase), np.sin(phase)], axis=1)
    return mu, factors


def rotating_decoder(model, normalizer, body, z, batch_size=512):
    """A stand-in for :func:`decouple.measure_latents` that reads the world above back: the left step from
    z0 · cos φ + z5 · sin φ at the phase of (z3, z4)."""
    phase = np.arctan2(z[..., 4], z[..., 3])
    return {"step_left": 0.6 + 0.05 * (z[..., 0] * np.cos(phase) + z[..., 5] * np.sin(phase)),
            "step_right": 0.6 + 0.05 * z[..., 1], "turning": 25.0 * z[..., 2]}  # fmt: skip


def fitted_sliders(mu, factors) -> pca.Sliders:
    sliders = pca.fit_regression_sliders(mu, factors[:, :3], factors[:, 3:], NAMES)
    return replace(sliders, phase_radius=1.0 / SQRT_HALF)


def test_the_fit_finds_the_step_that_turns_with_the_phase_and_nothing_where_none_does():
    mu, factors = rotating_world()
    sliders = fitted_sliders(mu, factors)
    coupling = pca.fit_phase_coupling(mu, factors, sliders)
    assert coupling.shape == (5, 2, LATENT)
    # per slider unit (1 SD of u) and phase-slider unit (1 SD of cos φ): 0.707 of z0 with cos, of z5 with sin
    expected = np.zeros((5, 2, LATENT))
    expected[0, 0, 0] = expected[0, 1, 5] = SQRT_HALF
    np.testing.assert_allclose(coupling, expected, atol=0.03)
    np.testing.assert_array_equal(coupling[3:], 0.0)  # the phase sliders are not coupled to themselves
    straight = mu.copy()
    straight[:, 0], straight[:, 5] = factors[:, 0] - 0.6, 0.0  # the left step in one direction at every phase
    assert np.abs(pca.fit_phase_coupling(straight, factors, fitted_sliders(straight, factors))).max() < 0.01
    with pytest.raises(ValueError, match="at least 36 windows"):
        pca.fit_phase_coupling(mu[:20], factors[:20], sliders)
    no_phase = pca.fit_sliders(mu, 3)
    with pytest.raises(ValueError, match="phase-coupled sliders need the phase sliders"):
        pca.fit_phase_coupling(mu, factors, no_phase)


def test_a_coupled_slider_moves_along_its_step_turned_by_the_phase_and_survives_the_slider_file(tmp_path):
    coupling = np.zeros((5, 2, LATENT))
    coupling[0, 0, 5], coupling[0, 1, 6] = 0.5, -0.25
    sliders = replace(fitted_sliders(*rotating_world(200)), phase_coupling=coupling)
    values = np.array([[2.0, 0.0, 0.0, 1.0, 0.0], [2.0, 0.0, 0.0, 0.0, 2.0], [0.0, 1.0, 0.0, 1.0, 1.0]])
    plain = pca.sliders_to_latent(replace(sliders, phase_coupling=None), values)
    z = pca.sliders_to_latent(sliders, values)
    np.testing.assert_allclose((z - plain)[:, 5:7], [[1.0, 0.0], [0.0, -1.0], [0.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(np.delete(z - plain, [5, 6], axis=1), 0.0, atol=1e-12)
    pca.save_sliders(sliders, tmp_path / "sliders.npz")
    back = pca.load_sliders(tmp_path / "sliders.npz")
    np.testing.assert_allclose(back.phase_coupling, coupling)
    basis = SliderBasis.load(tmp_path / "sliders.npz")  # the app's path from slider values to the latent
    np.testing.assert_allclose(basis.to_latent(values), z, atol=1e-5)
    pca.save_sliders(replace(sliders, phase_coupling=coupling[:, :1]), tmp_path / "bad.npz")
    with pytest.raises(ValueError, match=r"bad\.npz: phase_coupling has shape \(5, 1, 8\), need \(5, 2, 8\)"):
        pca.load_sliders(tmp_path / "bad.npz")
    with pytest.raises(ValueError, match="sliders: phase_coupling must be finite"):
        SliderBasis(basis.basis, basis.mean, basis.scale, factors=NAMES, phase_coupling=np.full((5, 2, 8), np.nan))
    with pytest.raises(ValueError, match="sliders: phase_coupling needs the phase sliders"):
        SliderBasis(basis.basis, basis.mean, basis.scale, factors=(), phase_coupling=coupling)


def test_the_claims_code_of_coupled_sliders_decodes_along_the_coupled_step(monkeypatch):
    coupling = np.zeros((5, 2, LATENT))
    coupling[1, 1, 7] = 0.4
    sliders = replace(fitted_sliders(*rotating_world(200)), phase_coupling=coupling)
    monkeypatch.setattr(codes, "decode", lambda model, z, batch_size=512: z)  # the "clip" is its latent

    class Identity:
        def invert(self, x):
            return x

    code = codes.slider_code("vae_sliders", None, Identity(), sliders)
    values = np.array([[0.0, 2.0, 0.0, 0.0, 1.5], [1.0, -1.0, 0.0, 1.5, 0.0]])
    np.testing.assert_allclose(code.decode(values), pca.sliders_to_latent(sliders, values))
    beyond_the_step = code.decode(values) - pca.sliders_to_latent(replace(sliders, phase_coupling=None), values)
    np.testing.assert_allclose(beyond_the_step[:, 7], [2.0 * 1.5 * 0.4, 0.0], atol=1e-12)


def test_coupling_makes_a_leg_slider_lengthen_its_step_at_every_stride_phase(monkeypatch):
    monkeypatch.setattr(decouple, "measure_latents", rotating_decoder)
    mu, factors = rotating_world()
    straight = fitted_sliders(mu, factors)
    coupled = replace(straight, phase_coupling=pca.fit_phase_coupling(mu, factors, straight))
    values = np.linspace(-2.0, 2.0, 9)
    settings = pca.dial_settings(straight, 300, 2.0, seed=5)

    def left_effect(sliders):
        sweep = decouple.slider_sweeps(None, None, None, sliders, settings, range(1), values)[0]
        return claims.factor_effect(sweep["step_left"], values, 0.05, False, tol_sd=0.05)

    # the straight slider is z0 alone: it lengthens the step at one phase and shortens it half a stride later
    before, after = left_effect(straight), left_effect(coupled)
    assert 0.3 < before["sign_agreement"] < 0.7 and before["cv"] > 1.5
    assert after["sign_agreement"] == 1.0 and after["cv"] < 0.3 and after["monotone"] == 1.0
    assert after["change_sd"] > 3.0 * abs(before["change_sd"])
