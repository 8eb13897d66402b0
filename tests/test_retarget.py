"""Retargeting onto the common 21-joint skeleton: CMU near identity, rest-pose compensation between two
rigs with different bind poses, Bandai feet / bones / facing, and the bad-input errors."""

from __future__ import annotations

import copy
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from conf_sections import conf_section
from walkvae.config import ParamsError, compose, params_text
from walkvae.io import read_motions, write_motions
from walkvae.motion import quat
from walkvae.motion.bvh import read_bvh
from walkvae.motion.conventions import CM_M, CMU_UNIT_M
from walkvae.motion.fk import fk, global_positions, motion_fk
from walkvae.motion.resample import resample
from walkvae.motion.retarget import (
    CommonSkeleton,
    RetargetError,
    RetargetSettings,
    RigCache,
    bind_map,
    common_skeleton,
    load_rig,
    rest_pose,
    retarget,
    rig_from_config,
    smooth_envelope,
    source_points,
)
from walkvae.motion.rig_check import CheckSettings
from walkvae.motion.skeleton import Motion, Skeleton
from walkvae.stages.retarget import retarget_store

PROJECT = Path(__file__).resolve().parents[1]
RETARGET = RetargetSettings.from_config(conf_section("retarget"))
FPS = 60.0


@pytest.fixture(scope="module")
def cfg() -> dict:
    return compose(["data=cmu_bandai"])


@pytest.fixture(scope="module")
def common(cfg) -> CommonSkeleton:
    return common_skeleton(cfg["skeleton"])


def cmu_clip(mocap_root, name: str, seconds: float = 3.0) -> Motion:
    motion = read_bvh(mocap_root / "cmu" / f"{name}.bvh", CMU_UNIT_M).frames(1)  # cgspeed T-pose frame
    motion = resample(motion, FPS)
    return motion.frames(0, int(seconds * FPS))


def bandai_clip(mocap_root, name: str) -> Motion:
    return resample(read_bvh(mocap_root / "bandai" / f"{name}.bvh", CM_M), FPS)


def mapped_source(motion: Motion, rig, common) -> np.ndarray:
    """Global positions ``[F, 21, 3]`` of the source points the rig maps the common joints to."""
    g_rot, g_pos = motion_fk(motion)
    return source_points(g_rot, g_pos, bind_map(rig, motion.skeleton, common))


def own_skeleton(motion: Motion, rig, common) -> CommonSkeleton:
    """A common skeleton with the clip's own bone vectors (its bind pose) instead of the CMU mean."""
    sk = motion.skeleton
    zero = quat.identity((1, sk.num_joints))
    _, pos = fk(zero, sk.offsets[None], sk.parents)
    p = source_points(zero, pos, bind_map(rig, sk, common))[0]
    parents = common.skeleton.parents
    offsets = np.array([p[j] - p[parents[j]] if j else np.zeros(3) for j in range(len(parents))])
    # Flat-foot heights measured the way retarget measures the source's, so that the scale is 1.
    src, i = mapped_source(motion, rig, common), common.skeleton.index
    toe = np.percentile(src[:, [i("LeftToeBase"), i("RightToeBase")], 1], 5)
    ankle = np.percentile(src[:, [i("LeftFoot"), i("RightFoot")], 1], 5)
    return CommonSkeleton(Skeleton(common.skeleton.names, parents, offsets, common.skeleton.channels), toe, ankle)


def facing(positions: np.ndarray, names) -> np.ndarray:
    """Heading angle ``[F]`` (radians) of hips + shoulders across × up."""
    i = list(names).index
    across = positions[:, i("LeftUpLeg")] - positions[:, i("RightUpLeg")]
    across = across + positions[:, i("LeftArm")] - positions[:, i("RightArm")]
    fwd = np.cross(across, np.array([0.0, 1.0, 0.0]))
    return np.arctan2(fwd[:, 0], fwd[:, 2])


def angle_diff(a, b):
    return np.abs(np.angle(np.exp(1j * (a - b))))


# ---------------------------------------------------------------- config


def test_common_skeleton_is_the_contract_order(common):
    names = (
        "Hips LeftUpLeg LeftLeg LeftFoot LeftToeBase RightUpLeg RightLeg RightFoot RightToeBase Spine Spine1 Neck1 "
        "Head LeftArm LeftForeArm LeftHand LeftHandIndex1 RightArm RightForeArm RightHand RightHandIndex1"
    )
    assert common.skeleton.names == tuple(names.split())
    assert 0.75 < common.leg_length < 0.95  # metres, a CMU-sized adult
    # Symmetric: right side is the mirror image of the left.
    sk = common.skeleton
    for j, n in enumerate(sk.names):
        if n.startswith("Left"):
            np.testing.assert_allclose(sk.offsets[sk.index(n.replace("Left", "Right"))], sk.offsets[j] * [-1, 1, 1])


