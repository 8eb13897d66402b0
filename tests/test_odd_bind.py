"""Rigs whose bind pose is no pose: real CMU clips re-expressed (``walkvae.motion.rebind``) with every
bone along its joint's local +Y, the root on the hip-joint line, a different Euler order per joint and,
in some files of the folder, Z-up axes, written as BVH and read back. From a yaml map that declares
``bind_pose: none`` and ``up_axis: auto`` they retarget as the original clips do; without those keys
they retarget badly (and ``walkvae rig check`` says so, tests/test_rig_check.py)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from walkvae import common_skeleton as cs
from walkvae.config import CONF_DIR, compose
from walkvae.features import local_frame as lf
from walkvae.features.windows import FeatureConfig
from walkvae.motion import quat
from walkvae.motion.bvh import read_bvh, write_bvh
from walkvae.motion.conventions import CMU_UNIT_M
from walkvae.motion.fk import fk, global_positions
from walkvae.motion.rebind import ORDERS, Y_TO_Z_UP, odd_bind, z_up
from walkvae.motion.resample import resample
from walkvae.motion.retarget import (
    RetargetError,
    RetargetSettings,
    common_skeleton,
    load_rig,
    retarget,
    retarget_trace,
    rig_from_config,
)

FPS = 60.0
RETARGET = RetargetSettings.from_config(compose()["retarget"])
HIPS = ("LeftUpLeg", "RightUpLeg")


@pytest.fixture(scope="module")
def params() -> dict:
    return compose()


@pytest.fixture(scope="module")
def common(params):
    return common_skeleton(params["skeleton"])


def cmu_file_clip(mocap_root, name: str, frames: int = 360):
    """A CMU clip at its file rate without the cgspeed T-pose frame 0."""
    return read_bvh(mocap_root / "cmu" / f"{name}.bvh", CMU_UNIT_M).frames(1, 1 + frames)


def mb_cfg(**keys) -> dict:
    return {**yaml.safe_load((CONF_DIR / "rig" / "cmu_motionbuilder.yaml").read_text()), **keys}


def body_local(motion, params) -> np.ndarray:
    """Body-local joint positions ``[F, 21, 3]`` of a common-skeleton motion (the features' first 63)."""
    fcfg = FeatureConfig.from_config(params["features"])
    roles = lf.JointRoles.from_names(cs.common_skeleton().names, fcfg.roles)
    feats, _ = lf.features(global_positions(motion), motion.fps, roles, fcfg.facing_sigma_s, fcfg.ground_percentile)
    return feats[:, : 3 * lf.num_joints()].reshape(len(feats), lf.num_joints(), 3)


@pytest.mark.mocap
def test_odd_bind_fixture_is_the_same_motion_on_another_rig(mocap_root, tmp_path):
    motion = cmu_file_clip(mocap_root, "02_01", 240)
    odd = odd_bind(motion, HIPS)
    sk, old = odd.skeleton, global_positions(motion)
    new = global_positions(odd)
    # Every joint but the root where it was; the root on the hip-joint line, midway.
    assert np.abs(new[:, 1:] - old[:, 1:]).max() < 1e-9
    mid = 0.5 * (old[:, motion.skeleton.index(HIPS[0])] + old[:, motion.skeleton.index(HIPS[1])])
    assert np.abs(new[:, 0] - mid).max() < 1e-9 and np.abs(old[:, 0] - mid).max() > 0.05
    # The bind: each bone along +Y with its length kept (legs up), no T-pose; a different order per joint.
    for child in ("LeftLeg", "LeftFoot", "LeftArm"):
        off = sk.offsets[sk.index(child)]
        assert abs(off[0]) < 1e-9 and abs(off[2]) < 1e-9
        assert off[1] == pytest.approx(np.linalg.norm(motion.skeleton.offsets[sk.index(child)]))
    bind = fk(quat.identity((sk.num_joints,)), sk.offsets, sk.parents)[1]
    assert bind[sk.index("LeftFoot"), 1] - bind[sk.index("LeftUpLeg"), 1] > 0.7
    assert {sk.rotation_order(j) for j in range(sk.num_joints)} == set(ORDERS)
    # Through a BVH file (centimetres) and back; and Z-up: the whole world turned.
    write_bvh(odd, tmp_path / "odd.bvh", 0.01)
    back = read_bvh(tmp_path / "odd.bvh", 0.01)
    assert np.abs(global_positions(back)[:, 1:] - old[:, 1:]).max() < 1e-6
    up = z_up(odd)
    np.testing.assert_allclose(global_positions(up), quat.rotate(Y_TO_Z_UP, new), atol=1e-9)
    shin = sk.index("LeftLeg")
    assert np.abs(up.skeleton.offsets[shin] - [0.0, 0.0, sk.offsets[shin][1]]).max() < 1e-9


@pytest.mark.mocap
def test_declared_map_retargets_odd_rigs_as_the_original(mocap_root, tmp_path, params, common):
    """A folder with a Y-up and a Z-up file of the odd rig, one map (``bind_pose: none``, ``up_axis:
    auto``): the result does not depend on the bind at all (the original clip with the same keys gives
    the same body to a fraction of a millimetre) and lies within 2 cm mean of the original clip on its
    own map (which keeps each subject's bind layout of hips and shoulders: the remaining difference)."""
    declared = rig_from_config("odd", mb_cfg(bind_pose="none", up_axis="auto"), common)
    undeclared = rig_from_config("odd_undeclared", mb_cfg(), common)
    no_bind = rig_from_config("cmu_no_bind", mb_cfg(bind_pose="none"), common)
    mb = load_rig("cmu_motionbuilder", common)
    for name, turn, up in (("02_01", False, "+y"), ("07_01", True, "+z")):
        motion = cmu_file_clip(mocap_root, name)
        odd = odd_bind(motion, HIPS)
        write_bvh(z_up(odd) if turn else odd, tmp_path / f"{name}.bvh", 0.01)
        converted = resample(read_bvh(tmp_path / f"{name}.bvh", 0.01), FPS)
        original = resample(motion, FPS)
        trace = retarget_trace(converted, declared, common, RETARGET)
        assert trace.report["file_up_axis"] == up
        result = body_local(trace.motion, params)
        same_keys = body_local(retarget(original, no_bind, common, RETARGET)[0], params)
        assert np.abs(result - same_keys).max() < 1e-3, name
        reference = body_local(retarget(original, mb, common, RETARGET)[0], params)
        distance = np.linalg.norm(result - reference, axis=-1)
        assert distance.mean() < 0.02, (name, distance.mean())
        # Legs and body well under that; the shoulders carry the subject's bind layout difference.
        index = cs.common_skeleton().index
        legs = [index(f"{side}{j}") for side in ("Left", "Right") for j in ("UpLeg", "Leg", "Foot")]
        assert distance[:, legs].mean() < 0.015, name
        # The map without the keys retargets the same file badly (and rig check says so).
        wrong = body_local(retarget(converted, undeclared, common, RETARGET)[0], params)
        assert np.linalg.norm(wrong - reference, axis=-1).mean() > 0.10, name


def test_rig_keys_are_checked(common):
    for key, value in (("up_axis", "x"), ("bind_pose", "tpose")):
        with pytest.raises(RetargetError, match=f"rig 'r': {key} must be one of"):
            rig_from_config("r", mb_cfg(**{key: value}), common)
    rig = rig_from_config("r", mb_cfg(up_axis="Z", bind_pose="none"), common)
    assert (rig.up_axis, rig.bind_pose) == ("z", "none")
    assert (load_rig("cmu_motionbuilder", common).up_axis, load_rig("bandai", common).bind_pose) == ("y", "rest")


@pytest.mark.mocap
def test_rig_draft_declares_an_odd_bind_and_rig_check_passes_it(mocap_root, tmp_path, capsys):
    """``walkvae rig draft`` on the converted files writes ``bind_pose: none`` (and ``up_axis: auto``
    from a Z-up file); the draft, unedited, checks clean on a folder with both kinds of file. The
    converted files' T-pose frame 0 is found and dropped as the original's is."""
    from walkvae.cli import main
    from walkvae.data.ingest import detect_tpose, tpose_settings

    tpose = tpose_settings(compose()["ingest"])
    files = []
    for name, turn in (("02_01", False), ("07_01", True)):
        motion = read_bvh(mocap_root / "cmu" / f"{name}.bvh", CMU_UNIT_M).frames(0, 361)  # T-pose kept
        odd = odd_bind(motion, HIPS)
        files.append(tmp_path / f"{name}.bvh")
        write_bvh(z_up(odd) if turn else odd, files[-1], 0.01)
        assert detect_tpose(motion, tpose) and detect_tpose(read_bvh(files[-1], 0.01), tpose)
    drafts = {}
    for path in files:
        out = tmp_path / f"draft_{path.stem}.yaml"
        assert main(["rig", "draft", str(path), "--out", str(out)]) == 0
        drafts[path.stem] = yaml.safe_load(out.read_text())
    assert drafts["02_01"]["bind_pose"] == "none" and "up_axis" not in drafts["02_01"]
    assert drafts["07_01"]["bind_pose"] == "none" and drafts["07_01"]["up_axis"] == "auto"
    assert drafts["07_01"]["rest_directions"] == {}
    capsys.readouterr()
    rc = main(["rig", "check", str(tmp_path / "draft_07_01.yaml"), *map(str, files), "--unit-scale", "0.01"])
    out = capsys.readouterr().out
    assert rc == 0 and out.rstrip().endswith("no warnings"), out
    # A Motionbuilder file's draft declares neither.
    assert main(["rig", "draft", str(mocap_root / "cmu" / "02_01.bvh"), "--out", str(tmp_path / "mb.yaml")]) == 0
    mb = yaml.safe_load((tmp_path / "mb.yaml").read_text())
    assert "bind_pose" not in mb and "up_axis" not in mb


@pytest.mark.mocap
def test_z_up_file_of_a_t_pose_rig_needs_only_up_axis(mocap_root, params, common):
    """The up axis alone: the Motionbuilder clip turned to Z-up (its bind a Z-up T-pose) retargets with
    ``up_axis: z`` or ``auto`` exactly as the Y-up clip does; read as Y-up it lies on its back."""
    motion = resample(cmu_file_clip(mocap_root, "02_02", 240), FPS)
    reference = body_local(retarget(motion, load_rig("cmu_motionbuilder", common), common, RETARGET)[0], params)
    for up in ("z", "auto"):
        rig = rig_from_config("mb_z", mb_cfg(up_axis=up), common)
        result = body_local(retarget(z_up(motion), rig, common, RETARGET)[0], params)
        assert np.abs(result - reference).max() < 1e-6, up
    wrong = body_local(retarget(z_up(motion), load_rig("cmu_motionbuilder", common), common, RETARGET)[0], params)
    assert np.linalg.norm(wrong - reference, axis=-1).mean() > 0.1
