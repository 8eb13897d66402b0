"""Calibrated sliders (walkvae.analysis.calibration): the line of each factor slider in its factor's unit,
fitted on decoded sweeps, stored in sliders.npz, and checked on other bases."""

from dataclasses import replace

import numpy as np
import pytest

from conf_sections import conf_section
from walkvae.analysis import calibration, decouple, gait, pca
from walkvae.sections import ParamsError
from walkvae.synthesis.decode import SliderBasis

CALIBRATION = calibration.CalibrationConfig.from_config(conf_section("analysis.pca.calibration"))
NAMES = ("step_left", "step_right", "turning", "cos_phase", "sin_phase")
LATENT = 8
#: the decoded factors as a function of the latent: step lengths 0.6 m + 5 cm per latent unit of z0 / z1,
#: turning 25 deg/s per unit of z2; the right step also grows with the square of z3 (a dependence on the
#: other sliders that a line in one slider's value cannot follow)
DECODED_MEAN = np.array([0.6, 0.6, 0.0])


def decoded_factors(z: np.ndarray, bend: float) -> np.ndarray:
    f = DECODED_MEAN + z[..., :3] * [0.05, 0.05, 25.0]
    f[..., 1] += bend * z[..., 3] ** 2
    return f


def measured_of(bend: float):
    """A stand-in for :func:`decouple.measure_latents`: the factors of latents ``[B, V, C]``."""

    def measure_latents(model, normalizer, body, z, batch_size=512):
        f = decoded_factors(z, bend)
        return {name: f[..., j] for j, name in enumerate(gait.CLAIMED_FACTORS)}

    return measure_latents


def factor_sliders() -> pca.Sliders:
    """Five unit sliders along z0..z4 (the last two the stride phase), each one latent unit per slider unit."""
    return pca.Sliders(np.eye(5, LATENT), np.zeros(LATENT), np.ones(5), np.ones(5), np.full(5, 0.2),
                       method="regression+decoupled", reading="monotone", factors=NAMES,
                       factor_mean=np.r_[DECODED_MEAN, 0.0, 0.0], factor_sd=np.array([0.05, 0.05, 25.0, 0.7, 0.7]),
                       phase_radius=1.3)  # fmt: skip


def test_calibration_recovers_each_sliders_line_and_survives_the_slider_file(monkeypatch, tmp_path):
    monkeypatch.setattr(decouple, "measure_latents", measured_of(bend=0.0))
    logged = []
    out = calibration.calibrate(factor_sliders(), None, None, None, replace(CALIBRATION, bases=40), seed=0,
                                log=logged.append)  # fmt: skip
    np.testing.assert_allclose(out.unit_offset, DECODED_MEAN, atol=1e-9)
    np.testing.assert_allclose(out.effect_per_unit, [0.05, 0.05, 25.0], rtol=1e-9)
    assert len(logged) == 3 and "+25.000 per unit, residual SD 0.000 over 200 decoded settings of 40 bases" in logged[2]
    pca.save_sliders(out, tmp_path / "sliders.npz")
    back = pca.load_sliders(tmp_path / "sliders.npz")
    np.testing.assert_allclose(back.unit_offset, out.unit_offset, rtol=1e-6)
    np.testing.assert_allclose(back.effect_per_unit, out.effect_per_unit, rtol=1e-6)


def test_the_check_passes_a_true_line_and_fails_a_wrong_one(monkeypatch):
    monkeypatch.setattr(decouple, "measure_latents", measured_of(bend=0.02))
    cfg = replace(CALIBRATION, bases=200)
    fitted = calibration.calibrate(factor_sliders(), None, None, None, cfg, seed=0, log=lambda s: None)
    values = np.array([-2.0, -1.0, 0.0, 1.0, 2.0])
    claims_sweeps = dict(enumerate(calibration.calibration_sweeps(fitted, None, None, None, cfg, seed=7,
                                                                  batch_size=512)))  # fmt: skip
    good = calibration.check_block(fitted, claims_sweeps, values)
    assert set(good) == set(gait.CLAIMED_FACTORS) and good["turning"]["slider"] == 3
    assert good["step_left"]["mae"] < 1e-9 and good["turning"]["slope"] == pytest.approx(1.0)
    # the right step also depends on the other sliders: the line holds on average, with a spread around it
    assert abs(good["step_right"]["bias"]) < 0.003 and 0.005 < good["step_right"]["mae"] < 0.03
    assert good["step_right"]["r2"] < good["step_left"]["r2"] == pytest.approx(1.0)
    wrong = replace(fitted, effect_per_unit=fitted.effect_per_unit * [2.0, 1.0, 1.0],
                    unit_offset=fitted.unit_offset + [0.0, 0.0, 10.0])  # fmt: skip
    bad = calibration.check_block(wrong, claims_sweeps, values)
    assert bad["step_left"]["slope"] == pytest.approx(0.5) and bad["step_left"]["mae"] > 0.05
    assert bad["turning"]["bias"] == pytest.approx(-10.0)
    assert calibration.check_block(replace(fitted, unit_offset=None), claims_sweeps, values) == {}