def test_rigs_are_params_and_files(cfg, common):
    for name in ("cmu_motionbuilder", "bandai"):
        from_params = load_rig(name, common, cfg["retarget"]["rigs"])
        from_file = load_rig(name, common)
        assert from_params.joints == from_file.joints and from_params.required == from_file.required
    for source in cfg["data"]["sources"].values():
        load_rig(source["rig"], common)  # every configured source names an existing rig


# ---------------------------------------------------------------- CMU: near identity


@pytest.mark.mocap
def test_cmu_on_its_own_skeleton_reproduces_fk(mocap_root, common):
    motion = cmu_clip(mocap_root, "02_01")
    rig = load_rig("cmu_motionbuilder", common)
    own = own_skeleton(motion, rig, common)
    out, report = retarget(motion, rig, own, RETARGET)
    src = mapped_source(motion, rig, common)
    got = global_positions(out)
    err = np.linalg.norm((got - got[:, :1]) - report["scale"] * (src - src[:, :1]), axis=-1)
    assert err.max() < 1e-3, err.max()
    assert abs(report["scale"] - 1.0) < 1e-3
    # Heights: the toe contact level lands on the target's, the rest follows scaled.
    np.testing.assert_allclose(got[:, 0, [0, 2]], report["scale"] * src[:, 0, [0, 2]], atol=1e-9)


@pytest.mark.mocap
def test_cmu_on_mean_skeleton_keeps_bone_directions_and_reaches_targets(mocap_root, common):
    motion = cmu_clip(mocap_root, "16_15")
    rig = load_rig("cmu_motionbuilder", common)
    src = mapped_source(motion, rig, common)
    sk = common.skeleton
    out, _ = retarget(motion, rig, common, replace(RETARGET, ik_legs=False, ik_arms=False))
    got = global_positions(out)
    single = [c for c in range(1, 21) if len(sk.children(sk.parents[c])) == 1]
    d_got = got[:, single] - got[:, sk.parents[single]]
    d_src = src[:, single] - src[:, sk.parents[single]]
    cos = np.sum(d_got * d_src, -1) / np.linalg.norm(d_got, axis=-1) / np.linalg.norm(d_src, axis=-1)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 0.1
    # With IK the toes and wrists sit on their targets (the arms' IK is off by default: the wrists then
    # follow the arms' bone directions, a centimetre or so from the scaled source wrist).
    _, report = retarget(motion, rig, common, replace(RETARGET, ik_arms=True))
    assert report["feet_residual_mean_m"] < 1e-3 and report["hands_residual_max_m"] < 1e-3
    _, report = retarget(motion, rig, common, RETARGET)
    assert report["feet_residual_mean_m"] < 1e-3 and 1e-3 < report["hands_residual_max_m"] < 0.05


# ---------------------------------------------------------------- rest-pose compensation


def rebind(motion: Motion, seed: int = 0) -> Motion:
    """The same motion on a rig whose bind pose differs: each joint's frame turned by a random constant
    rotation ``C_j`` (so global rotations become ``G C``, offsets ``C_parent⁻¹ o``)."""
    rng = np.random.default_rng(seed)
    sk = motion.skeleton
    c = quat.normalize(rng.normal(size=(sk.num_joints, 4)))
    parents = sk.parents
    offsets = sk.offsets.copy()
    offsets[1:] = quat.rotate(quat.conjugate(c[parents[1:]]), sk.offsets[1:])
    end_sites = {j: quat.rotate(quat.conjugate(c[j]), o) for j, o in sk.end_sites.items()}
    rot = motion.rotations.copy()
    rot[:, 0] = quat.mul(rot[:, 0], c[0])
    rot[:, 1:] = quat.mul(quat.mul(quat.conjugate(c[parents[1:]]), rot[:, 1:]), c[1:])
    pos = np.broadcast_to(offsets, motion.positions.shape).copy()
    pos[:, 0] = motion.positions[:, 0]
    skeleton = Skeleton(sk.names, parents, offsets, sk.channels, end_sites)
    return Motion(skeleton, rot, pos, motion.fps, motion.source)


