"""Body-local features and their inversion, gait proxy factors, windows and subject splits."""

from __future__ import annotations

import csv
from dataclasses import replace

import numpy as np
import pytest

from conf_sections import conf_section
from features_helpers import constructed_walk
from walkvae.common_skeleton import common_skeleton
from walkvae.config import ParamsError
from walkvae.features import factors as fac
from walkvae.features import local_frame as lf
from walkvae.features import windows as win
from walkvae.motion.bvh import read_bvh
from walkvae.motion.conventions import CMU_UNIT_M
from walkvae.motion.fk import global_positions
from walkvae.motion.resample import resample

ROLES = lf.JointRoles.from_names(common_skeleton().names, conf_section("features.joints"))
FPS = 60.0


def cmu_positions(mocap_root, clip: str) -> np.ndarray:
    """Global positions ``[F, 21, 3]`` at 60 fps of the 21 kept joints of a CMU clip (T-pose frame dropped)."""
    with open(mocap_root / "cmu" / "INDEX.tsv") as fh:
        origin = {r["clip"]: r["origin"] for r in csv.DictReader(fh, delimiter="\t")}[clip]
    motion = read_bvh(mocap_root / "cmu" / f"{clip}.bvh", unit_scale=CMU_UNIT_M)
    if origin.startswith("cgspeed"):
        motion = motion.frames(1)
    motion = resample(motion, FPS)
    return lf.reorder_joints(global_positions(motion), motion.skeleton.names)


# ---------------------------------------------------------------- local frame


def test_channel_layout_constants():
    assert lf.num_joints() == 21 and lf.num_channels() == 66
    assert np.arange(66)[[lf.VEL_X, lf.VEL_Z, lf.YAW_RATE]].tolist() == [63, 64, 65]
    assert common_skeleton().names[0] == "Hips"


def test_facing_and_velocity_units_on_a_known_walk():
    yaw0 = 0.7
    positions, truth = constructed_walk(curvature=0.5, yaw0=yaw0)
    X, frame = lf.features(positions, FPS, ROLES, sigma_s=0.0)
    # the walk starts facing yaw0 (+ = left of +Z) and turns left at the known rate
    assert frame.yaw[0] == pytest.approx(truth["yaw_start"], abs=1e-9)
    assert truth["yaw_start"] != pytest.approx(0.0, abs=0.3)
    np.testing.assert_allclose(X[:-1, lf.YAW_RATE], truth["yaw_rate"], atol=1e-6)  # rad/s
    np.testing.assert_allclose(np.hypot(X[:-1, lf.VEL_X], X[:-1, lf.VEL_Z]), truth["speed"], rtol=1e-4)  # m/s
    assert np.all(X[:-1, lf.VEL_Z] > 0.99 * truth["speed"])  # travel is forward in the body frame
    # root sits on the local origin; left hand on +x; heights are above the clip's ground (toe level)
    np.testing.assert_allclose(X[:, [0, 2]], 0.0, atol=1e-12)
    left_hand = 3 * common_skeleton().index("LeftHand")
    assert np.all(X[:, left_hand] > 0.15)
    assert X[:, 1].min() == pytest.approx(0.95 - 0.03, abs=1e-9)


def test_integrate_inverts_features_on_a_constructed_walk():
    positions, _ = constructed_walk(curvature=-0.8, yaw0=-2.0)
    X, frame = lf.features(positions, FPS, ROLES, sigma_s=0.333)
    back = lf.integrate(X, FPS, origin=frame.origin[0], yaw0=frame.yaw[0])
    np.testing.assert_allclose(back, positions, atol=1e-9)


def test_bad_shapes_are_reported():
    with pytest.raises(ValueError, match=r"\[F, 21, 3\]"):
        lf.features(np.zeros((10, 20, 3)), FPS, ROLES)
    with pytest.raises(ValueError, match=r"\[F, 66\]"):
        lf.integrate(np.zeros((10, 65)), FPS)
    with pytest.raises(KeyError, match="LeftToeBase"):
        lf.reorder_joints(np.zeros((2, 20, 3)), [n for n in common_skeleton().names if n != "LeftToeBase"])
    with pytest.raises(KeyError, match="features.joints.root"):
        lf.JointRoles.from_names(common_skeleton().names, {**conf_section("features.joints"), "root": "Pelvis"})


