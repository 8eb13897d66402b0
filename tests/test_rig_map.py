"""Rig maps beyond the two built-in rigs: signed rest bends, the T-pose blend, the Daz-style CMU rig against
the Motionbuilder copy of the same clip, and the one-line errors for sources without a usable rig."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from conf_sections import conf_section
from walkvae import common_skeleton as cs
from walkvae.cli import FILES_SOURCE
from walkvae.config import CONF_DIR, compose
from walkvae.data.ingest import Source, drop_tpose, tpose_settings
from walkvae.data.tpose import blend_end, lead_in_end
from walkvae.features import local_frame as lf
from walkvae.features.windows import retarget_left_out
from walkvae.motion import quat
from walkvae.motion.bvh import read_bvh
from walkvae.motion.conventions import CM_M, CMU_UNIT_M
from walkvae.motion.fk import global_positions
from walkvae.motion.resample import resample
from walkvae.motion.retarget import (
    RetargetError,
    RetargetSettings,
    RigCache,
    bend_difference,
    check_source_rigs,
    common_skeleton,
    load_rig,
    retarget,
    rig_from_config,
)
from walkvae.motion.skeleton import Motion, Skeleton

RETARGET = RetargetSettings.from_config(compose()["retarget"])
TPOSE = tpose_settings(conf_section("ingest"))
ROLES = lf.JointRoles.from_names(cs.common_skeleton().names, conf_section("features.joints"))


def unit(*v):
    v = np.array(v, dtype=float)
    return v / np.linalg.norm(v)


@pytest.fixture(scope="module")
def params() -> dict:
    return compose(["data=cmu_bandai"])


@pytest.fixture(scope="module")
def common(params):
    return common_skeleton(params["skeleton"])


# ---------------------------------------------------------------- rest bends


def test_bend_difference_same_side_is_the_angle_difference():
    up = unit(0, 1, 0)
    common = (up, unit(0, 1, np.tan(np.radians(10))))  # bends 10° forward
    rig = (up, unit(0, 1, np.tan(np.radians(25))))  # bends 25° forward
    assert np.degrees(bend_difference(common, rig)) == pytest.approx(-15.0)


def test_bend_difference_other_side_swings_across_the_parent():
    """A rig head tilted 10° forward of its neck, a common head tilted 9° back: the bone must turn 19°
    back, not 1° further forward (what the unsigned angles gave)."""
    neck = unit(0, 1, 0)
    common = (neck, unit(0, 1, -np.tan(np.radians(9))))
    rig = (neck, unit(0, 1, np.tan(np.radians(10))))
    assert np.degrees(bend_difference(common, rig)) == pytest.approx(-19.0)


# ---------------------------------------------------------------- T-pose blend


def two_joint_motion(arm_angles_deg) -> Motion:
    """A root and an arm joint whose arm turns down from horizontal by the given angles per frame."""
    sk = Skeleton(("root", "arm", "hand"), np.array([-1, 0, 1]), np.array([[0, 0, 0], [0.2, 0.4, 0], [0.6, 0, 0]]),
                  (("Xposition", "Yposition", "Zposition", "Zrotation"), ("Zrotation",), ("Zrotation",)))
    angles = np.radians(np.asarray(arm_angles_deg, dtype=float))
    rot = quat.identity((len(angles), 3))
    rot[:, 1] = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), -angles)
    pos = np.broadcast_to(sk.offsets, (len(angles), 3, 3)).copy()
    return Motion(sk, rot, pos, 120.0, "toy")


def test_blend_end_finds_where_the_pose_stops_moving_away_from_the_tpose():
    swing = 70 + 3 * np.sin(np.arange(20) / 3)  # the motion: arms down, swinging a little
    blended = two_joint_motion([0, 14, 28, 42, 56, *swing])  # T-pose, then four blend frames
    assert blend_end(blended, growth=0.05, max_frames=12) == 5
    direct = two_joint_motion([0, *swing])  # the Motionbuilder files: the motion starts at frame 1
    assert blend_end(direct, growth=0.05, max_frames=12) == 1
    endless = two_joint_motion(np.linspace(0, 90, 30))  # never settles: capped
    assert blend_end(endless, growth=0.05, max_frames=12) == 12


def test_lead_in_ends_at_the_last_root_jump_near_the_start():
    swing = 70 + 3 * np.sin(np.arange(30) / 3)
    held = two_joint_motion(swing)
    held.positions[:4, 0] = 0.0  # the bind pose at the origin for four frames, then the motion 0.4 m away
    held.positions[4:, 0] += [0.0, 0.4, 0.0]
    assert lead_in_end(held, max_root_speed_mps=20.0, max_frames=12) == 4
    assert lead_in_end(held, max_root_speed_mps=20.0, max_frames=2) == 0  # the jump is past the window
    walking = two_joint_motion(swing)
    walking.positions[:, 0, 2] = np.arange(30) * 1.5 / 120  # 1.5 m/s: no jump
    assert lead_in_end(walking, max_root_speed_mps=20.0, max_frames=12) == 0
    assert lead_in_end(two_joint_motion([0.0]), max_root_speed_mps=20.0, max_frames=12) == 0


@pytest.mark.mocap
def test_ingest_drops_the_bind_frames_before_the_motion(mocap_root):
    """CMU 09_10 holds the bind pose at the origin for its first frames on both rigs (four frames on the
    Motionbuilder rig, converted from ASF/AMC: no T-pose there; five on the Daz-style one, whose frame 0
    is no T-pose either); 07_12 has a T-pose then a bind frame."""
    source = Source.from_config("s", {**FILES_SOURCE, "root": str(mocap_root), "unit_scale": 1.0})
    for folder, unit_scale, clip, frames in (("cmu", CMU_UNIT_M, "09_10", 4), ("cmu_daz", CM_M, "09_10", 5),
                                             ("cmu", CMU_UNIT_M, "07_12", 2)):
        motion = read_bvh(mocap_root / folder / f"{clip}.bvh", unit_scale)
        assert drop_tpose(motion, source, TPOSE)[1] == frames, (folder, clip)
    keep = Source.from_config("s", {**FILES_SOURCE, "root": str(mocap_root), "unit_scale": 1.0, "tpose": "false"})
    assert drop_tpose(read_bvh(mocap_root / "cmu" / "09_10.bvh", CMU_UNIT_M), keep, TPOSE)[1] == 0


@pytest.mark.mocap
def test_ingest_drops_the_daz_blend_and_one_motionbuilder_frame(mocap_root):
    source = Source.from_config("s", {**FILES_SOURCE, "root": str(mocap_root), "unit_scale": 1.0})
    for folder, unit_scale, clip, frames in (("cmu_daz", CM_M, "02_01", 5), ("cmu_daz", CM_M, "12_01", 5),
                                             ("cmu", CMU_UNIT_M, "02_01", 1), ("cmu", CMU_UNIT_M, "07_01", 1)):
        motion = read_bvh(mocap_root / folder / f"{clip}.bvh", unit_scale)
        assert drop_tpose(motion, source, TPOSE)[1] == frames, (folder, clip)


# ---------------------------------------------------------------- Daz-style vs Motionbuilder


def same_clip_on_both_rigs(mocap_root, clip: str, seconds: float = 3.0):
    source = Source.from_config("s", {**FILES_SOURCE, "root": str(mocap_root), "unit_scale": 1.0})
    settings = TPOSE
    mb, mb_drop = drop_tpose(read_bvh(mocap_root / "cmu" / f"{clip}.bvh", CMU_UNIT_M), source, settings)
    dz, dz_drop = drop_tpose(read_bvh(mocap_root / "cmu_daz" / f"{clip}.bvh", CM_M), source, settings)
    mb = mb.frames(dz_drop - mb_drop)  # both cgspeed files: the same file frames
    n = int(seconds * 120)
    return resample(mb.frames(0, n), 60.0), resample(dz.frames(0, n), 60.0)


def body_local(motion, rig, common) -> np.ndarray:
    out, _ = retarget(motion, rig, common, RETARGET)
    feats, _ = lf.features(global_positions(out), 60.0, ROLES, 0.333, 5.0)
    return feats[:, :63].reshape(len(feats), 21, 3)


@pytest.mark.mocap
@pytest.mark.slow
def test_daz_rig_lands_near_the_motionbuilder_copy_and_its_rest_bends_matter(mocap_root, common):
    mb, dz = same_clip_on_both_rigs(mocap_root, "02_01")
    ref = body_local(mb, load_rig("cmu_motionbuilder", common), common)
    rig = load_rig("cmu_daz", common)
    err = np.linalg.norm(body_local(dz, rig, common) - ref, axis=-1)
    hands = [cs.common_skeleton().index(n) for n in ("LeftHand", "RightHand", "LeftHandIndex1", "RightHandIndex1")]
    head = cs.common_skeleton().index("Head")
    assert err.mean() < 0.035 and err[:, hands].mean() < 0.06, (err.mean(), err[:, hands].mean())
    # Without its rest bends (bent elbows and wrists, head forward) the same map puts the hands ~9 cm off.
    plain = rig_from_config("cmu_daz_plain", {"joints": {k: v[0].joint if not v[0].end_site else
                                                         {"end_site": v[0].joint} for k, v in rig.joints.items()}},
                            common)
    plain_err = np.linalg.norm(body_local(dz, plain, common) - ref, axis=-1)
    assert plain_err[:, hands].mean() > err[:, hands].mean() + 0.02
    assert plain_err[:, head].mean() > err[:, head].mean() + 0.01


@pytest.mark.mocap
@pytest.mark.slow
def test_the_daz_rest_knee_bend_is_taken_out_and_raises_the_body(mocap_root, common):
    """With the Daz rig's knee rest bend (shin entries in rest_directions) the body stands about 2 cm
    higher, and its knees and hips land nearer the Motionbuilder copy's than without."""
    mb, dz = same_clip_on_both_rigs(mocap_root, "02_01")
    ref = body_local(mb, load_rig("cmu_motionbuilder", common), common)
    cfg = yaml.safe_load((CONF_DIR / "rig" / "cmu_daz.yaml").read_text())
    straight = {**cfg, "rest_directions": {k: v for k, v in cfg["rest_directions"].items()
                                           if k not in ("LeftLeg", "RightLeg", "LeftFoot", "RightFoot")}}  # fmt: skip
    bent, flat = (body_local(dz, rig_from_config(n, c, common), common) for n, c in (("b", cfg), ("s", straight)))
    legs = [cs.common_skeleton().index(n) for n in ("Hips", "LeftUpLeg", "RightUpLeg", "LeftLeg", "RightLeg")]
    lift = np.median(bent[:, 0, 1] - flat[:, 0, 1])
    assert 0.01 < lift < 0.04, lift
    err_bent = np.linalg.norm(bent - ref, axis=-1)[:, legs].mean()
    err_flat = np.linalg.norm(flat - ref, axis=-1)[:, legs].mean()
    assert err_bent < err_flat - 0.003, (err_bent, err_flat)