@pytest.mark.mocap
def test_rest_pose_compensation_two_rigs_same_result(mocap_root, common):
    motion = cmu_clip(mocap_root, "02_02", seconds=2.0)
    other = rebind(motion)
    np.testing.assert_allclose(global_positions(other), global_positions(motion), atol=1e-9)  # same motion
    assert np.abs(other.skeleton.offsets - motion.skeleton.offsets).max() > 0.05  # different bind pose
    rig = load_rig("cmu_motionbuilder", common)
    a, _ = retarget(motion, rig, common, RETARGET)
    # Rig B's bind pose is no T-pose; like any such rig its file declares where its hips' and chest's
    # children point at rest (here: rig A's layout). Every other bone is compensated automatically.
    layouts = rest_pose(rig, motion.skeleton, bind_map(rig, motion.skeleton, common), common).layouts
    sk = common.skeleton
    rest_directions = {
        sk.names[c]: d.tolist() for j, dirs in layouts.items() for c, d in zip(sk.children(j), dirs, strict=True)
    }
    rig_b = rig_from_config("rig_b", {**rig_cfg("cmu_motionbuilder"), "rest_directions": rest_directions}, common)
    b, _ = retarget(other, rig_b, common, RETARGET)
    assert np.abs(global_positions(a) - global_positions(b)).max() < 1e-6
    # Declaring rig A's own layout changes nothing for rig A.
    a2, _ = retarget(
        motion,
        rig_from_config("rig_a", {**rig_cfg("cmu_motionbuilder"), "rest_directions": rest_directions}, common),
        common,
        RETARGET,
    )
    assert np.abs(global_positions(a2) - global_positions(a)).max() < 1e-9
    # Copying the local rotations without compensation bends the limbs wrongly.
    naive = global_positions(a.with_values(rotations=other.rotations[:, bind_map(rig, other.skeleton, common).joint]))
    assert np.linalg.norm(naive - global_positions(a), axis=-1).max() > 0.2


# ---------------------------------------------------------------- Bandai


@pytest.mark.mocap
@pytest.mark.parametrize("name", ["dataset-1_walk_normal_001", "dataset-2_walk-turn-left_active_001"])
def test_bandai_feet_bones_facing(mocap_root, common, cfg, name):
    settings = RetargetSettings.from_config(cfg["retarget"])
    motion = bandai_clip(mocap_root, name)
    rig = load_rig("bandai", common)
    out, report = retarget(motion, rig, common, settings)
    got = global_positions(out)
    src = mapped_source(motion, rig, common)
    sk = common.skeleton
    # Bones at the target lengths.
    lengths = np.linalg.norm(got[:, 1:] - got[:, sk.parents[1:]], axis=-1)
    np.testing.assert_allclose(
        lengths, np.broadcast_to(np.linalg.norm(sk.offsets[1:], axis=-1), lengths.shape), atol=1e-6
    )
    # Feet on the ground: the toes' contact level is the common skeleton's flat-foot toe height.
    toes = [sk.index("LeftToeBase"), sk.index("RightToeBase")]
    assert abs(np.percentile(got[:, toes, 1], 5) - common.toe_height_m) < 0.005
    assert got[:, toes, 1].min() > -0.01
    assert report["contact_frames"] > 0.2 * len(got)
    assert report["contact_toe_height_mean_m"] < common.toe_height_m + settings.contact_height_m
    # Flat feet stay flat: during contact the target's ankle is not far above its flat-foot height.
    ankles = [sk.index("LeftFoot"), sk.index("RightFoot")]
    assert abs(np.percentile(got[:, ankles, 1], 5) - common.ankle_height_m) < 0.02
    # Foot sliding no worse than the source's (scaled), measured here on the toes while in contact.
    for t in toes:
        speed = lambda x: np.linalg.norm(np.gradient(x[:, [0, 2]], axis=0), axis=-1) * FPS  # noqa: E731
        contact = (src[:, t, 1] < np.percentile(src[:, t, 1], 5) + 0.03) & (speed(src[:, t]) < 0.4)
        assert speed(got[:, t])[contact].mean() <= report["scale"] * speed(src[:, t])[contact].mean() * 1.05 + 1e-3
    # Facing and travel direction preserved.
    assert np.degrees(angle_diff(facing(got, sk.names), facing(src, sk.names))).mean() < 3.0
    travel_got, travel_src = got[-1, 0] - got[0, 0], src[-1, 0] - src[0, 0]
    assert np.degrees(angle_diff(np.arctan2(*travel_got[[0, 2]]), np.arctan2(*travel_src[[0, 2]]))) < 1.0
    assert 0.9 < report["scale"] < 1.1


