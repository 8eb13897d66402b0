"""Decoupled sliders: the effect matrix, the mix, the helper directions and the rounds, on a decoder whose
factors are a known function of the latent."""

from dataclasses import replace

import numpy as np
import pytest

from conf_sections import conf_section
from walkvae.analysis import codes, decouple, pca
from walkvae.config import ParamsError
from walkvae.synthesis.decode import SliderBasis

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


# ----------------------------------------------------------------------------------------------------------
# Straightened sliders: a curve per slider, for the bends a mix of directions cannot cancel

LATENT = 8
UNIT_SLIDERS_SD = np.array([0.05, 0.05, 25.0, 0.7, 0.7])


def unit_sliders(curvature=None) -> pca.Sliders:
    """Five sliders along z0..z4 (the last two the stride phase on a dial), one latent unit per slider unit."""
    return pca.Sliders(np.eye(5, LATENT), np.zeros(LATENT), np.ones(5), np.ones(5), np.full(5, 0.2),
                       method="regression+decoupled", reading="monotone", factors=NAMES,
                       factor_mean=np.array([0.6, 0.6, 0.0, 0.0, 0.0]), factor_sd=UNIT_SLIDERS_SD,
                       phase_radius=1.3, curvature=curvature)  # fmt: skip


def bent_decoder(bend: float, fade: float = 0.0):
    """A stand-in for :func:`decouple.measure_latents`: step lengths 0.6 m + 5 cm per unit of z0 / z1 and
    turning 25 deg/s per unit of z2; the right step also falls by ``bend`` m per squared unit of z2 (a
    turn either way shortens it: an inverted U along the turning slider, whatever straight line it is).
    ``fade``: the turning also fades as exp(−fade·z1²) away from z1 = 0, where the training data would end."""

    def measure_latents(model, normalizer, body, z, batch_size=512):
        f = np.array([0.6, 0.6, 0.0]) + z[..., :3] * [0.05, 0.05, 25.0]
        f[..., 1] -= bend * z[..., 2] ** 2
        f[..., 2] *= np.exp(-fade * z[..., 1] ** 2)
        return {name: f[..., j] for j, name in enumerate(decouple.gait.CLAIMED_FACTORS)}

    return measure_latents


STRAIGHTEN = replace(decouple.StraightenConfig.from_config(conf_section("analysis.pca.straighten")), bases=40,
                     helpers=3)  # fmt: skip


def swept_spans(sliders: pca.Sliders) -> tuple[np.ndarray, np.ndarray]:
    """The claims' view of the three factor sliders on 40 dial settings (other than straighten's): each
    factor's range over the sweep ``[K, K]`` (factor SDs) and each slider's own monotone share ``[K]``."""
    values = np.asarray(STRAIGHTEN.values)
    settings = pca.dial_settings(sliders, 40, 2.0, seed=3)
    sweeps = decouple.slider_sweeps(None, None, None, sliders, settings, range(3), values)
    names = decouple.gait.CLAIMED_FACTORS
    span = decouple.curve_fits(sweeps, values, UNIT_SLIDERS_SD[:3], names)[2]
    return span, decouple.own_monotone(sweeps, values, UNIT_SLIDERS_SD[:3], names, STRAIGHTEN.monotone_tol_sd)


