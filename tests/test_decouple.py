"""Decoupled sliders: the effect matrix, the mix, the helper directions and the rounds, on a decoder whose
factors are a known function of the latent."""

from dataclasses import replace

import numpy as np
import pytest

from conf_sections import conf_section
from walkvae.analysis import decouple, pca
from walkvae.config import ParamsError

DECOUPLE = decouple.DecoupleConfig.from_config(conf_section("analysis.pca.decouple"))
NAMES = ("step_left", "step_right", "turning", "cos_phase", "sin_phase")


def test_mixing_without_ridge_makes_the_factor_sliders_change_their_own_factor_alone():
    effects = np.array([[0.4, 0.35, -0.05], [0.1, 0.15, 0.1], [0.02, 0.25, 0.7]])
    mix = decouple.mixing(effects, ridge=0.0)
    np.testing.assert_allclose(mix @ effects, np.diag(np.diag(effects)), atol=1e-9)


def test_the_ridge_keeps_collinear_sliders_near_where_they_start_and_a_helper_does_the_cancelling():
    legs_collinear = np.array([[0.4, 0.38, 0.0], [0.2, 0.21, 0.0], [0.0, 0.25, 0.7]])
    mix = decouple.mixing(legs_collinear, ridge=0.05)
    assert np.abs(mix - np.eye(3)).max() < 1.0  # no blow-up through the near-singular leg pair
    assert abs((mix @ legs_collinear)[2, 1]) > 0.05  # ... so the turning slider still lengthens the right step
    with_helper = np.concatenate([legs_collinear, [[0.0, 0.5, 0.0]]])  # a direction that moves the right step alone
    mix = decouple.mixing(with_helper, ridge=0.05)
    assert mix.shape == (3, 4)
    after = mix @ with_helper
    assert abs(after[2, 1]) < 0.03 and after[2, 2] == pytest.approx(0.7, abs=0.05)
    np.testing.assert_allclose(decouple.mixing(np.zeros((5, 3)), ridge=0.05), np.eye(3, 5))  # nothing measured
    with pytest.raises(ValueError, match="factor sliders first"):
        decouple.mixing(with_helper[:2], ridge=0.05)


def test_effect_matrix_is_the_mean_slope_per_unit_in_factor_sds_leaving_out_unobserved_bases():
    values = np.array([-2.0, -1.0, 0.0, 1.0, 2.0])
    rng = np.random.default_rng(0)
    left = 0.6 + 0.03 * values[None, :] + 0.001 * rng.normal(size=(50, 5))
    left[:10] = np.nan  # bases whose left foot never steps
    sweep = {"step_left": left, "step_right": np.full((50, 5), 0.6), "turning": 5.0 * values[None, :].repeat(50, 0)}
    per_base = decouple.base_effects([sweep], values, np.array([0.1, 0.1, 10.0]), decouple.gait.CLAIMED_FACTORS)
    assert per_base.shape == (1, 3, 50) and np.isnan(per_base[0, 0, :10]).all()
    np.testing.assert_allclose(decouple.effect_matrix(per_base), [[0.3, 0.0, 0.5]], atol=0.01)


def test_a_slider_is_swept_from_bases_where_it_is_at_zero_and_a_helper_from_the_bases_as_drawn():
    rng = np.random.default_rng(6)
    sliders = pca.fit_sliders(rng.normal(size=(500, 6)), 3)
    settings = rng.normal(size=(40, 3))
    bases = decouple.sweep_bases(sliders, settings, 5)
    assert bases.shape == (5, 40, 6)
    for p in range(3):
        values = pca.latent_to_sliders(sliders, bases[p])
        np.testing.assert_allclose(values[:, p], 0.0, atol=1e-9)
        np.testing.assert_allclose(np.delete(values, p, axis=1), np.delete(settings, p, axis=1), atol=1e-9)
    np.testing.assert_allclose(bases[3], pca.sliders_to_latent(sliders, settings))


def test_helper_steps_lie_outside_the_sliders_span_one_sd_long():
    rng = np.random.default_rng(1)
    latents = rng.normal(size=(4000, 6)) * [3.0, 2.0, 1.5, 1.0, 0.5, 0.2]
    steps = np.eye(6)[:2] * 3.0
    helpers = decouple.helper_steps(latents, steps, 3)
    assert helpers.shape == (3, 6)
    np.testing.assert_allclose(helpers[:, :2], 0.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(helpers, axis=1), [1.5, 1.0, 0.5], rtol=0.05)
    assert decouple.helper_steps(latents, np.eye(6)[:5], 3).shape == (1, 6)  # only one direction is left


def _regression_sliders(rng, windows_map, c):
    z = rng.normal(size=(3000, c))
    real = z @ windows_map.T + [0.6, 0.6, 0.0, 0.0, 0.0]
    return z, pca.fit_regression_sliders(z, real[:, :3], real[:, 3:], NAMES)