def test_root_drop_envelope_is_smooth_and_covers_the_need():
    need = np.zeros(200)
    need[80:84] = 0.02  # a foot out of reach for four frames
    drop = smooth_envelope(need, sigma=6.0)
    assert np.all(drop >= need - 1e-3)  # covers it (to a millimetre)
    assert np.abs(np.diff(drop)).max() < 0.003  # no pop: < 3 mm per frame
    assert drop[:40].max() < 1e-6 and drop[-40:].max() < 1e-6  # local


# ---------------------------------------------------------------- bad input


def test_rig_with_unmapped_required_joint(common):
    cfg = yaml.safe_load((PROJECT / "conf" / "rig" / "bandai.yaml").read_text())
    del cfg["joints"]["LeftToeBase"]
    with pytest.raises(RetargetError, match=r"rig 'broken'.*LeftToeBase.*not mapped"):
        rig_from_config("broken", cfg, common)
    cfg = rig_cfg("bandai")
    cfg["joints"]["LeftPinky"] = "Hand_L"
    with pytest.raises(RetargetError, match=r"rig 'extra'.*LeftPinky.*common skeleton lacks"):
        rig_from_config("extra", cfg, common)
    with pytest.raises(RetargetError, match=r"rig 'nope': no rig file"):
        load_rig("nope", common)


def test_retarget_settings_refuse_unknown_and_missing_keys_by_their_dotted_path():
    cfg = conf_section("retarget")
    with pytest.raises(ParamsError, match=r"^retarget\.ground_percentil: unknown key \(known: rigs, in_dir"):
        RetargetSettings.from_config({**cfg, "ground_percentil": 5.0})
    with pytest.raises(ParamsError, match=r"^retarget\.ik\.leg: unknown key.*; missing retarget\.ik\.legs$"):
        ik = {**{k: v for k, v in cfg["ik"].items() if k != "legs"}, "leg": True}
        RetargetSettings.from_config({**cfg, "ik": ik})
    with pytest.raises(ParamsError, match=r"^retarget\.contact\.speed_mps: missing"):
        RetargetSettings.from_config({**cfg, "contact": {"height_m": 0.03}})
    with pytest.raises(ParamsError, match=r"^retarget\.ground_percentile: missing"):
        RetargetSettings.from_config({k: v for k, v in cfg.items() if k != "ground_percentile"})


def test_a_rig_map_may_leave_out_only_its_documented_optional_keys(common):
    mb = rig_cfg("cmu_motionbuilder")
    rig = rig_from_config("mb", {"joints": mb["joints"]}, common)
    assert (rig.required, rig.rest_directions, rig.up_axis, rig.bind_pose) == ((), {}, "y", "rest")
    with pytest.raises(ParamsError, match=r"^retarget\.rigs\.mb\.up_axsi: unknown key \(known: joints, required"):
        rig_from_config("mb", {**mb, "up_axsi": "z"}, common)
    joints = {**mb["joints"], "LeftHand": {"joint": "LeftHand", "offset": [0.0, 0.0, 0.0]}}
    with pytest.raises(ParamsError, match=r"^retarget\.rigs\.mb\.joints\.LeftHand\.offset: unknown key"):
        rig_from_config("mb", {**mb, "joints": joints}, common)


def toy_motion(names=("Hips", "UpperLeg_L"), frames: int = 4) -> Motion:
    sk = Skeleton(names, np.array([-1, 0]), np.array([[0, 1, 0], [0.1, -0.1, 0]]), (("Xposition",), ("Xrotation",)))
    pos = np.broadcast_to(sk.offsets, (frames, 2, 3)).copy()
    return Motion(sk, quat.identity((frames, 2)), pos, FPS, "toy.bvh")


def test_joint_map_naming_a_joint_the_rig_lacks(common):
    rig = load_rig("bandai", common)
    with pytest.raises(RetargetError, match=r"rig 'bandai', clip 'toy'.*required source joint"):
        retarget(toy_motion(), rig, common, RETARGET, clip="toy")
    lenient = rig_from_config("bandai_lenient", {**copy.deepcopy(rig_cfg("bandai")), "required": []}, common)
    with pytest.raises(RetargetError, match=r"rig 'bandai_lenient', clip 'toy': joint map LeftLeg -> 'LowerLeg_L'"):
        retarget(toy_motion(), lenient, common, RETARGET, clip="toy")


def rig_cfg(name: str) -> dict:
    return yaml.safe_load((PROJECT / "conf" / "rig" / f"{name}.yaml").read_text())