def test_a_curved_slider_is_a_parabola_in_the_latent_and_survives_the_slider_file(tmp_path):
    curvature = np.zeros((5, LATENT))
    curvature[2, 1] = -0.4
    sliders = unit_sliders(curvature)
    z = pca.sliders_to_latent(sliders, np.array([[0.0, 0.0, 2.0, 0.0, 1.0], [1.0, 0.0, -1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(z[:, :5], [[0, -1.6, 2, 0, 1], [1, -0.4, -1, 0, 0]], atol=1e-12)
    pca.save_sliders(sliders, tmp_path / "sliders.npz")
    back = pca.load_sliders(tmp_path / "sliders.npz")
    np.testing.assert_allclose(back.curvature, curvature)
    basis = SliderBasis.load(tmp_path / "sliders.npz")
    np.testing.assert_allclose(basis.to_latent(np.array([0.0, 0.0, 2.0, 0.0, 1.0])), z[0], atol=1e-6)
    pca.save_sliders(replace(sliders, curvature=curvature[:3]), tmp_path / "bad.npz")
    with pytest.raises(ValueError, match=r"bad\.npz: curvature has shape \(3, 8\), need \(5, 8\)"):
        pca.load_sliders(tmp_path / "bad.npz")
    with pytest.raises(ValueError, match="sliders: curvature must be finite"):
        SliderBasis(basis.basis, basis.mean, basis.scale, curvature=np.full((5, LATENT), np.nan))


def test_the_claims_code_of_curved_sliders_decodes_along_the_curve(monkeypatch):
    curvature = np.zeros((5, LATENT))
    curvature[0, 2] = 0.3
    sliders = unit_sliders(curvature)
    monkeypatch.setattr(codes, "decode", lambda model, z, batch_size=512: z)  # the "clip" is its latent

    class Identity:
        def invert(self, x):
            return x

    code = codes.slider_code("vae_sliders", None, Identity(), sliders)
    values = np.array([[2.0, 0.0, 0.0, 1.3, 0.0], [-1.0, 1.0, 0.0, 0.0, 1.3]])
    np.testing.assert_allclose(code.decode(values), pca.sliders_to_latent(sliders, values))
    assert code.decode(values)[0, 2] == pytest.approx(1.2)  # 0.3 per squared unit at slider 1 = 2


def test_straighten_cancels_a_bend_no_straight_slider_can(monkeypatch):
    monkeypatch.setattr(decouple, "measure_latents", bent_decoder(bend=0.01))
    sliders = unit_sliders()
    before, _ = swept_spans(sliders)
    assert before[2, 1] == pytest.approx(0.01 * 4 / 0.05, rel=1e-6)  # 4 cm of bend in the right step: 0.8 SD
    logged = []
    rng = np.random.default_rng(4)
    out = decouple.straighten(sliders, None, None, None, rng.normal(size=(500, LATENT)), STRAIGHTEN, seed=0,
                              log=logged.append)  # fmt: skip
    after, monotone = swept_spans(out)
    # each round cancels half (gain 0.5) of what is left: 1/16 of the bend after 4 rounds
    assert after[2, 1] == pytest.approx(before[2, 1] / 16, rel=0.1)
    np.testing.assert_allclose(np.diag(after), np.diag(before), rtol=0.02)  # each slider keeps its own change
    np.testing.assert_array_equal(monotone, 1.0)
    assert out.method == "regression+decoupled+straightened" and out.curvature.shape == (5, LATENT)
    np.testing.assert_allclose(out.curvature[3:], 0.0)  # the phase sliders are left straight
    # lengthens the right step as turning shortens it: 15/16 of the 0.2 latent units per squared unit
    assert out.curvature[2, 1] == pytest.approx(0.2 * 15 / 16, rel=0.05)
    np.testing.assert_allclose(out.effect_per_unit, [0.05, 0.05, 25.0], rtol=0.02)
    assert logged[0] == ("pca: straighten, measuring 8 directions (the 5 sliders' steps and 3 helpers) over 40 dial "
                         "settings x 9 values")  # fmt: skip
    assert logged[1].startswith("pca: straighten, input: off-target share [") and len(logged) == STRAIGHTEN.rounds + 3
    assert logged[-1].endswith("slider 3 (turning) from round 4")


def test_a_slider_keeps_the_last_round_that_leaves_it_monotone(monkeypatch):
    """Where the curve that cancels the bend takes the latent to where the turning fades, the slider turns
    back at its ends after a round or two; it keeps the straightest round that is still monotone."""
    monkeypatch.setattr(decouple, "measure_latents", bent_decoder(bend=0.01, fade=0.5))
    sliders, latents = unit_sliders(), np.random.default_rng(4).normal(size=(500, LATENT))
    before, monotone_before = swept_spans(sliders)
    assert monotone_before[2] == 1.0
    cfg = replace(STRAIGHTEN, rounds=6)
    unguarded = decouple.straighten(sliders, None, None, None, latents, replace(cfg, monotone_slack=1.0), seed=0,
                                    log=lambda line: None)  # fmt: skip
    assert swept_spans(unguarded)[1][2] < 0.8  # straightened all the way, it turns back in most bases
    logged = []
    out = decouple.straighten(sliders, None, None, None, latents, cfg, seed=0, log=logged.append)
    assert logged[-1].endswith("slider 3 (turning) from round 1")
    after, monotone = swept_spans(out)
    assert monotone[2] >= monotone_before[2] - cfg.monotone_slack and after[2, 1] < 0.6 * before[2, 1]


def test_straighten_leaves_sliders_that_do_not_bend_as_they_are(monkeypatch):
    monkeypatch.setattr(decouple, "measure_latents", bent_decoder(bend=0.0))
    logged = []
    sliders = unit_sliders()
    out = decouple.straighten(sliders, None, None, None, np.random.default_rng(5).normal(size=(500, LATENT)),
                              replace(STRAIGHTEN, rounds=2), seed=0, log=logged.append)  # fmt: skip
    assert out is sliders
    assert logged[-1] == ("pca: straighten keeps slider 1 (step_left) from the input, slider 2 (step_right) from the "
                          "input, slider 3 (turning) from the input")  # fmt: skip
    with pytest.raises(ValueError, match="analysis.pca.straighten needs sliders fitted to"):
        decouple.straighten(pca.fit_sliders(np.random.default_rng(6).normal(size=(200, LATENT)), 3), None, None,
                            None, np.zeros((10, LATENT)), STRAIGHTEN, seed=0)  # fmt: skip
    cfg = conf_section("analysis.pca.straighten")
    with pytest.raises(ValueError, match=r"analysis\.pca\.straighten\.values must be >= 3"):
        decouple.StraightenConfig.from_config({**cfg, "values": [0.0, 1.0]})
    with pytest.raises(ValueError, match=r"analysis\.pca\.straighten\.gain must be in \(0, 1\], got 0.0"):
        decouple.StraightenConfig.from_config({**cfg, "gain": 0.0})
    with pytest.raises(ValueError, match=r"analysis\.pca\.straighten\.monotone_slack must be finite"):
        decouple.StraightenConfig.from_config({**cfg, "monotone_slack": float("nan")})
    with pytest.raises(ParamsError, match=r"analysis\.pca\.straighten\.gain: missing"):
        decouple.StraightenConfig.from_config({key: v for key, v in cfg.items() if key != "gain"})


def test_phase_free_takes_the_curvature_out_of_the_phase_plane_too():
    curvature = np.zeros((5, LATENT))
    curvature[0, [1, 3]] = [0.2, 0.5]  # z3 is the phase slider's cos direction
    out = pca.phase_free(unit_sliders(curvature))
    np.testing.assert_allclose(out.curvature[0], np.eye(LATENT)[1] * 0.2, atol=1e-12)
