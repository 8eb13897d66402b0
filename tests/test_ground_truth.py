"""Ground-truth disentanglement and proxy validation (walkvae.analysis.ground_truth) on the synthetic set."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from walkvae.analysis.ground_truth import (
    ground_truth_block,
    read_true_factors,
    source_true_factors,
    true_names,
    window_true_factors,
)
from walkvae.config import CONF_DIR, compose
from walkvae.synthetic.dataset import SyntheticConfig, generate_dataset

FACTORS = ["step_left", "step_right", "turning", "speed"]


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    raw = yaml.safe_load((CONF_DIR / "synthetic" / "default.yaml").read_text())
    raw.pop("out_dir")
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
        moved, _ = retarget_clip(motion, "cmu_motionbuilder", common, settings, cfg["retarget"].get("rigs"))
        item = ClipInput("synthetic", path.stem, path.stem[:5], global_positions(moved), 60.0, moved.skeleton.names)
        _, starts, f = clip_windows(item, fcfg)
        clips += [path.stem] * len(starts)
        for k in factors:
            factors[k].append(f[k])
    return np.array(clips), {k: np.concatenate(v) for k, v in factors.items()}, fcfg


def test_true_factors_read_from_the_index(synthetic, tmp_path):
    table = read_true_factors(synthetic / "INDEX.tsv")
    assert len(table) == 8 and set(table["syn01_001"]) >= {"true_step_left", "true_turning_deg_s", "true_speed"}
    plain = tmp_path / "INDEX.tsv"
    plain.write_text("file\tsubject\tcategory\n01_01.bvh\t01\twalk\n")
    assert read_true_factors(plain) == {}
    sources = {"synthetic": {"index": str(synthetic / "INDEX.tsv")}, "cmu": {"index": str(plain)}}
    by_source = source_true_factors(sources)
    assert list(by_source) == ["synthetic"]
    got = window_true_factors(by_source, ["synthetic", "cmu"], ["syn01_001", "01_01"], ["true_step_left"])
    assert got[0, 0] == table["syn01_001"]["true_step_left"] and np.isnan(got[1, 0])
    assert true_names(FACTORS) == ["true_step_left", "true_step_right", "true_turning_deg_s", "true_speed"]
    with pytest.raises(KeyError, match="no true factor"):
        true_names(["stride"])


def test_proxies_through_the_pipeline_recover_the_true_factors(synthetic, pipeline_windows):
    """Factors round-trip: retargeted windows' proxies equal the true step lengths within 2 cm, turning within 5%."""
    clips, proxies, fcfg = pipeline_windows
    table = {"synthetic": read_true_factors(synthetic / "INDEX.tsv")}
    names = true_names(FACTORS) + ["true_cadence"]
    true = window_true_factors(table, ["synthetic"] * len(clips), clips, names)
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
    block = ground_truth_block(
        {"oracle": true[:, :3]}, {"oracle": names[:3]}, truths, np.asarray(clips), measured, permutations=5
    )
    agree = block["measured_vs_true"]
    assert agree["step_left"]["pearson"] > 0.98 and agree["step_right"]["pearson"] > 0.98
    assert agree["turning"]["pearson"] > 0.98 and agree["speed"]["pearson"] > 0.9
    assert agree["cadence"]["mae"] < 0.1 and agree["step_left"]["mae"] < 0.01
    assert block["oracle"]["mig_excess"] > 0.15  # few clips: the plug-in MI of unrelated codes is biased up


def test_scores_high_for_a_disentangled_code_and_low_for_noise():
    rng = np.random.default_rng(0)
    true = rng.uniform(size=(1500, 4))
    true[::10] = np.nan  # windows without true factors are left out
    order = [2, 0, 3, 1]
    good = np.nan_to_num(true[:, order]) * [2.0, -1.0, 0.5, 3.0] + 0.01 * rng.standard_normal((1500, 4))
    noise = rng.standard_normal((1500, 4))
    names = [f"f{i}" for i in range(4)]
    truths = {n: true[:, j] for j, n in enumerate(names)}
    groups = np.repeat(np.arange(150), 10)
    block = ground_truth_block({"good": good, "noise": noise}, {"good": names, "noise": names}, truths, groups)
    assert block["good"]["n"] == 1350 and block["good"]["factors"] == names
    assert block["good"]["mig"] > 0.5 and block["noise"]["mig"] < 0.1
    assert block["good"]["mig_excess"] > 0.4 and block["noise"]["mig_excess"] < 0.01
    assert block["good"]["sap"] > 0.5 and block["noise"]["sap"] < 0.1
    assert block["good"]["dci"]["disentanglement"] > 0.8 > block["noise"]["dci"]["disentanglement"]
    nothing = {n: np.full(1500, np.nan) for n in names}
    with pytest.raises(ValueError, match="no window has true factors"):
        ground_truth_block({"good": good}, {"good": names}, nothing, groups)


def test_an_index_without_factor_columns_has_no_true_factors(tmp_path):
    # CMU's index has a `true_fps` column: a frame rate, not a gait factor
    index = tmp_path / "INDEX.tsv"
    index.write_text("file\tsubject\tclip\ttrue_fps\n02_01.bvh\t02\t02_01\t120\n")
    assert read_true_factors(index) == {}
    assert source_true_factors({"cmu": {"index": str(index)}}) == {}
