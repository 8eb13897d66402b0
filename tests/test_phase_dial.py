"""Phase-free sliders, the regression readout and the phase dial (``analysis.pca.{phase_free, readout,
phase_dial}``): what each does to a fitted method's sliders, and where random settings are drawn."""

from dataclasses import replace

import numpy as np
import pytest

from conf_sections import conf_section
from walkvae.analysis import calibration, claims, decouple, pca
from walkvae.analysis.codes import Code
from walkvae.analysis.report import resting_setting
from walkvae.stages.pca import check_method_settings

CLAIMS = claims.ClaimsConfig.from_config(conf_section("analysis.evaluate.claims"), seed=0)
NAMES = ("step_left", "step_right", "turning", "cos_phase", "sin_phase")


def _fitted(rng, c=10, n=3000):
    """Regression sliders of latents that encode the five factors linearly (the phase as a unit circle)."""
    phi = rng.uniform(0, 2 * np.pi, n)
    factors = np.c_[0.6 + 0.08 * rng.normal(size=(n, 2)), 20.0 * rng.normal(size=n), np.cos(phi), np.sin(phi)]
    encoder = rng.normal(size=(5, c))
    mu = (factors - factors.mean(0)) / factors.std(0) @ encoder + 0.05 * rng.normal(size=(n, c))
    return mu, factors, pca.fit_regression_sliders(mu, factors[:, :3], factors[:, 3:], NAMES)


def _in_plane(sliders: pca.Sliders) -> np.ndarray:
    """The norm of each slider's latent step inside the plane of the two phase sliders' steps."""
    steps = pca.latent_steps(sliders)
    plane, _ = np.linalg.qr(steps[list(sliders.phase_columns)].T)
    return np.linalg.norm(steps @ plane, axis=1)


def test_phase_free_sliders_leave_the_phase_plane_and_keep_the_phase_sliders():
    mu, _, fitted = _fitted(np.random.default_rng(0))
    assert fitted.phase_columns == (3, 4)
    assert _in_plane(fitted)[:3].max() > 0.05  # fitted with the phase held fixed, yet not orthogonal to it
    free = pca.phase_free(fitted)
    np.testing.assert_allclose(_in_plane(free)[:3], 0.0, atol=1e-9)
    np.testing.assert_allclose(pca.latent_steps(free)[3:], pca.latent_steps(fitted)[3:])
    np.testing.assert_allclose(np.linalg.norm(free.basis, axis=1), 1.0)
    np.testing.assert_allclose(free.explained_variance, free.scale**2)
    assert free.method == "regression+phase-free" and free.factors == fitted.factors
    with pytest.raises(ValueError, match="phase-free sliders need the phase sliders"):
        pca.phase_free(pca.fit_sliders(mu, 3))


def test_the_regression_readout_reads_a_windows_factors_where_the_inverse_one_mixes_in_noise():
    """Three latent dims carry the factors cleanly, three more carry them too but under large noise: the
    steps (means regressed on factors) load on all six, so their inverse reads the noise as well; the
    readout regressed the other way (factors on means) weighs the clean dims."""
    rng = np.random.default_rng(1)
    n = 4000
    phi = rng.uniform(0, 2 * np.pi, n)
    factors = np.c_[rng.normal(size=(n, 3)), np.cos(phi), np.sin(phi)]
    standard = (factors - factors.mean(0)) / factors.std(0)
    loadings = np.concatenate([np.eye(5), rng.normal(size=(5, 5))], axis=1)
    noise = rng.normal(size=(n, 10)) * np.r_[np.full(5, 0.05), np.full(5, 3.0)]
    mu = standard @ loadings + noise
    sliders = pca.fit_regression_sliders(mu, factors[:, :3], factors[:, 3:], NAMES)
    readout = pca.regression_readout(mu, factors, sliders)
    assert readout.shape == (10, 5)
    by_regression = (mu - sliders.mean) @ readout
    by_inverse = pca.latent_to_sliders(sliders, mu)
    r_regression = [np.corrcoef(by_regression[:, j], standard[:, j])[0, 1] for j in range(5)]
    r_inverse = [np.corrcoef(by_inverse[:, j], standard[:, j])[0, 1] for j in range(5)]
    assert min(r_regression) > 0.99 and max(r_inverse) < 0.9
    np.testing.assert_allclose(by_regression.std(0), 1.0, atol=0.02)  # in the factors' SDs, as the sliders are
    with pytest.raises(ValueError, match="readout needs at least 18 windows with every factor observed, got 10"):
        pca.regression_readout(mu[:10], factors[:10], sliders)
    assert pca.regression_readout(mu[:18], factors[:18], sliders).shape == (10, 5)  # what the sliders' fit needs


def test_the_phase_dial_is_the_training_windows_median_radius_and_random_settings_lie_on_it(tmp_path):
    mu, _, fitted = _fitted(np.random.default_rng(2))
    dial = pca.phase_dial(fitted, mu)
    coords = pca.latent_to_sliders(fitted, mu)[:, 3:]
    assert dial.phase_radius == pytest.approx(np.median(np.hypot(*coords.T)))
    assert 1.0 < dial.phase_radius < 1.6  # cos φ and sin φ of a uniform phase have an SD of 1/√2
    plain = pca.random_settings(4000, 5, 2.0, seed=7)
    on_dial = pca.dial_settings(dial, 4000, 2.0, seed=7)
    np.testing.assert_allclose(np.hypot(on_dial[:, 3], on_dial[:, 4]), dial.phase_radius)
    np.testing.assert_array_equal(on_dial[:, :3], plain[:, :3])  # the claimed sliders drawn as before
    angle = np.arctan2(on_dial[:, 4], on_dial[:, 3])
    assert np.histogram(angle, bins=8, range=(-np.pi, np.pi))[0].min() > 400  # uniform: 500 a bin
    np.testing.assert_array_equal(pca.dial_settings(dial, 4000, 2.0, seed=7, dial=False), plain)
    np.testing.assert_array_equal(pca.dial_settings(fitted, 4000, 2.0, seed=7), plain)  # no dial: N(0, 1)
    assert np.mean(np.hypot(plain[:, 3], plain[:, 4]) < 0.5) > 0.1  # where N(0, 1) puts an eighth of them
    path = tmp_path / "sliders.npz"
    pca.save_sliders(dial, path)
    assert pca.load_sliders(path).phase_radius == pytest.approx(dial.phase_radius)
    with pytest.raises(ValueError, match="a phase dial needs the phase sliders"):
        pca.phase_dial(pca.fit_sliders(mu, 3), mu)


