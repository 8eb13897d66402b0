"""The claims tests on codes whose answer is known: the synthetic walker decodes slider values to clips
with exactly known factors (tests/gait_oracle.py)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from conf_sections import conf_section
from gait_oracle import BODY, OracleCode, walker_features
from walkvae.analysis import claims as cl
from walkvae.analysis import disentanglement as dis
from walkvae.analysis import gait
from walkvae.analysis import stats as st
from walkvae.analysis.codes import Code
from walkvae.config import ParamsError
from walkvae.features import factors as fac

CLAIMS = cl.ClaimsConfig.from_config(conf_section("analysis.evaluate.claims"), seed=0)
CFG = replace(CLAIMS, base_points=16, bootstrap=30, sweep_values=(-2.0, -1.0, 0.0, 1.0, 2.0))
ROLES = {"left": 0, "right": 1, "turning": 2}
N_WINDOWS = 120


@pytest.fixture(scope="module")
def windows():
    """'Real' windows: the walker at random factors, measured as every window is."""
    values = np.random.default_rng(1).normal(size=(N_WINDOWS, 3))
    factors = cl.with_derived(gait.measure(OracleCode().decode_features(values), BODY))
    clips = np.array([f"clip{i // 3}" for i in range(N_WINDOWS)])  # three windows per clip
    return values, factors, clips


def claims_of(mix, values, factors, clips, encoded=None):
    oracle = OracleCode(mix)
    code = Code("oracle", 3, "monotone", encode=lambda x: x, decode=oracle.decode_features)
    sweeps = {k: cl.sweep(code, k, BODY, CFG) for k in range(3)}
    evidence = cl.CodeEvidence(code, ROLES, sweeps, values if encoded is None else encoded)
    identifiable = cl.identifiability(factors, clips, CFG)
    return cl.code_claims(evidence, factors, clips, cl.data_sds(factors), CFG, identifiable["identifiable"])


@pytest.mark.slow
def test_a_code_equal_to_the_true_factors_passes_every_claim(windows):
    values, factors, clips = windows
    out = claims_of(None, values, factors, clips)
    for claim in ("C1", "C2", "C3", "C4"):
        assert out[claim]["status"] == "pass", (claim, out[claim]["tests"])
    ci = out["C3"]["tests"]["gen_change_sd"]["ci"]
    assert ci[0] <= out["C3"]["tests"]["gen_change_sd"]["value"] <= ci[1]
    effects = out["effects"]  # the oracle's slopes: 8 cm of its own leg, 30 deg/s per unit, nothing else
    assert effects["1"]["role"] == "left" and effects["3"]["role"] == "turning"
    assert effects["1"]["step_left"] == pytest.approx(0.08, abs=0.01) and abs(effects["1"]["step_right"]) < 0.01
    assert effects["2"]["step_right"] == pytest.approx(0.08, abs=0.01) and abs(effects["2"]["turning"]) < 1.0
    assert effects["3"]["turning"] == pytest.approx(30.0, rel=0.1) and abs(effects["3"]["step_left"]) < 0.01


@pytest.mark.slow
def test_a_code_that_mixes_the_legs_fails_the_per_leg_test(windows):
    values, factors, clips = windows
    mix = [[1.0, 1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 0.0, 1.0]]  # slider 1 = both legs, slider 2 = asymmetry
    encoded = values @ np.linalg.inv(np.asarray(mix)).T  # the code's own values of the windows
    out = claims_of(mix, encoded, factors, clips)
    assert out["C1"]["status"] == "fail" and not out["C1"]["tests"]["gen_leg_ratio"]["pass"]
    assert out["C2"]["status"] == "fail"
    assert out["C3"]["status"] == "pass"  # turning is not mixed


@pytest.mark.slow
def test_a_code_that_mixes_turning_into_a_step_fails_c3(windows):
    values, factors, clips = windows
    mix = [[1.0, 0.0, 1.5], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]  # the turning slider also lengthens the left step
    out = claims_of(mix, values, factors, clips)
    assert out["C3"]["status"] == "fail"
    assert not out["C3"]["tests"]["gen_off_step_left_sd"]["pass"]


class BentCode(OracleCode):
    """The oracle whose slider ``source`` also bends factor slider ``bent`` along an inverted U: ``-depth·s²``
    (its end-to-end change over a sweep symmetric about 0 is nil)."""

    def __init__(self, source: int, bent: int, depth: float):
        super().__init__()
        self.source, self.bent, self.depth = source, bent, depth

    def factors_of(self, values: np.ndarray) -> np.ndarray:
        u = np.array(values, dtype=np.float64, ndmin=2)
        u[:, self.bent] -= self.depth * u[:, self.source] ** 2
        return super().factors_of(u)


def bent_claims(source: int, bent: int, depth: float, values, factors, clips):
    oracle = BentCode(source, bent, depth)
    code = Code("bent", 3, "monotone", encode=lambda x: x, decode=oracle.decode_features)
    sweeps = {k: cl.sweep(code, k, BODY, CFG) for k in range(3)}
    evidence = cl.CodeEvidence(code, ROLES, sweeps, values)
    return cl.code_claims(evidence, factors, clips, cl.data_sds(factors), CFG, True)


def test_curve_range_is_the_end_to_end_change_of_a_line_and_the_height_of_a_bend():
    values = np.array([-2.0, -1.0, 0.0, 1.0, 2.0])
    levels = np.random.default_rng(0).normal(size=(40, 1))  # bases at different levels: not a change
    assert cl.curve_range(levels + 0.3 * values, values) == pytest.approx(1.2)
    assert cl.curve_range(levels - 0.5 * values**2, values) == pytest.approx(2.0)
    assert cl.curve_range(levels + 0.0 * values, values) == pytest.approx(0.0, abs=1e-12)
    gaps = levels - 0.5 * values**2
    gaps[:, 1] = np.nan  # a foot that does not step at one value: the curve is fitted through the rest
    assert cl.curve_range(gaps, values) == pytest.approx(2.0)
    assert np.isnan(cl.curve_range(np.full((3, 5), np.nan), values))


@pytest.mark.slow
def test_a_leg_slider_that_bends_the_other_step_fails_the_per_leg_test(windows):
    """Slider 1 bends the right step along an inverted U, 0.6·s² slider units deep (19 cm at ±2, where the
    left step changes 32 cm end to end): its end-to-end change is nil, so only a ratio that sees the bend
    (1.5 here, goal 3) fails it; a bend of a twelfth of that (ratio 18) passes."""
    values, factors, clips = windows
    out = bent_claims(0, 1, 0.6, values, factors, clips)
    tests = out["C1"]["tests"]
    assert out["C1"]["status"] == "fail" and not tests["gen_leg_ratio"]["pass"]
    assert tests["gen_monotone"]["pass"] and tests["gen_change_sd"]["pass"]  # the left step itself is fine
    assert out["C2"]["status"] == "pass" and out["C3"]["status"] == "pass"
    gentle = bent_claims(0, 1, 0.05, values, factors, clips)
    assert gentle["C1"]["status"] == "pass", gentle["C1"]["tests"]


@pytest.mark.slow
def test_a_turning_slider_that_bends_a_step_fails_c3(windows):
    values, factors, clips = windows
    out = bent_claims(2, 0, 0.5, values, factors, clips)
    assert out["C3"]["status"] == "fail" and not out["C3"]["tests"]["gen_off_step_left_sd"]["pass"]
    assert out["C3"]["tests"]["gen_off_step_right_sd"]["pass"]


@pytest.mark.slow
def test_a_shuffled_code_fails_encoding_and_scores_within_its_null(windows):
    values, factors, clips = windows
    shuffled = values[np.random.default_rng(5).permutation(len(values))]
    out = claims_of(None, values, factors, clips, encoded=shuffled)
    assert not out["C3"]["tests"]["enc_abs_rho"]["pass"]
    assert not out["C1"]["tests"]["enc_partial_own"]["pass"]
    true = gait.factor_matrix(factors, gait.CLAIMED_FACTORS)
    keep = st.finite_rows(*true.T)
    scoring = dis.NullScoring.from_config(conf_section("analysis.evaluate.disentanglement"), seed=0)
    scoring = replace(scoring, num_bins=20, permutations=30)
    noise = dis.scores_with_null(shuffled[keep], true[keep], scoring)
    good = dis.scores_with_null(values[keep], true[keep], scoring)
    assert noise["mig_excess"] <= 0.02 and noise["sap_excess"] <= 0.02
    assert good["mig_excess"] > 0.2 and good["sap_excess"] > 0.5


def test_a_decoded_clip_gets_the_factors_of_the_real_clip_it_came_from():
    real = walker_features(0.62, 0.48, 20.0)
    decoded = (real.astype(np.float32) * 1.0).astype(np.float64)  # a lossless round trip through float32
    a, b = gait.clip_factors(real, BODY), gait.clip_factors(decoded, BODY)
    for key in gait.FACTORS:
        assert a[key] == pytest.approx(b[key], abs=1e-4, nan_ok=True), key
    # footprint to footprint (median ankle over each contact) is within a few mm of the walker's own step
    assert a["step_left"] == pytest.approx(0.62, abs=0.01) and a["step_right"] == pytest.approx(0.48, abs=0.01)
    assert a["turning"] == pytest.approx(20.0, abs=0.5)


def test_a_foot_that_takes_no_step_is_nan_for_real_and_decoded_alike():
    feats = walker_features(0.6, 0.6, 0.0, cadence=1.0, phase=0.0)[:25]  # 0.4 s at one step per second
    f = gait.clip_factors(feats, BODY)
    stepped = [k for k in ("step_left", "step_right") if np.isfinite(f[k])]
    assert len(stepped) <= 1
    assert np.isnan(f["phase"]) and np.isnan(f["cadence"])


def _track(points):
    """An ankle track ``[T, 3]`` on the ground from planar (x, z) points."""
    points = np.asarray(points, dtype=np.float64)
    return np.stack([points[:, 0], np.zeros(len(points)), points[:, 1]], axis=1)


def test_a_step_runs_from_footprint_to_footprint_so_a_landing_slide_barely_moves_it():
    # the right foot stands at z = 0 (frames 0-9); the left lands at frame 5 sliding 8 mm a frame for two
    # frames before it stops at z = 0.60, so its onset-frame distance is 0.584
    left_c = np.zeros(12, dtype=bool)
    left_c[5:12] = True
    right_c = np.zeros(12, dtype=bool)
    right_c[0:10] = True
    left = _track([(0.1, 0.3)] * 5 + [(0.1, 0.584), (0.1, 0.592)] + [(0.1, 0.6)] * 5)
    right = _track([(-0.1, 0.0)] * 12)
    steps = fac.footprint_steps(left_c, left, right_c, right)
    assert steps == pytest.approx([np.hypot(0.2, 0.6)])
    # a contact under way at frame 0 is no onset, and an onset with no earlier contact of the other foot
    # has no step
    assert len(fac.footprint_steps(right_c, right, left_c, left)) == 0
    assert len(fac.footprint_steps(left_c, left, np.zeros(12, dtype=bool), right)) == 0


def test_monotone_is_judged_on_the_base_settings_where_the_factor_is_seen():
    # a perfect code at stride phases where, at half the bases, the foot never steps in the window
    values = np.linspace(-2.0, 2.0, 9)
    y = np.tile(0.55 + 0.02 * values, (10, 1))
    y[::2] = np.nan
    out = cl.factor_effect(y, values, 0.1, magnitude=False, tol_sd=0.02)
    assert out["n"] == 5 and out["monotone"] == 1.0 and out["sign_agreement"] == 1.0
    y[1, 4] -= 0.05  # one seen base that turns back
    assert cl.factor_effect(y, values, 0.1, magnitude=False, tol_sd=0.02)["monotone"] == pytest.approx(0.8)


def test_phase_is_zero_at_a_left_onset_and_advances_half_a_cycle_per_step():
    assert gait.stride_phase(np.array([0]), np.array([30])) == pytest.approx(0.0)
    assert gait.stride_phase(np.array([30]), np.array([0])) == pytest.approx(np.pi)
    assert gait.stride_phase(np.array([15]), np.array([45])) == pytest.approx(2 * np.pi - np.pi / 2)
    assert np.isnan(gait.stride_phase(np.array([10]), np.array([])))


def test_the_grouped_split_never_puts_a_clip_on_both_sides():
    groups = np.repeat([f"c{i}" for i in range(40)], 7)
    train, test = dis.grouped_split(groups, 0.8, seed=3)
    assert set(groups[train]).isdisjoint(groups[test])
    assert len(train) + len(test) == len(groups) and len(set(groups[train])) == 32


def test_the_clip_bootstrap_resamples_whole_clips():
    groups = np.repeat(["a", "b", "c"], [2, 3, 4])
    for rows in st.group_bootstrap_indices(groups, 20, seed=0):
        counts = {g: int(np.sum(groups[rows] == g)) for g in "abc"}
        assert all(counts[g] % size == 0 for g, size in zip("abc", (2, 3, 4), strict=True))


def test_partial_spearman_separates_collinear_legs():
    rng = np.random.default_rng(0)
    left = rng.normal(size=2000)
    right = 0.7 * left + 0.7 * rng.normal(size=2000)
    slider = left + 0.1 * rng.normal(size=2000)
    assert st.spearman(slider, right) > 0.5  # marginal ρ says nothing about left vs right
    assert st.partial_spearman(slider, left, right) > 0.9
    assert abs(st.partial_spearman(slider, right, left)) < 0.1


def test_principal_angles_of_the_same_and_of_orthogonal_subspaces():
    basis = np.eye(3, 20)
    assert max(st.principal_angles_deg(basis, basis)) == pytest.approx(0.0, abs=1e-6)
    assert st.principal_angles_deg(basis, np.eye(3, 20, k=3)) == pytest.approx([90.0] * 3)


def test_quantile_bins_hold_equal_counts():
    values = np.concatenate([np.random.default_rng(0).normal(size=990), [1e6] * 10])
    bins = dis.quantile_discretize(values[:, None], 10)[:, 0]
    assert np.bincount(bins).tolist() == [100] * 10
    assert np.bincount(dis.histogram_discretize(values[:, None], 10)[:, 0]).max() == 990  # equal width lumps them


def test_claims_config_is_the_composed_one():
    assert CLAIMS.base_points == 500 and CLAIMS.thresholds.recon_sd_ratio == (0.8, 1.25)


def test_bad_claims_config_names_the_key():
    claims = conf_section("analysis.evaluate.claims")
    with pytest.raises(ParamsError, match=r"analysis\.evaluate\.claims\.base_pointz: unknown key \(known: base_points"):
        cl.ClaimsConfig.from_config({**claims, "base_pointz": 10}, seed=0)
    with pytest.raises(ParamsError, match=r"analysis\.evaluate\.claims\.bootstrap: missing"):
        cl.ClaimsConfig.from_config({k: v for k, v in claims.items() if k != "bootstrap"}, seed=0)
    thresholds = claims["thresholds"]
    with pytest.raises(ParamsError, match=r"analysis\.evaluate\.claims\.thresholds\.turning_rh: unknown key"):
        cl.ClaimsConfig.from_config({**claims, "thresholds": {**thresholds, "turning_rh": 0.5}}, seed=0)
    without_cv = {k: v for k, v in thresholds.items() if k != "cv"}
    with pytest.raises(ParamsError, match=r"analysis\.evaluate\.claims\.thresholds\.cv: missing"):
        cl.ClaimsConfig.from_config({**claims, "thresholds": without_cv}, seed=0)
    with pytest.raises(ValueError, match="crossing zero"):
        cl.ClaimsConfig.from_config({**claims, "sweep_values": [0.5, 1.0, 1.5, 2.0, 2.5]}, seed=0)
    with pytest.raises(ValueError, match="claims.thresholds.turning_rho must be finite"):
        cl.ClaimsConfig.from_config({**claims, "thresholds": {**thresholds, "turning_rho": float("nan")}}, seed=0)
