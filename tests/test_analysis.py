"""Analysis metrics on constructed data where the answer is known."""

import dataclasses

import numpy as np
import pytest

from conf_sections import conf_section
from walkvae.analysis import baseline, disentanglement, latent, pca, quality

DCI = disentanglement.DCIConfig.from_config(conf_section("analysis.evaluate.disentanglement.dci"), seed=0)


def _factors(n=2000, k=4, seed=0):
    return np.random.default_rng(seed).uniform(-1, 1, size=(n, k))


def _rotation(k, seed=1):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(k, k)))
    return q


@pytest.fixture(scope="module")
def independent():
    f = _factors()
    rng = np.random.default_rng(2)
    codes = np.concatenate([f + 0.01 * rng.normal(size=f.shape), 0.3 * rng.normal(size=(len(f), 3))], axis=1)
    return codes, f


@pytest.fixture(scope="module")
def entangled():
    f = _factors()
    # Every code mixes every factor equally (a Hadamard rotation).
    h2 = np.array([[1.0, 1.0], [1.0, -1.0]])
    return f @ (np.kron(h2, h2) / 2.0), f


def test_histogram_discretize_uses_20_equal_bins():
    values = np.linspace(0, 1, 200)[:, None]
    bins = disentanglement.histogram_discretize(values, 20)
    assert bins.min() == 1 and bins.max() == 20
    assert np.all(np.bincount(bins[:, 0])[1:] == 10)


def test_mig_high_for_independent_low_for_entangled(independent, entangled):
    high = disentanglement.mig(*independent)["mig"]
    low = disentanglement.mig(*entangled)["mig"]
    assert high > 0.6
    assert low < 0.15
    assert high > 4 * low


def test_mig_zero_when_a_factor_is_duplicated_in_two_codes():
    f = _factors(k=2)
    codes = np.concatenate([f[:, :1], f[:, :1], f[:, 1:]], axis=1)
    per_factor = disentanglement.mig(codes, f)["per_factor"]
    assert per_factor[0] == pytest.approx(0.0, abs=1e-9)
    assert per_factor[1] > 0.6


def test_sap_high_for_independent_low_for_entangled(independent, entangled):
    assert disentanglement.sap(*independent)["sap"] > 0.9
    assert disentanglement.sap(*entangled)["sap"] < 0.15


def test_sap_matrix_is_squared_correlation():
    rng = np.random.default_rng(0)
    y = rng.normal(size=(500, 1))
    c = np.concatenate([2 * y + rng.normal(size=y.shape), rng.normal(size=y.shape)], axis=1)
    m = disentanglement.sap_matrix(c, y)
    assert m[0, 0] == pytest.approx(np.corrcoef(c[:, 0], y[:, 0])[0, 1] ** 2)


@pytest.mark.parametrize("model", ["gbt_regressor", "lasso", "gbt_classifier"])
def test_dci_separates_independent_from_entangled(independent, entangled, model):
    cfg = dataclasses.replace(DCI, model=model, n_estimators=20, num_bins=5)
    n = 600
    good = disentanglement.dci(independent[0][:n], independent[1][:n], config=cfg)
    bad = disentanglement.dci(entangled[0][:n], entangled[1][:n], config=cfg)
    assert good["disentanglement"] > 0.7 and good["completeness"] > 0.7
    assert bad["disentanglement"] < good["disentanglement"] - 0.3
    assert bad["completeness"] < good["completeness"] - 0.3
    assert good["informativeness"] > 0.5


def test_dci_from_a_planted_importance_matrix():
    assert disentanglement.dci_disentanglement(np.eye(4)) == pytest.approx(1.0, abs=1e-6)
    assert disentanglement.dci_completeness(np.eye(4)) == pytest.approx(1.0, abs=1e-6)
    assert disentanglement.dci_disentanglement(np.ones((4, 4))) == pytest.approx(0.0, abs=1e-6)
    # One code explains both factors: completeness perfect, disentanglement zero.
    one_code = np.array([[1.0, 1.0], [0.0, 0.0]])
    assert disentanglement.dci_completeness(one_code) == pytest.approx(1.0, abs=1e-6)
    assert disentanglement.dci_disentanglement(one_code) == pytest.approx(0.0, abs=1e-6)