# ---------------------------------------------------------------- clear failures


def test_a_source_without_a_rig_or_with_an_unknown_one_is_one_line_naming_the_key(common):
    cache = RigCache(common)
    with pytest.raises(RetargetError, match=r"^data\.sources\.mine\.rig: missing.*known: .*cmu_daz") as err:
        check_source_rigs({"mine": {"root": "x"}}, cache)
    assert "\n" not in str(err.value)
    with pytest.raises(RetargetError, match=r"^data\.sources\.mine\.rig: rig 'daz_typo': no rig file") as err:
        check_source_rigs({"mine": {"root": "x", "rig": "daz_typo"}}, cache)
    assert "\n" not in str(err.value)
    assert set(check_source_rigs({"a": {"rig": "cmu_daz"}, "b": {"rig": "bandai"}}, cache)) == {"a", "b"}


def test_the_features_manifest_lists_the_clips_retarget_left_out():
    report = {"clips": [
        {"source": "cmu_daz", "clip": "02_01", "status": "ok"},
        {"source": "cmu_daz", "clip": "09_10", "subject": "09", "status": "failed", "error": "cmu_daz/09_10: why"},
        {"source": "other", "clip": "x", "status": "failed", "error": "not this source"},
    ]}  # fmt: skip
    left_out = retarget_left_out(report, ["cmu_daz"])
    assert [(e["clip"], e["status"], e["reason"]) for e in left_out] == [("09_10", "skipped", "cmu_daz/09_10: why")]