@pytest.mark.mocap
def test_store_goes_on_past_bad_clips_and_reports_them(mocap_root, common, tmp_path):
    good = bandai_clip(mocap_root, "dataset-1_walk_normal_001").frames(0, 60)
    items = [
        ("good", good, {"subject": "normal", "rig": "bandai"}),
        ("toy", toy_motion(), {"subject": "x", "rig": "bandai"}),
        ("norig", good, {"subject": "normal", "rig": "no_such_rig"}),
    ]
    write_motions(tmp_path / "in.npz", iter(items))
    entries = retarget_store(
        tmp_path / "in.npz", tmp_path / "out.npz", "bandai", "bandai", RigCache(common), RETARGET,
        CheckSettings.from_config(conf_section("retarget.checks")),
    )
    status = {e["clip"]: e for e in entries}
    assert status["good"]["status"] == "ok"
    assert (
        status["toy"]["status"] == "failed"
        and "clip 'toy'" in status["toy"]["error"]
        and "Foot_L" in status["toy"]["error"]
    )
    assert status["norig"]["status"] == "failed" and "no_such_rig" in status["norig"]["error"]
    out = list(read_motions(tmp_path / "out.npz"))
    assert [n for n, _, _ in out] == ["good"]
    name, motion, meta = out[0]
    assert motion.skeleton.names == common.skeleton.names and meta["subject"] == "normal"
    assert meta["retarget"]["feet_residual_max_m"] < 1e-3


@pytest.mark.mocap
@pytest.mark.slow
def test_stage_script_writes_stores_report_and_figure(mocap_root, common, tmp_path):
    """pipelines/retarget.py on a tiny CMU + Bandai input; then CMU alone (the figure adds Bandai from BVH)."""
    import subprocess
    import sys

    resample_dir = tmp_path / "resample"
    cmu = cmu_clip(mocap_root, "02_01", seconds=1.5)
    write_motions(resample_dir / "cmu.npz", iter([("02_01", cmu, {"subject": "02", "rig": "cmu_motionbuilder"})]))
    bandai = bandai_clip(mocap_root, "dataset-1_walk_normal_001").frames(0, 90)
    write_motions(resample_dir / "bandai.npz", iter([("dataset-1_walk_normal_001", bandai, {"subject": "normal"})]))
    out = tmp_path / "retarget"
    params = compose([
        "data=cmu_bandai", f"retarget.in_dir={resample_dir}", f"retarget.out_dir={out}",
        f"retarget.report={out}/report.json", f"retarget.plot.out={tmp_path}/retarget.png",
    ])  # fmt: skip
    (tmp_path / "params.yaml").write_text(params_text(params))
    run = subprocess.run([sys.executable, "pipelines/retarget.py", str(tmp_path / "params.yaml")], cwd=PROJECT,
                         capture_output=True, text=True)  # fmt: skip
    assert run.returncode == 0, run.stderr
    report = json.loads((out / "report.json").read_text())
    assert {e["clip"] for e in report["clips"] if e["status"] == "ok"} == {"02_01", "dataset-1_walk_normal_001"}
    assert report["summary"]["bandai"]["ok"] == 1 and "feet_residual_max_m" in report["summary"]["cmu"]
    assert (tmp_path / "retarget.png").stat().st_size > 10_000
    bandai_file = mocap_root / "bandai" / "dataset-1_walk_normal_001.bvh"

    def cmu_only(extra_file: Path) -> subprocess.CompletedProcess:
        """The stage on the CMU source alone, the figure showing Bandai too from one BVH file."""
        params = compose([
            "data=cmu", f"retarget.in_dir={resample_dir}", f"retarget.out_dir={tmp_path}/cmu_only",
            f"retarget.report={tmp_path}/cmu_only/report.json", f"retarget.plot.out={tmp_path}/cmu_only.png",
            f"+retarget.plot.extra.bandai={{file: '{extra_file}', rig: bandai, unit_scale: 0.01, skip_frames: 0}}",
        ])  # fmt: skip
        (tmp_path / "params.yaml").write_text(params_text(params))
        return subprocess.run([sys.executable, "pipelines/retarget.py", str(tmp_path / "params.yaml")], cwd=PROJECT,
                              capture_output=True, text=True)  # fmt: skip

    run = cmu_only(bandai_file)
    assert run.returncode == 0, run.stderr
    assert list(json.loads((tmp_path / "cmu_only" / "report.json").read_text())["summary"]) == ["cmu"]
    assert (tmp_path / "cmu_only.png").stat().st_size > (tmp_path / "retarget.png").stat().st_size * 0.8
    # a figure that silently left the panel out would depend on which files this machine has
    run = cmu_only(tmp_path / "absent.bvh")
    assert run.returncode != 0 and "retarget.plot.extra.bandai.file" in run.stderr and "absent.bvh" in run.stderr