def test_metrics_reject_non_finite_codes():
    codes = np.zeros((10, 3))
    codes[0, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        disentanglement.mig(codes, np.zeros((10, 1)))


def test_total_correlation_of_a_rotated_gaussian():
    s1, s2, theta = 2.0, 1.0, np.pi / 4
    rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    cov = rot @ np.diag([s1**2, s2**2]) @ rot.T
    expected = 0.5 * (np.log(cov[0, 0]) + np.log(cov[1, 1]) - np.log(s1**2 * s2**2))
    assert expected == pytest.approx(np.log(1.25))
    z = np.random.default_rng(0).multivariate_normal(np.zeros(2), cov, size=200_000)
    assert latent.gaussian_total_correlation(z) == pytest.approx(expected, abs=0.01)
    axis_aligned = np.random.default_rng(1).normal(size=(200_000, 2)) * [s1, s2]
    assert latent.gaussian_total_correlation(axis_aligned) == pytest.approx(0.0, abs=0.01)


def test_total_correlation_ignores_constant_dims():
    z = np.random.default_rng(0).normal(size=(5000, 3))
    z[:, 2] = 1.0
    assert np.isfinite(latent.gaussian_total_correlation(z))


def test_kl_per_dim_active_units_and_offdiag_corr():
    rng = np.random.default_rng(0)
    n = 10_000
    mu = np.zeros((n, 3))
    mu[:, 0] = rng.normal(size=n)  # active, KL from the mean spread
    mu[:, 1] = 0.05 * rng.normal(size=n)  # var 0.0025 < 0.01: inactive
    logvar = np.zeros((n, 3))
    logvar[:, 2] = np.log(0.25)
    kl = latent.kl_per_dim(mu, logvar)
    assert kl[0] == pytest.approx(0.5, abs=0.03)
    assert kl[2] == pytest.approx(0.5 * (0.25 - 1 - np.log(0.25)))
    count, mask = latent.active_units(mu)
    assert count == 1 and mask.tolist() == [True, False, False]
    corr = rng.normal(size=(n, 2))
    corr[:, 1] = corr[:, 0]
    assert latent.mean_abs_offdiag_corr(corr) == pytest.approx(1.0)
    assert latent.mean_abs_offdiag_corr(rng.normal(size=(n, 4))) < 0.03


def test_pca_recovers_a_planted_subspace_and_round_trips():
    rng = np.random.default_rng(0)
    basis = _rotation(20)[:3]  # orthonormal rows
    stds = np.array([3.0, 2.0, 1.0])
    scores = rng.normal(size=(4000, 3)) * stds
    mu = 0.5 + scores @ basis + 0.02 * rng.normal(size=(4000, 20))
    sl = pca.fit_sliders(mu, 3)
    # Each recovered direction matches the planted one up to sign.
    assert np.allclose(np.abs(np.sum(sl.basis * basis, axis=1)), 1.0, atol=1e-3)
    assert np.allclose(sl.scale, stds, rtol=0.05)
    assert sl.explained_variance_ratio.sum() > 0.99
    values = pca.latent_to_sliders(sl, mu)
    assert np.allclose(values.std(axis=0), 1.0, atol=0.01)
    assert np.allclose(pca.latent_to_sliders(sl, pca.sliders_to_latent(sl, values)), values)
    assert np.allclose(pca.sliders_to_latent(sl, np.zeros(3)), sl.mean)


def test_sliders_save_load(tmp_path):
    mu = np.random.default_rng(0).normal(size=(100, 20))
    sl = pca.fit_sliders(mu, 3)
    pca.save_sliders(sl, tmp_path / "sliders.npz")
    back = pca.load_sliders(tmp_path / "sliders.npz")
    assert back.basis.shape == (3, 20) and back.mean.shape == (20,) and back.scale.shape == (3,)
    assert np.allclose(back.basis, sl.basis, atol=1e-6)
    with pytest.raises(FileNotFoundError, match="pca stage"):
        pca.load_sliders(tmp_path / "missing.npz")
    np.savez(tmp_path / "no_scale.npz", basis=sl.basis, mean=sl.mean)
    with pytest.raises(ValueError, match=r"no_scale.npz: missing array\(s\) \['scale'\]"):
        pca.load_sliders(tmp_path / "no_scale.npz")
    np.savez(tmp_path / "short.npz", basis=sl.basis, mean=sl.mean[:5], scale=sl.scale)
    with pytest.raises(ValueError, match="short.npz: inconsistent shapes"):
        pca.load_sliders(tmp_path / "short.npz")
    (tmp_path / "text.npz").write_text("not an npz")
    with pytest.raises(ValueError, match="text.npz: not a slider file"):
        pca.load_sliders(tmp_path / "text.npz")


@pytest.mark.parametrize("clip_mean", baseline.CLIP_MEANS)
def test_full_pca_baseline_reconstructs_a_planted_low_rank_set(clip_mean):
    rng = np.random.default_rng(0)
    comps = _rotation(61 * 6)[:4]
    x = (rng.normal(size=(300, 4)) @ comps).reshape(300, 61, 6) + rng.normal(size=(300, 1, 1))
    fitted = baseline.fit_full_pca(x, 5, clip_mean=clip_mean)
    err = np.abs(baseline.reconstruct_full(fitted, x) - x).max()
    assert err < 1e-8
    coarse = baseline.fit_full_pca(x, 2, clip_mean=clip_mean)
    assert np.abs(baseline.reconstruct_full(coarse, x) - x).max() > 0.1


def _walk(n_frames=61, fps=60.0, foot_speed=0.0, foot_height=0.0):
    """One clip with 4 joints: root, a hip child, a foot on the ground sliding at ``foot_speed`` m/s."""
    t = np.arange(n_frames) / fps
    pos = np.zeros((n_frames, 4, 3))
    pos[:, 0] = [0.0, 1.0, 0.0]
    pos[:, 1] = [0.1, 0.9, 0.0]
    pos[:, 2, 1] = foot_height
    pos[:, 2, 2] = foot_speed * t
    pos[:, 3] = [0.1, 0.05, 0.0]
    return pos


PARENTS = [-1, 0, 1, 1]


def test_foot_skating_zero_for_planted_feet_and_speed_for_sliding_ones():
    still = _walk()[None]
    assert quality.foot_skating(still, 60.0, [2], [0.05])["skating_cm_s"] == pytest.approx(0.0)
    sliding = _walk(foot_speed=0.3)[None]
    assert quality.foot_skating(sliding, 60.0, [2], [0.05])["skating_cm_s"] == pytest.approx(30.0)
    # A foot in the air does not skate, whatever its speed.
    flying = _walk(foot_speed=2.0, foot_height=0.3)[None]
    result = quality.foot_skating(flying, 60.0, [2], [0.05])
    assert np.isnan(result["skating_cm_s"]) and result["contact_fraction"] == 0.0


def test_bone_length_deviation_acceleration_and_jerk():
    fps = 60.0
    still = _walk()[None]
    assert quality.bone_length_deviation(still, PARENTS) == pytest.approx(0.0, abs=1e-9)
    stretched = still.copy()
    stretched[0, ::2, 3, 1] += 0.02  # the last bone alternates by 2 cm
    assert quality.bone_length_deviation(stretched, PARENTS) == pytest.approx(np.std([0.0, 2.0]) / 3, rel=0.05)
    t = np.arange(61) / fps
    falling = np.zeros((1, 61, 1, 3))
    falling[0, :, 0, 1] = -0.5 * 9.81 * t**2
    assert quality.mean_acceleration(falling, fps) == pytest.approx(9.81)
    assert quality.mean_jerk(falling, fps) == pytest.approx(0.0, abs=1e-6)
    summary = quality.quality_summary(still, fps, PARENTS, [2], [0.05])
    assert set(summary) >= {"foot_skating_cm_s", "bone_length_std_cm", "acceleration_m_s2", "jerk_m_s3"}


def test_dci_fitted_on_one_set_scored_on_another(independent):
    cfg = dataclasses.replace(DCI, n_estimators=20)
    codes, f = independent
    good = disentanglement.all_scores(codes[1000:1300], f[1000:1300], dci_config=cfg, dci_train=(codes[:600], f[:600]))
    assert good["dci"]["disentanglement"] > 0.7 and good["dci"]["informativeness"] > 0.5
    # Predictors fitted on shuffled pairs of codes and factors predict nothing on the held-out set.
    shuffled = f[:600][np.random.default_rng(0).permutation(600)]
    bad = disentanglement.all_scores(codes[1000:1300], f[1000:1300], dci_config=cfg, dci_train=(codes[:600], shuffled))
    assert bad["dci"]["informativeness"] < good["dci"]["informativeness"] - 0.3


def test_regression_sliders_recover_the_latent_direction_of_each_factor():
    rng = np.random.default_rng(0)
    n = 3000
    factors = rng.normal(size=(n, 3)) * [0.05, 0.05, 20.0] + [0.6, 0.6, 0.0]
    phase = rng.uniform(0, 2 * np.pi, size=n)
    nuisance = np.stack([np.cos(phase), np.sin(phase)], axis=1)
    directions = rng.normal(size=(5, 20))  # 3 factor directions (not orthogonal) + 2 phase directions
    z_factors = (factors - factors.mean(0)) / factors.std(0)
    mu = np.concatenate([z_factors, nuisance], axis=1) @ directions + 0.01 * rng.normal(size=(n, 20))
    sl = pca.fit_regression_sliders(mu, factors, nuisance, ("step_left", "step_right", "turning", "cos", "sin"))
    assert sl.method == "regression" and sl.reading == "monotone" and sl.n_sliders == 5
    per_sd = np.concatenate([np.ones(3), nuisance.std(0)])  # the phase columns enter unstandardised
    for k in range(5):
        cos = abs(sl.basis[k] @ directions[k]) / np.linalg.norm(directions[k])
        assert cos > 0.999 and sl.scale[k] == pytest.approx(np.linalg.norm(directions[k]) * per_sd[k], rel=0.01)
    values = rng.normal(size=(10, 5))
    assert np.allclose(pca.latent_to_sliders(sl, pca.sliders_to_latent(sl, values)), values)
    np.testing.assert_allclose(sl.factor_sd[:3], factors.std(0), rtol=1e-6)
    with pytest.raises(ValueError, match="at least 18 windows"):  # 3 per fitted coefficient (5 factors + 1)
        pca.fit_regression_sliders(mu[:17], factors[:17], nuisance[:17], sl.factors)


def test_regression_sliders_survive_a_save_and_load(tmp_path):
    rng = np.random.default_rng(1)
    mu, factors, nuisance = rng.normal(size=(500, 20)), rng.normal(size=(500, 3)), rng.normal(size=(500, 2))
    sl = pca.fit_regression_sliders(mu, factors, nuisance, ("step_left", "step_right", "turning", "cos", "sin"))
    pca.save_sliders(sl, tmp_path / "sliders.npz")
    back = pca.load_sliders(tmp_path / "sliders.npz")
    assert back.method == "regression" and back.reading == "monotone" and back.factors == sl.factors
    np.testing.assert_allclose(back.basis, sl.basis, rtol=1e-5)


def test_decoded_sliders_change_one_decoded_factor_alone_where_regression_sliders_do_not():
    """A decoder whose factors depend linearly on the latent but not quite as the windows' own factors do
    (it mixes some turning into the left step, as a real decoder may): the decoded sliders move their own
    decoded factor by one SD per unit and leave the others (phase included) where they were; the regression
    sliders, fitted to the windows' factors, leak into the others."""
    rng = np.random.default_rng(3)
    n, c = 4000, 12
    z = rng.normal(size=(n, c)) @ rng.normal(size=(c, c)) * 0.3  # correlated latents
    windows_map = rng.normal(size=(5, c))  # how the windows' factors relate to their latent means
    decoder_map = windows_map.copy()
    decoder_map[0] += 0.5 * windows_map[2]  # the decoder's left step also follows the turning direction
    offset = np.array([0.6, 0.6, 0.0, 0.0, 0.0])
    real = z @ windows_map.T + offset + 0.01 * rng.normal(size=(n, 5))
    decoded = z @ decoder_map.T + offset + 0.001 * rng.normal(size=(n, 5))
    decoded[rng.uniform(size=n) < 0.2, 0] = np.nan  # a left foot that does not step: left out of that fit
    sd = real.std(axis=0)
    names = ("step_left", "step_right", "turning", "cos_phase", "sin_phase")
    sl = pca.fit_decoded_sliders(z, decoded, names, sd, offset)
    assert sl.method == "decoded" and sl.reading == "monotone" and sl.n_sliders == 5
    change = (sl.scale[:, None] * sl.basis) @ decoder_map.T / sd  # [slider, factor], factor SDs per unit
    np.testing.assert_allclose(change, np.eye(5), atol=1e-3)
    regression = pca.fit_regression_sliders(z, real[:, :3], real[:, 3:], names)
    leak = (regression.scale[:, None] * regression.basis) @ decoder_map.T / sd
    assert abs(leak[2, 0]) > 0.3  # its turning slider lengthens the decoded left step
    with pytest.raises(ValueError, match="step_left"):
        pca.fit_decoded_sliders(z[:30], decoded[:30], names, sd, offset)


def test_dephased_sliders_ignore_the_phase_directions():
    rng = np.random.default_rng(2)
    n = 2000
    phase = rng.uniform(0, 2 * np.pi, size=n)
    nuisance = np.stack([np.cos(phase), np.sin(phase)], axis=1)
    mu = np.zeros((n, 20))
    mu[:, :2] = 3.0 * nuisance  # the largest variance: the phase circle
    mu[:, 2:5] = rng.normal(size=(n, 3)) * [1.5, 1.0, 0.8]
    plain = pca.fit_sliders(mu, 3)
    dephased = pca.fit_dephased_sliders(mu, nuisance, 3)
    assert np.linalg.norm(plain.basis[:2, :2], axis=1).min() > 0.99  # the paper's PCA picks the phase circle
    assert np.abs(dephased.basis[:, :2]).max() < 0.05
    assert np.linalg.norm(dephased.basis[:, 2:5], axis=1).min() > 0.99
    assert dephased.method == "pca_dephased" and dephased.reading == "monotone"


def test_slider_sweep_axes_hold_the_bands_not_one_odd_clip(tmp_path):
    from walkvae.analysis import plots

    values = np.linspace(-2.0, 2.0, 9)
    cadence = np.tile(1.8 + 0.05 * values, (40, 1)) + np.random.default_rng(0).normal(0, 0.02, (40, 9))
    cadence[0, 3] = 30.0  # one decoded clip measured at 30 steps/s, drawn as a single base
    low, high = np.nanpercentile(cadence, [10, 90], axis=0)
    lo, hi = plots.band_limits(low, high)
    assert lo < low.min() and hi > high.max() and hi < 3.0
    assert plots.band_limits(np.full(9, np.nan), np.full(9, np.nan)) is None
    path = plots.slider_sweeps({"slider 1": {"cadence": cadence}}, values, ["cadence"], {"cadence": "steps/s"},
                               tmp_path / "sweeps.png", "sweeps")  # fmt: skip
    assert path.stat().st_size > 0