@pytest.mark.mocap
@pytest.mark.parametrize("clip", ["16_17", "35_01"])  # a 90-degree left turn; a straight walk (T-pose file)
def test_integrate_recovers_cmu_fk_positions_to_1mm(mocap_root, clip):
    positions = cmu_positions(mocap_root, clip)
    X, frame = lf.features(positions, FPS, ROLES, sigma_s=0.333)
    X = X.astype(np.float32)  # as stored in windows.npz
    back = lf.integrate(X, FPS, origin=frame.origin[0], yaw0=frame.yaw[0])
    error = np.linalg.norm(back - positions, axis=-1)
    assert error.max() <= 1e-3, f"{clip}: max joint error {error.max() * 1000:.4f} mm over {len(X)} frames"
    # the clip really moves and turns, so the check is not trivial
    assert np.linalg.norm(positions[-1, 0, [0, 2]] - positions[0, 0, [0, 2]]) > 2.0


# ---------------------------------------------------------------- factors

CONTACTS = fac.ContactParams.from_config(conf_section("features.contacts"))


def _gait(positions):
    X, frame = lf.features(positions, FPS, ROLES, sigma_s=0.333)
    return fac.clip_gait(positions, X, frame, ROLES, CONTACTS, FPS)


def test_contacts_and_step_lengths_of_an_asymmetric_straight_walk():
    positions, truth = constructed_walk(step_left=0.75, step_right=0.45, half_width=0.1, curvature=0.0)
    gait = _gait(positions)
    assert np.abs(gait.onsets_left - truth["onsets_left"]).max() <= 1
    assert np.abs(gait.onsets_right - truth["onsets_right"][: len(gait.onsets_right)]).max() <= 1
    assert len(gait.onsets_right) >= len(truth["onsets_right"]) - 1  # a step landing on the last frame may go unseen
    np.testing.assert_allclose(gait.steps_left, truth["step_left"], atol=0.01)
    np.testing.assert_allclose(gait.steps_right, truth["step_right"], atol=0.01)
    for start in range(0, len(positions) - 61, 17):
        f = fac.window_factors(gait, start, 61)
        assert f["step_left"] == pytest.approx(truth["step_left"], abs=0.01)
        assert f["step_right"] == pytest.approx(truth["step_right"], abs=0.01)
        assert f["step_left"] - f["step_right"] > 0.25  # left and right are not swapped
        assert abs(f["turning_deg"]) < 0.01
        assert f["speed"] == pytest.approx(truth["speed"], rel=1e-3)
        if start >= 30:
            assert f["cadence"] == pytest.approx(truth["cadence"], rel=0.05)


@pytest.mark.parametrize("curvature", [0.5, -0.4])
def test_turning_speed_cadence_and_phase_of_a_curved_walk(curvature):
    positions, truth = constructed_walk(curvature=curvature, steps=14, yaw0=1.0)
    gait = _gait(positions)
    expected_turn = np.degrees(truth["yaw_rate"]) * 60 / FPS  # 61 frames span 60 frame intervals
    for start in (60, 120, 200):
        f = fac.window_factors(gait, start, 61)
        assert f["turning_deg"] == pytest.approx(expected_turn, abs=0.05)
        assert np.sign(f["turning_deg"]) == np.sign(curvature)  # + = left
        assert f["speed"] == pytest.approx(truth["speed"], rel=1e-3)
        assert f["cadence"] == pytest.approx(truth["cadence"], rel=0.05)
    # phase: the first step inside the window; left steps land at frames 30, 90 ..., right at 60, 120 ...
    assert fac.window_factors(gait, 75, 61)["phase"] == 1
    assert fac.window_factors(gait, 100, 61)["phase"] == -1


def test_standing_still_has_no_steps():
    positions, _ = constructed_walk(steps=4)
    still = np.repeat(positions[:1], 120, axis=0)
    f = fac.window_factors(_gait(still), 0, 61)
    assert (f["step_left"], f["step_right"], f["cadence"], f["phase"]) == (0.0, 0.0, 0.0, 0)
    assert f["speed"] == 0.0


def test_clean_contacts_fills_gaps_and_drops_blips():
    mask = np.array([0, 1, 1, 1, 0, 1, 1, 1, 0, 0, 0, 1, 0, 0], dtype=bool)
    out = fac.clean_contacts(mask, min_contact=2, min_gap=2)
    assert out.tolist() == [0, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0]
    assert fac.onsets(out).tolist() == [1]


