"""`walkvae rig draft`: joint maps drafted from joint names reproduce the committed rig maps on the real
files of each rig, and map synthetic Mixamo, 3ds Max biped and Unreal skeletons."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from walkvae.cli import main
from walkvae.config import CONF_DIR, compose
from walkvae.motion.bvh import read_bvh
from walkvae.motion.retarget import common_skeleton, rig_from_config
from walkvae.motion.rig_draft import draft_map, split_side
from walkvae.motion.skeleton import Skeleton

REAL = {"cmu_motionbuilder": "cmu/02_01.bvh", "cmu_daz": "cmu_daz/02_01.bvh",
        "bandai": "bandai/dataset-1_walk_normal_001.bvh"}  # fmt: skip


@pytest.fixture(scope="module")
def common():
    return common_skeleton(compose()["skeleton"])


def primary(entry):
    """A committed map entry without its alternatives (the first one is the rig's own joint)."""
    return entry[0] if isinstance(entry, list) else entry


@pytest.mark.mocap
@pytest.mark.parametrize("rig", sorted(REAL))
def test_draft_from_a_real_file_reproduces_the_committed_map(rig, common, mocap_root):
    path = mocap_root / REAL[rig]
    committed = yaml.safe_load((CONF_DIR / "rig" / f"{rig}.yaml").read_text())["joints"]
    draft = draft_map(read_bvh(path).skeleton, common.skeleton.names)
    assert draft.missing == {}
    assert draft.joints == {joint: primary(entry) for joint, entry in committed.items()}


@pytest.mark.mocap
@pytest.mark.parametrize("rig", sorted(REAL))
def test_draft_rest_directions_from_the_bind_pose(rig, common, mocap_root, tmp_path):
    """The Daz-style rig's bent elbows, wrists, knees and forward head come out as the committed map's
    rest_directions; the Motionbuilder rig needs none; Bandai's bind is no pose: a TODO."""
    out = tmp_path / f"{rig}.yaml"
    assert main(["rig", "draft", str(mocap_root / REAL[rig]), "--out", str(out)]) == 0
    text = out.read_text()
    drafted = yaml.safe_load(text)["rest_directions"]
    committed = yaml.safe_load((CONF_DIR / "rig" / f"{rig}.yaml").read_text())["rest_directions"]
    if rig == "bandai":
        assert drafted == {} and "# TODO rest_directions: the bind pose is no upright T-pose" in text
    else:
        assert set(drafted) == set(committed)
        for joint, direction in committed.items():
            assert np.allclose(drafted[joint], direction, atol=2e-4), joint


@pytest.mark.parametrize(
    ("name", "expected"),
    [("mixamorig:LeftUpLeg", ("Left", "upleg")), ("Bip01 R Thigh", ("Right", "thigh")), ("thigh_l", ("Left", "thigh")),
     ("lShldr", ("Left", "shldr")), ("RHipJoint", ("Right", "hipjoint")), ("UpperLeg_L", ("Left", "upperleg")),
     ("forearm.R", ("Right", "forearm")), ("CC_Base_L_Calf", ("Left", "calf")), ("LowerBack", (None, "lowerback")),
     ("lowerarm_r", ("Right", "lowerarm")), ("Root", (None, "root")), ("Bip01 Pelvis", (None, "pelvis"))],
)  # fmt: skip
def test_split_side_conventions(name, expected):
    assert split_side(name) == expected


def skeleton(joints: list[tuple[str, str | None]]) -> Skeleton:
    """A skeleton of ``(name, parent)`` pairs, each bone 10 cm along a direction that depends on its side
    (enough for the draft: it reads names, hierarchy and which bones have length)."""
    names = tuple(n for n, _ in joints)
    parents = np.array([-1 if p is None else names.index(p) for _, p in joints])
    offsets = np.array([[0.0, 0.0, 0.0]] + [[0.1 if "L" in n else -0.1, -0.1, 0.0] for n, _ in joints[1:]])
    return Skeleton(names, parents, offsets, tuple(("Zrotation", "Xrotation", "Yrotation") for _ in names))


def limbs(fmt, spine_parent, chest, legs_parent):
    """Two legs and two arms named by ``fmt(side, part)``."""
    out = []
    for side in ("L", "R"):
        up, knee, foot, toe = (fmt(side, p) for p in ("thigh", "calf", "foot", "toe"))
        out += [(up, legs_parent), (knee, up), (foot, knee), (toe, foot)]
        clav, arm, fore, hand, index = (fmt(side, p) for p in ("clavicle", "upperarm", "forearm", "hand", "index"))
        out += [(clav, chest), (arm, clav), (fore, arm), (hand, fore), (index, hand), (index + "_2", index)]
    return out


MIXAMO_PARTS = {"thigh": "UpLeg", "calf": "Leg", "foot": "Foot", "toe": "ToeBase", "clavicle": "Shoulder",
                "upperarm": "Arm", "forearm": "ForeArm", "hand": "Hand", "index": "HandIndex1"}  # fmt: skip
BIPED_PARTS = {"thigh": "Thigh", "calf": "Calf", "foot": "Foot", "toe": "Toe0", "clavicle": "Clavicle",
               "upperarm": "UpperArm", "forearm": "Forearm", "hand": "Hand", "index": "Finger1"}  # fmt: skip
UE_PARTS = {"thigh": "thigh", "calf": "calf", "foot": "foot", "toe": "ball", "clavicle": "clavicle",
            "upperarm": "upperarm", "forearm": "lowerarm", "hand": "hand", "index": "index_01"}  # fmt: skip


def mixamo():
    def name(side, part):
        return f"mixamorig:{'Left' if side == 'L' else 'Right'}{MIXAMO_PARTS[part]}"

    m = "mixamorig:"
    trunk = [(m + "Hips", None), (m + "Spine", m + "Hips"), (m + "Spine1", m + "Spine"), (m + "Spine2", m + "Spine1"),
             (m + "Neck", m + "Spine2"), (m + "Head", m + "Neck"), (m + "HeadTop_End", m + "Head")]  # fmt: skip
    return skeleton(trunk + limbs(name, m + "Hips", m + "Spine2", m + "Hips")), {
        "Hips": m + "Hips", "Spine": m + "Spine", "Spine1": m + "Spine2", "Neck1": m + "Neck", "Head": m + "Head",
        "LeftUpLeg": m + "LeftUpLeg", "RightToeBase": m + "RightToeBase", "LeftArm": m + "LeftArm",
        "RightForeArm": m + "RightForeArm", "LeftHandIndex1": m + "LeftHandIndex1"}  # fmt: skip


def biped():
    def name(side, part):
        return f"Bip01 {side} {BIPED_PARTS[part]}"

    # 3ds Max biped: the thighs hang from the first spine joint, not the pelvis.
    trunk = [("Bip01", None), ("Bip01 Pelvis", "Bip01"), ("Bip01 Spine", "Bip01 Pelvis"),
             ("Bip01 Spine1", "Bip01 Spine"), ("Bip01 Spine2", "Bip01 Spine1"), ("Bip01 Neck", "Bip01 Spine2"),
             ("Bip01 Head", "Bip01 Neck"), ("Bip01 HeadNub", "Bip01 Head")]  # fmt: skip
    return skeleton(trunk + limbs(name, "Bip01 Pelvis", "Bip01 Neck", "Bip01 Spine")), {
        "Hips": "Bip01 Pelvis", "Spine": "Bip01 Spine", "Spine1": "Bip01 Spine2", "Neck1": "Bip01 Neck",
        "Head": "Bip01 Head",
        "LeftUpLeg": "Bip01 L Thigh", "LeftLeg": "Bip01 L Calf", "RightToeBase": "Bip01 R Toe0",
        "LeftArm": "Bip01 L UpperArm", "RightForeArm": "Bip01 R Forearm",
        "LeftHandIndex1": "Bip01 L Finger1"}  # fmt: skip


def unreal():
    def name(side, part):
        return f"{UE_PARTS[part]}_{side.lower()}"

    trunk = [("root", None), ("pelvis", "root"), ("spine_01", "pelvis"), ("spine_02", "spine_01"),
             ("spine_03", "spine_02"), ("neck_01", "spine_03"), ("head", "neck_01")]  # fmt: skip
    return skeleton(trunk + limbs(name, "pelvis", "spine_03", "pelvis")), {
        "Hips": "pelvis", "Spine": "spine_01", "Spine1": "spine_03", "Neck1": "neck_01", "Head": "head",
        "LeftUpLeg": "thigh_l", "LeftLeg": "calf_l", "RightToeBase": "ball_r", "LeftArm": "upperarm_l",
        "RightForeArm": "lowerarm_r", "LeftHandIndex1": "index_01_l", "RightHand": "hand_r"}  # fmt: skip


@pytest.mark.parametrize("build", [mixamo, biped, unreal], ids=["mixamo", "biped", "unreal"])
def test_draft_maps_synthetic_naming_conventions(build, common):
    sk, expected = build()
    draft = draft_map(sk, common.skeleton.names)
    for joint, source in expected.items():
        assert draft.joints.get(joint) == source, joint
    assert draft.missing == {}
    assert len(draft.joints) == 21


@pytest.mark.mocap
def test_cli_writes_a_loadable_map_and_refuses_to_overwrite(tmp_path, common, capsys, mocap_root):
    out = tmp_path / "rig" / "daz_try.yaml"
    bvh = mocap_root / REAL["cmu_daz"]
    assert main(["rig", "draft", str(bvh), "--name", "daz_try", "--out", str(out)]) == 0
    text = out.read_text()
    rig = rig_from_config("daz_try", yaml.safe_load(text), common)
    assert rig.joints["LeftToeBase"][0].end_site and rig.joints["LeftToeBase"][0].joint == "lFoot"
    assert "unit_scale: 0.01" in text
    out.write_text("mine\n")
    assert main(["rig", "draft", str(bvh), "--out", str(out)]) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert out.read_text() == "mine\n"
    assert main(["rig", "draft", str(bvh), "--out", str(out), "--force"]) == 0
    assert out.read_text() == text
    assert [p.name for p in out.parent.iterdir()] == ["daz_try.yaml"]  # no temporary file left


def test_cli_lists_unmatched_joints_as_todo(tmp_path):
    sk, _ = biped()
    keep = [j for j, n in enumerate(sk.names) if "Head" not in n]  # a biped without its head
    # BVH names are single tokens: the biped's exporters write Bip01_L_Thigh.
    names = tuple(sk.names[j].replace(" ", "_") for j in keep)
    parents = np.array([-1] + [keep.index(sk.parents[j]) for j in keep[1:]])
    channels = (("Xposition", "Yposition", "Zposition"),) + tuple(sk.channels[j] for j in keep[1:])
    channels = (channels[0] + sk.channels[0],) + channels[1:]
    sk = Skeleton(names, parents, sk.offsets[keep], channels)
    from walkvae.motion.bvh import write_bvh
    from walkvae.motion.skeleton import Motion

    bvh = tmp_path / "biped.bvh"
    rot = np.tile(np.array([1.0, 0, 0, 0]), (2, sk.num_joints, 1))
    write_bvh(Motion(sk, rot, np.broadcast_to(sk.offsets, (2, sk.num_joints, 3)).copy(), 30.0, "b"), bvh)
    out = tmp_path / "biped.yaml"
    assert main(["rig", "draft", str(bvh), "--out", str(out)]) == 0
    text = out.read_text()
    assert "# TODO Head: no joint with a matching name" in text and "# TODO Neck1:" in text
    assert "Spine1: Bip01_Spine2" in text and "LeftUpLeg: Bip01_L_Thigh" in text