def test_a_slider_file_with_a_bad_phase_radius_is_refused_by_name(tmp_path):
    mu, _, fitted = _fitted(np.random.default_rng(3))
    path = tmp_path / "sliders.npz"
    pca.save_sliders(fitted, path, phase_radius=np.array(-1.0))
    with pytest.raises(ValueError, match=r"sliders.npz: phase_radius must be finite and > 0, got -1"):
        pca.load_sliders(path)


def test_the_claims_sweep_a_slider_from_bases_with_the_codes_phase_on_its_dial(monkeypatch):
    seen = []

    def decode(settings):
        seen.append(np.array(settings).reshape(-1, 9, 5))
        return np.zeros((len(settings), 61, 66))

    def measure(feats, body):
        return {"step_left": np.zeros(len(feats)), "step_right": np.zeros(len(feats))}

    monkeypatch.setattr(claims.gait, "measure", measure)
    for radius, dial in ((1.3, True), (1.3, False), (None, True)):
        seen.clear()
        code = Code("dial", 5, "monotone", lambda x: x, decode, phase=(3, 4), phase_radius=radius)
        claims.sweep(code, 0, body=None, cfg=replace(CLAIMS, base_points=200, phase_dial=dial))
        (settings,) = seen
        np.testing.assert_allclose(settings[:, :, 0], np.broadcast_to(np.linspace(-2, 2, 9), (200, 9)))  # swept
        radii = np.hypot(settings[:, :, 3], settings[:, :, 4])
        if radius is not None and dial:
            np.testing.assert_allclose(radii, 1.3)
        else:
            assert radii.std() > 0.3 and radii.min() < 0.3  # N(0, 1) each
    with pytest.raises(ValueError, match="claims.phase_dial must be true or false"):
        claims.ClaimsConfig.from_config({**conf_section("analysis.evaluate.claims"), "phase_dial": "yes"}, seed=0)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"readout": "regression"}, "analysis.pca.readout=regression needs a method fitted to the gait factors"),
        ({"readout": "quadratic"}, "analysis.pca.readout=quadratic needs a method fitted to the gait factors"),
        ({"readout_ridge": -0.1}, "analysis.pca.readout_ridge must be a number >= 0"),
        ({"readout_ridge": "small"}, "analysis.pca.readout_ridge must be a number >= 0"),
        ({"phase_free": True}, "analysis.pca.phase_free=True needs a method fitted"),
        ({"phase_dial": True}, "analysis.pca.phase_dial=True needs a method fitted"),
        ({"readout": "projected"}, "analysis.pca.readout must be one of"),
        ({"phase_dial": "yes"}, "analysis.pca.phase_dial must be true or false"),
        ({"phase_coupling": True}, "analysis.pca.phase_coupling=True needs a method fitted"),
        ({"phase_coupling": 1}, "analysis.pca.phase_coupling must be true or false"),
        ({"method": "ica"}, "analysis.pca.method must be one of"),
    ],
)
def test_settings_a_method_cannot_take_are_refused_by_key(change, message):
    paper = {"method": "pca", "readout": "inverse", "readout_ridge": 0.0, "phase_free": False, "phase_dial": False,
             "phase_coupling": False}
    no_rounds = replace(decouple.DecoupleConfig.from_config(conf_section("analysis.pca.decouple")), rounds=0)
    calibrated = calibration.CalibrationConfig.from_config(conf_section("analysis.pca.calibration"))
    uncalibrated = replace(calibrated, bases=0)
    check_method_settings(paper, no_rounds, no_rounds, uncalibrated)
    with pytest.raises(ValueError, match=message):
        check_method_settings({**paper, **change}, no_rounds, no_rounds, uncalibrated)
    with pytest.raises(ValueError, match="analysis.pca.calibration.bases=300 needs a method fitted"):
        check_method_settings(paper, no_rounds, no_rounds, calibrated)
    with pytest.raises(ValueError, match="analysis.pca.straighten.rounds=4 needs a method fitted"):
        check_method_settings(paper, no_rounds, replace(no_rounds, rounds=4), uncalibrated)


def test_the_figures_rest_the_phase_on_its_dial_not_at_its_centre():
    sliders = pca.Sliders(np.eye(5, 8), np.zeros(8), np.ones(5), np.ones(5), np.full(5, 0.2), method="regression",
                          reading="monotone", factors=("step_left", "step_right", "turning", "cos_phase", "sin_phase"),
                          factor_mean=np.zeros(5), factor_sd=np.ones(5), phase_radius=1.3)  # fmt: skip
    rest, says = resting_setting(sliders)
    np.testing.assert_array_equal(rest, [0.0, 0.0, 0.0, 1.3, 0.0])
    assert says == "the others 0, the stride phase on its dial at 0°"
    rest, says = resting_setting(replace(sliders, phase_radius=None))
    np.testing.assert_array_equal(rest, np.zeros(5))
    assert says == "the others 0"