# ---------------------------------------------------------------- windows and splits

FEATURES = win.FeatureConfig.from_config(conf_section("features"))
SPLITS_CFG = {
    "sources": {"cmu": {"train": ["07", "16"], "val": ["12"], "test": ["05"]}},
    "unlisted": "hash",
    "hash_fractions": {"val": 0.3, "test": 0.3},
}


def test_split_rule_named_and_hashed():
    rule = win.SplitRule.from_config(SPLITS_CFG)
    assert [rule.split("cmu", s) for s in ("07", "12", "05")] == ["train", "val", "test"]
    styles = [f"style{i}" for i in range(200)]
    hashed = [rule.split("bandai", s) for s in styles]
    assert hashed == [rule.split("bandai", s) for s in styles]  # stable
    counts = {s: hashed.count(s) for s in win.SPLITS}
    assert 40 < counts["val"] < 80 and 40 < counts["test"] < 80
    assert win.SplitRule.from_config({**SPLITS_CFG, "unlisted": "train"}).split("bandai", "x") == "train"
    with pytest.raises(ValueError, match="both"):
        win.SplitRule.from_config({**SPLITS_CFG, "sources": {"cmu": {"train": ["07"], "test": ["07"]}}})
    with pytest.raises(KeyError, match="unknown split"):
        win.SplitRule.from_config({**SPLITS_CFG, "sources": {"cmu": {"holdout": ["07"]}}})


def test_features_config_refuses_unknown_and_missing_keys_by_their_dotted_path():
    features = conf_section("features")
    with pytest.raises(ParamsError, match=r"^features\.windw: unknown key \(known: splits, in_dir"):
        win.FeatureConfig.from_config({**features, "windw": {"length": 61, "stride": 10}})
    with pytest.raises(ParamsError, match=r"^features\.window\.stride: missing"):
        win.FeatureConfig.from_config({**features, "window": {"length": 61}})
    with pytest.raises(ParamsError, match=r"^features\.contacts\.speeed: unknown key"):
        win.FeatureConfig.from_config({**features, "contacts": {**features["contacts"], "speeed": 0.4}})
    without = {k: v for k, v in features["contacts"].items() if k != "min_gap_s"}
    with pytest.raises(ParamsError, match=r"^features\.contacts\.min_gap_s: missing"):
        win.FeatureConfig.from_config({**features, "contacts": without})
    with pytest.raises(ParamsError, match=r"^features\.splits\.hash_fractions\.test: missing"):
        win.SplitRule.from_config({**SPLITS_CFG, "hash_fractions": {"val": 0.3}})


def _clips():
    subjects = ["07", "16", "12", "05", "99"]
    for i, subject in enumerate(subjects):
        positions, _ = constructed_walk(curvature=0.2 * (i - 2), steps=8 + i)
        yield win.ClipInput("cmu", f"{subject}_01", subject, positions, FPS)
    yield win.ClipInput("cmu", "07_02", "07", constructed_walk(steps=1)[0], FPS)  # 31 frames: too short
    yield win.ClipInput("cmu", "07_03", "07", constructed_walk(steps=4)[0], 120.0)  # wrong frame rate
    broken = constructed_walk(steps=4)[0]
    broken[50, 3] = np.nan
    yield win.ClipInput("cmu", "07_04", "07", broken, FPS)
    yield win.ClipInput("cmu", "07_05", "", constructed_walk(steps=4)[0], FPS)  # no subject


