"""Ground-truth disentanglement and proxy validation (walkvae.analysis.ground_truth) on the synthetic set."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from conf_sections import conf_section
from walkvae.analysis import disentanglement as dis
from walkvae.analysis.disentanglement import DCIConfig
from walkvae.analysis.ground_truth import ground_truth_block, true_names, window_truths
from walkvae.config import CONF_DIR, compose
from walkvae.data.ingest import read_index
from walkvae.features import factors as fac
from walkvae.synthetic.dataset import SyntheticConfig, generate_dataset

DCI = DCIConfig.from_config(conf_section("analysis.evaluate.disentanglement.dci"), seed=0)
SCORING = dis.NullScoring.from_config(conf_section("analysis.evaluate.disentanglement"), seed=0)

FACTORS = ["step_left", "step_right", "turning", "speed"]


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    raw = yaml.safe_load((CONF_DIR / "synthetic" / "default.yaml").read_text())
    raw.update(clips=8, duration_s=[3.0, 3.5])
    out = tmp_path_factory.mktemp("gt") / "synthetic"
    generate_dataset(SyntheticConfig.from_config(raw), out)
    return out


@pytest.fixture(scope="module")
def pipeline_windows(synthetic):
    """The clips through resample -> retarget -> features windows, as the stages do (library calls)."""
    from walkvae.features.windows import ClipInput, FeatureConfig, clip_windows
    from walkvae.motion.bvh import read_bvh
    from walkvae.motion.fk import global_positions
    from walkvae.motion.resample import resample
    from walkvae.motion.retarget import RetargetSettings, common_skeleton, retarget_clip

    cfg = compose(["data=synthetic"])
    common = common_skeleton(cfg["skeleton"])
    settings = RetargetSettings.from_config(cfg["retarget"])
    fcfg = FeatureConfig.from_config(cfg["features"])
    clips, factors = [], {k: [] for k in ("step_left", "step_right", "turning_deg", "speed", "cadence")}
    for path in sorted(synthetic.glob("*.bvh")):
        motion = resample(read_bvh(path, 0.056444), 60.0)
        moved, _ = retarget_clip(motion, "cmu_motionbuilder", common, settings, cfg["retarget"]["rigs"])
        item = ClipInput("synthetic", path.stem, path.stem[:5], global_positions(moved), 60.0, moved.skeleton.names)
        _, starts, f = clip_windows(item, fcfg)
        clips += [path.stem] * len(starts)
        for k in factors:
            factors[k].append(f[k])
    return np.array(clips), {k: np.concatenate(v) for k, v in factors.items()}, fcfg


def index_truths(synthetic) -> dict[str, dict[str, float]]:
    """clip -> true factors, as ingest carries the index columns in a clip's metadata."""
    rows = read_index(synthetic / "INDEX.tsv")
    return {Path(name).stem: fac.true_factors(row, f"INDEX.tsv {name}") for name, row in rows.items()}


def test_the_windows_file_carries_each_clips_true_factors(synthetic):
    from walkvae.features.windows import ClipInput, WindowSet

    truth = index_truths(synthetic)
    assert len(truth) == 8 and set(truth["syn01_001"]) == set(fac.TRUE_OF_PROXY.values())
    windows = WindowSet(61)
    factors = {k: np.zeros(2) for k in ("step_left", "step_right", "turning_deg", "speed", "cadence", "phase")}
    x = np.zeros((2, 61, 66), np.float32)
    windows.add(ClipInput("synthetic", "syn01_001", "syn01", np.zeros((70, 21, 3)), 60.0,
                          truth=truth["syn01_001"]), "train", x, np.array([0, 5]), factors)  # fmt: skip
    windows.add(ClipInput("cmu", "01_01", "01", np.zeros((70, 21, 3)), 60.0), "test", x, np.array([0, 5]), factors)
    arrays = windows.arrays()
    np.testing.assert_array_equal(arrays["true_step_left"][:2], truth["syn01_001"]["true_step_left"])
    assert np.isnan(arrays["true_step_left"][2:]).all()
    got = window_truths(arrays, np.array([0, 3]), ["true_speed", "true_nothing"])
    assert got["true_speed"][0] == truth["syn01_001"]["true_speed"] and np.isnan(got["true_speed"][1])
    assert np.isnan(got["true_nothing"]).all()
    only_cmu = WindowSet(61)
    only_cmu.add(ClipInput("cmu", "01_01", "01", np.zeros((70, 21, 3)), 60.0), "test", x, np.array([0, 5]), factors)
    assert not any(k.startswith("true_") for k in only_cmu.arrays())  # a set without true factors has none
    assert true_names(FACTORS) == ["true_step_left", "true_step_right", "true_turning_deg_s", "true_speed"]
    with pytest.raises(KeyError, match="no true factor"):
        true_names(["stride"])


def test_a_true_factor_that_is_no_number_names_its_clip():
    with pytest.raises(ValueError, match=r"store.npz: clip syn01_001: true_step_left is 'abc'"):
        fac.true_factors({"true_step_left": "abc"}, "store.npz: clip syn01_001")
    with pytest.raises(ValueError, match="true_speed is 'nan'"):
        fac.true_factors({"true_speed": "nan"}, "x")