def test_decouple_removes_what_the_decoder_leaks_into_the_other_factors(monkeypatch):
    """The decoder's turning also lengthens the right step (as turning walks do): the regression sliders,
    fitted to the windows' factors, leak; one round of measure and re-mix leaves each slider its own factor."""
    rng = np.random.default_rng(2)
    c = 10
    windows_map = rng.normal(size=(5, c)) * [[0.05], [0.05], [10.0], [0.7], [0.7]]
    decoder_map = windows_map.copy()
    decoder_map[1] += 0.004 * windows_map[2]  # the decoded right step follows the turning direction

    def linear_decoder_sweeps(model, normalizer, body, bases, steps, values, batch_size=512):
        out = []
        for base, step in zip(bases, steps, strict=True):
            z = base[:, None, :] + values[None, :, None] * step
            f = z @ decoder_map[:3].T + [0.6, 0.6, 0.0]
            out.append({name: f[..., j] for j, name in enumerate(decouple.gait.CLAIMED_FACTORS)})
        return out

    monkeypatch.setattr(decouple, "sweep_directions", linear_decoder_sweeps)
    z, sliders = _regression_sliders(rng, windows_map, c)
    sd = sliders.factor_sd[:3]

    def effects(sl):
        return (sl.scale[:, None] * sl.basis)[:3] @ decoder_map[:3].T / sd

    before = effects(sliders)
    assert abs(before[2, 1]) > 0.5  # the turning slider lengthens the decoded right step
    cfg = replace(DECOUPLE, rounds=1, bases=20, ridge=1e-6, helpers=4)
    logged = []
    out = decouple.decouple(sliders, None, None, None, z, cfg, seed=0, log=logged.append)
    after = effects(out)
    np.testing.assert_allclose(after, np.diag(np.diag(before)), atol=1e-3)
    assert out.method == "regression+decoupled" and out.factors == sliders.factors
    np.testing.assert_allclose(out.effect_per_unit, np.diag(before) * sd, rtol=1e-3)  # in m and deg/s per unit
    np.testing.assert_allclose(out.basis[3:], sliders.basis[3:])  # the phase sliders are left as they are
    np.testing.assert_allclose(np.linalg.norm(out.basis, axis=1), 1.0)
    windows = z[:50]  # still read as the fitted sliders read them
    np.testing.assert_allclose(pca.latent_to_sliders(out, windows), pca.latent_to_sliders(sliders, windows), atol=1e-9)
    assert not np.allclose(np.linalg.pinv(out.scale[:, None] * out.basis), out.readout, atol=1e-3)
    assert len(logged) == 2 and "fitted" in logged[0] and "after round 1/1: leak 0.000" in logged[1]


def test_decouple_keeps_the_fitted_sliders_when_the_re_mixed_ones_leak_more(monkeypatch):
    """A decoder that is linear only near the fitted sliders: what the mix predicts does not happen, and
    the measured result of the round is worse, so the fitted sliders come back."""
    rng = np.random.default_rng(5)
    c = 8
    windows_map = rng.normal(size=(5, c)) * [[0.05], [0.05], [10.0], [0.7], [0.7]]
    calls = []

    def sweeps_that_get_worse(model, normalizer, body, bases, steps, values, batch_size=512):
        calls.append(len(steps))
        leak = 0.004 if len(calls) == 1 else 0.04  # the second measurement (after the mix) leaks ten times more
        decoder_map = windows_map[:3].copy()
        decoder_map[1] += leak * windows_map[2]
        out = []
        for base, step in zip(bases, steps, strict=True):
            z = base[:, None, :] + values[None, :, None] * step
            out.append({name: z @ decoder_map[j] for j, name in enumerate(decouple.gait.CLAIMED_FACTORS)})
        return out

    monkeypatch.setattr(decouple, "sweep_directions", sweeps_that_get_worse)
    z, sliders = _regression_sliders(rng, windows_map, c)
    logged = []
    out = decouple.decouple(sliders, None, None, None, z, replace(DECOUPLE, rounds=1, bases=100, helpers=2), 0,
                            log=logged.append)
    assert out.method == "regression" and np.array_equal(out.basis, sliders.basis)
    assert "keeps the sliders with the least leak" in logged[-1]
    assert calls == [7, 5]  # the pool (5 sliders + 2 helpers), then the re-mixed sliders alone


def test_decouple_refuses_sliders_without_factors_and_bad_settings():
    rng = np.random.default_rng(3)
    plain = pca.fit_sliders(rng.normal(size=(200, 6)), 3)
    with pytest.raises(ValueError, match="needs sliders fitted to"):
        decouple.decouple(plain, None, None, None, rng.normal(size=(200, 6)), replace(DECOUPLE, rounds=1), 0)
    cfg = conf_section("analysis.pca.decouple")
    with pytest.raises(ParamsError, match=r"analysis\.pca\.decouple\.round: unknown key \(known: rounds, bases"):
        decouple.DecoupleConfig.from_config({**cfg, "round": 2})
    with pytest.raises(ParamsError, match=r"analysis\.pca\.decouple\.ridge: missing"):
        decouple.DecoupleConfig.from_config({k: v for k, v in cfg.items() if k != "ridge"})
    with pytest.raises(ParamsError, match=r"analysis\.pca\.decouple: expected a mapping"):
        decouple.DecoupleConfig.from_config(None)
    with pytest.raises(ValueError, match="decouple.values"):
        decouple.DecoupleConfig.from_config({**cfg, "values": [1.0, -1.0, 0.0]})
    with pytest.raises(ValueError, match="bases >= 2"):
        decouple.DecoupleConfig.from_config({**cfg, "bases": 1})