def test_fit_line_leaves_unobserved_settings_out_and_refuses_a_factor_seen_at_one_value():
    values = np.array([-1.0, 0.0, 1.0])
    decoded = np.array([[0.55, 0.60, 0.65], [np.nan, 0.61, 0.66]])
    line = calibration.fit_line(values, decoded)
    assert line.n == 5 and line.per_unit == pytest.approx(0.05, abs=0.003) and line.residual_sd < 0.01
    with pytest.raises(ValueError, match="two or more values, got 2 point"):
        calibration.fit_line(values, np.array([[np.nan, 0.6, np.nan], [np.nan, 0.61, np.nan]]))


def test_only_factor_sliders_are_calibrated():
    pca_sliders = pca.fit_sliders(np.random.default_rng(0).normal(size=(200, LATENT)), 3)
    with pytest.raises(ValueError, match="analysis.pca.calibration needs sliders fitted to"):
        calibration.calibrate(pca_sliders, None, None, None, CALIBRATION, seed=0)


@pytest.mark.parametrize(
    ("change", "message"),
    [({"bases": -1}, "calibration.bases must be >= 0"), ({"values": [1.0, 1.0]}, "calibration.values: need two"),
     ({"spread": 1}, "analysis.pca.calibration.spread")],
)  # fmt: skip
def test_bad_calibration_settings_are_refused_by_key(change, message):
    with pytest.raises((ValueError, ParamsError), match=message):
        calibration.CalibrationConfig.from_config({**conf_section("analysis.pca.calibration"), **change})


def test_a_slider_file_with_half_a_calibration_is_refused(tmp_path):
    sliders = replace(factor_sliders(), effect_per_unit=np.array([0.05, 0.05]), unit_offset=DECODED_MEAN)
    pca.save_sliders(sliders, tmp_path / "sliders.npz")
    with pytest.raises(ValueError, match="effect_per_unit and unit_offset of one shape"):
        pca.load_sliders(tmp_path / "sliders.npz")


def test_a_slider_whose_factor_the_decoder_never_shows_is_left_uncalibrated(monkeypatch):
    # an untrained model decodes clips without a left step: its slider keeps the label it had and no unit
    linear = measured_of(bend=0.0)

    def no_left_step(*args, **kwargs):
        measured = linear(*args, **kwargs)
        return {**measured, "step_left": np.full_like(measured["step_left"], np.nan)}

    monkeypatch.setattr(decouple, "measure_latents", no_left_step)
    logged = []
    decoupled = replace(factor_sliders(), effect_per_unit=np.array([0.04, 0.05, 24.0]))
    out = calibration.calibrate(decoupled, None, None, None, replace(CALIBRATION, bases=20), seed=0,
                                log=logged.append)  # fmt: skip
    assert np.isnan(out.unit_offset[0]) and out.effect_per_unit[0] == 0.04
    np.testing.assert_allclose(out.unit_offset[1:], DECODED_MEAN[1:], atol=1e-9)
    assert logged[0].startswith("pca: slider 1 (step_left) left uncalibrated: the decoded clips show its factor")
    sweeps = {k: no_left_step(None, None, None, np.zeros((4, 3, LATENT))) for k in range(3)}
    assert set(calibration.check_block(out, sweeps, [-1.0, 0.0, 1.0])) == {"step_right", "turning"}
    basis = SliderBasis(out.basis, out.mean, out.scale, method=out.method, factors=out.factors,
                        factor_sd=out.factor_sd, effect_per_unit=out.effect_per_unit, unit_offset=out.unit_offset)
    assert basis.units()[0] is None and basis.units()[1]["unit"] == "cm"
    assert basis.labels()[0] == "1 · left step (+4.0 cm per unit decoded)"