def test_proxies_through_the_pipeline_recover_the_true_factors(synthetic, pipeline_windows):
    """Factors round-trip: retargeted windows' proxies equal the true step lengths within 2 cm, turning within 5%."""
    clips, proxies, fcfg = pipeline_windows
    truth = index_truths(synthetic)
    names = true_names(FACTORS) + ["true_cadence"]
    true = np.array([[truth[c][n] for n in names] for c in clips])
    seconds = (fcfg.length - 1) / fcfg.fps
    assert np.abs(proxies["step_left"] - true[:, 0]).max() < 0.02
    assert np.abs(proxies["step_right"] - true[:, 1]).max() < 0.02
    turn_err = np.abs(proxies["turning_deg"] - true[:, 2] * seconds)
    assert np.median(turn_err / np.maximum(np.abs(true[:, 2] * seconds), 1.0)) < 0.05
    measured = {
        "step_left": proxies["step_left"],
        "step_right": proxies["step_right"],
        "turning": proxies["turning_deg"] / seconds,
        "speed": proxies["speed"],
        "cadence": proxies["cadence"],
    }
    truths = {n: true[:, j] for j, n in enumerate(names)}
    oracle = {"oracle": true[:, :3]}
    few_shuffles = replace(SCORING, permutations=5)
    block = ground_truth_block(oracle, {"oracle": names[:3]}, truths, np.asarray(clips), DCI, few_shuffles, measured)
    agree = block["measured_vs_true"]
    assert agree["step_left"]["pearson"] > 0.98 and agree["step_right"]["pearson"] > 0.98
    assert agree["turning"]["pearson"] > 0.98 and agree["speed"]["pearson"] > 0.9
    assert agree["cadence"]["mae"] < 0.1 and agree["step_left"]["mae"] < 0.01
    assert block["oracle"]["mig_excess"] > 0.15  # few clips: the plug-in MI of unrelated codes is biased up


def test_scores_high_for_a_disentangled_code_and_low_for_noise():
    rng = np.random.default_rng(0)
    true = np.repeat(rng.uniform(size=(150, 4)), 10, axis=0)  # 150 clips of 10 windows
    true[::10] = np.nan  # windows without true factors are left out
    order = [2, 0, 3, 1]
    good = np.nan_to_num(true[:, order]) * [2.0, -1.0, 0.5, 3.0] + 0.01 * rng.standard_normal((1500, 4))
    noise = rng.standard_normal((1500, 4))
    names = [f"f{i}" for i in range(4)]
    truths = {n: true[:, j] for j, n in enumerate(names)}
    groups = np.repeat(np.arange(150), 10)
    block = ground_truth_block({"good": good, "noise": noise}, {"good": names, "noise": names}, truths, groups, DCI,
                               SCORING)
    assert block["good"]["n"] == 1350 and block["good"]["factors"] == names
    assert block["good"]["mig"] > 0.5 and block["noise"]["mig"] < 0.1
    assert block["good"]["mig_excess"] > 0.4 and block["noise"]["mig_excess"] < 0.01
    assert block["good"]["sap"] > 0.5 and block["noise"]["sap"] < 0.1
    assert block["good"]["dci"]["disentanglement"] > 0.8 > block["noise"]["dci"]["disentanglement"]
    nothing = {n: np.full(1500, np.nan) for n in names}
    with pytest.raises(ValueError, match="no window has true factors"):
        ground_truth_block({"good": good}, {"good": names}, nothing, groups, DCI, SCORING)


def test_an_index_without_factor_columns_has_no_true_factors():
    # CMU's index has a `true_fps` column: a frame rate, not a gait factor
    assert fac.true_factors({"file": "02_01.bvh", "subject": "02", "true_fps": "120"}, "INDEX.tsv:2") == {}


def _clips_with_true_factors(rng, clips=30, windows=19):
    """Standardised true factors of ``clips`` clips (constant over each clip's windows), the windows' clip."""
    groups = np.repeat(np.arange(clips), windows)
    true = rng.standard_normal((clips, 3))[groups]
    return true, groups


def test_clustered_mig_credits_factors_not_clip_identity():
    # the synthetic test subject's shape: 30 clips of ~19 windows, one factor value per clip
    rng = np.random.default_rng(0)
    true, groups = _clips_with_true_factors(rng)
    identity = rng.standard_normal((30, 3))[groups]  # tells the clips apart, unrelated to the factors
    noise = 0.3 * rng.standard_normal(true.shape)  # within-clip variation of a code
    good = true + noise
    steps_only = np.c_[true[:, :2], identity[:, 2]] + noise  # its turning code is clip identity
    codes = {"good": good, "steps_only": steps_only, "identity": identity + noise}
    score = {name: dis.clustered_scores_with_null(code, true, groups, SCORING) for name, code in codes.items()}
    assert score["good"]["bins"] == 3 and score["good"]["n_groups"] == 30
    assert score["good"]["mig_excess"] > 0.3
    assert score["identity"]["mig_excess"] < 0.02 and score["identity"]["sap_excess"] < 0.02
    assert min(score["good"]["mig_per_factor"]) > 0.3
    # two factors of three captured: the turning factor has no gap, the steps keep theirs
    left, right, turning = score["steps_only"]["mig_per_factor"]
    assert turning < 0.1 and min(left, right) > 0.3
    # the window-level score on 20 bins (2/3 of a clip per bin) is the flaw this replaces: every code tells
    # the clips apart, so the good code's gap all but closes
    window_level = dis.scores_with_null(good, true, SCORING)
    assert window_level["mig"] < 0.25 * score["good"]["mig"] and window_level["mig_excess"] < 0.1


def test_clustered_scores_refuse_factors_that_vary_within_a_clip():
    rng = np.random.default_rng(1)
    true, groups = _clips_with_true_factors(rng, clips=10, windows=5)
    true[7, 1] += 0.1  # row 7 is in clip 1
    with pytest.raises(ValueError, match="vary within group 1"):
        dis.clustered_scores_with_null(true, true, groups, SCORING)