def test_windows_have_no_subject_overlap_and_the_manifest_lists_every_clip():
    cfg = replace(FEATURES, length=61, stride=10, splits=win.SplitRule.from_config(SPLITS_CFG))
    arrays, manifest = win.build_windows(_clips(), cfg)
    assert arrays["X"].shape[1:] == (61, 66) and arrays["X"].dtype == np.float32
    n = len(arrays["X"])
    for key in (*win.STRING_KEYS, *win.FLOAT_KEYS, *win.INT_KEYS):
        assert arrays[key].shape == (n,), key
        assert arrays[key].dtype != object
    by_split = {s: set(arrays["subject"][arrays["split"] == s]) for s in win.SPLITS}
    assert by_split["val"] >= {"12"} and by_split["test"] >= {"05"} and by_split["train"] >= {"07", "16"}
    for a in win.SPLITS:
        for b in win.SPLITS:
            if a < b:
                assert not by_split[a] & by_split[b], (a, b)
    assert [m["clip"] for m in manifest] == ["07_01", "16_01", "12_01", "05_01", "99_01"] + [
        f"07_0{i}" for i in range(2, 6)
    ]
    skipped = {m["clip"]: m["reason"] for m in manifest if m["status"] == "skipped"}
    assert "shorter than a window" in skipped["07_02"] and "07_02" in skipped["07_02"]
    assert "120 fps" in skipped["07_03"]
    assert "non-finite" in skipped["07_04"] and "frame 50" in skipped["07_04"]
    assert "no subject" in skipped["07_05"]
    ok = [m for m in manifest if m["status"] == "ok"]
    assert sum(m["windows"] for m in ok) == n
    # windows are slices of the clip's features, starting every stride frames
    first = arrays["clip"] == "07_01"
    assert arrays["start"][first].tolist() == list(range(0, 241 - 61 + 1, 10))
    summary = win.summarize(arrays, manifest)
    assert summary["clips_skipped"] == 4 and summary["windows"] == n


def test_window_starts():
    assert win.window_starts(61, 61, 10).tolist() == [0]
    assert win.window_starts(60, 61, 10).tolist() == []
    assert win.window_starts(100, 61, 15).tolist() == [0, 15, 30]


@pytest.mark.mocap
def test_integrate_recovers_retargeted_fk_positions_to_1mm(mocap_root):
    import yaml

    from walkvae.config import CONF_DIR
    from walkvae.motion import retarget as rt

    with open(CONF_DIR / "skeleton" / "common21.yaml") as fh:
        common = rt.common_skeleton(yaml.safe_load(fh))
    motion = resample(read_bvh(mocap_root / "cmu" / "16_19.bvh", unit_scale=CMU_UNIT_M), FPS)  # 90-degree right turn
    retargeted, _ = rt.retarget(motion, rt.load_rig("cmu_motionbuilder", common), common,
                                 rt.RetargetSettings.from_config(conf_section("retarget")), clip="16_19")
    positions = lf.reorder_joints(global_positions(retargeted), retargeted.skeleton.names)
    X, frame = lf.features(positions, FPS, ROLES, sigma_s=0.333)
    back = lf.integrate(X.astype(np.float32), FPS, origin=frame.origin[0], yaw0=frame.yaw[0])
    assert np.linalg.norm(back - positions, axis=-1).max() <= 1e-3
    gait = fac.clip_gait(positions, X, frame, ROLES, CONTACTS, FPS)
    turn = np.degrees(frame.yaw[-1] - frame.yaw[0])
    assert -110 < turn < -70  # a right turn is negative
    assert len(gait.onsets_left) >= 2 and len(gait.onsets_right) >= 2
    assert 0.3 < np.median(np.concatenate([gait.steps_left, gait.steps_right])) < 0.9


def test_the_mirror_swaps_the_legs_and_the_turning_direction():
    from gait_oracle import walker_features
    from walkvae.analysis.gait import clip_factors
    from walkvae.analysis.report import body_from_params
    from walkvae.config import compose
    from walkvae.features.mirror import mirror_features, mirror_normalised, mirror_permutation

    body = body_from_params(compose())
    feats = walker_features(0.65, 0.45, 25.0)
    mirrored = mirror_features(feats)
    a, b = clip_factors(feats, body), clip_factors(mirrored, body)
    assert b["step_left"] == pytest.approx(a["step_right"], abs=1e-6)
    assert b["step_right"] == pytest.approx(a["step_left"], abs=1e-6)
    assert b["turning"] == pytest.approx(-a["turning"], abs=1e-6) and b["lead"] == -a["lead"]
    np.testing.assert_allclose(mirror_features(mirrored), feats)  # a mirror of a mirror is the walk itself
    perm = mirror_permutation()
    assert (perm[perm] == np.arange(len(perm))).all()
    mean, std = feats.mean(axis=0), feats.std(axis=0) + 0.1
    x = (feats - mean) / std
    np.testing.assert_allclose(mirror_normalised(x, mean, std), (mirrored - mean) / std, atol=1e-9)
