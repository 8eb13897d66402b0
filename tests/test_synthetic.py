"""The synthetic gait set: determinism, BVH round trip, planted feet, clearance, and factor recovery."""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from walkvae.config import CONF_DIR, ParamsError, compose
from walkvae.motion.bvh import read_bvh
from walkvae.motion.conventions import CMU_UNIT_M
from walkvae.motion.fk import end_site_positions, motion_fk
from walkvae.synthetic.dataset import INDEX_COLUMNS, SyntheticConfig, clip_spec, generate_clip, generate_dataset
from walkvae.synthetic.gait import LEFT, RIGHT
from walkvae.synthetic.rig import template_skeleton

FPS = 120.0


def _config(**changes) -> SyntheticConfig:
    raw = yaml.safe_load((CONF_DIR / "synthetic" / "default.yaml").read_text())
    raw.update(clips=10, duration_s=[2.5, 3.0])
    raw.update(changes)
    return SyntheticConfig.from_config(raw)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> tuple[Path, list[dict]]:
    out = tmp_path_factory.mktemp("synthetic") / "synthetic"
    generate_dataset(_config(), out)
    with open(out / "INDEX.tsv") as fh:
        rows = list(csv.DictReader(fh, delimiter="\t"))
    return out, rows


def _read(out: Path, row: dict):
    motion = read_bvh(out / row["file"], CMU_UNIT_M)
    global_rot, pos = motion_fk(motion)
    return motion, pos, end_site_positions(motion, global_rot, pos)


def _planar_speed(track: np.ndarray, fps: float) -> np.ndarray:
    """Horizontal speed ``[F-1]`` (m/s) of a trajectory ``[F, 3]``."""
    return np.linalg.norm(np.diff(track[:, [0, 2]], axis=0), axis=-1) * fps


def _facing(pos: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """Unwrapped facing ``[F]`` from (shoulders + hips) left->right, as walkvae.features defines it."""
    i = names.index
    across = pos[:, i("LeftArm")] - pos[:, i("RightArm")] + pos[:, i("LeftUpLeg")] - pos[:, i("RightUpLeg")]
    return np.unwrap(np.arctan2(-across[:, 2], across[:, 0]))


def _contact_onsets(pos: np.ndarray, names: tuple[str, ...], toe: str, fps: float) -> np.ndarray:
    """Frames where a toe joint comes to rest near its lowest height (our own contact detector)."""
    track = pos[:, names.index(toe)]
    low = track[:, 1] < track[:, 1].min() + 0.01
    speed = _planar_speed(track, fps)
    still = np.concatenate([speed[:1], speed]) < 0.05  # a contact already under way at frame 0 is no onset
    contact = low & still
    return np.flatnonzero(contact[1:] & ~contact[:-1]) + 1


def test_deterministic_for_a_seed(tmp_path, dataset):
    out, _ = dataset
    again = tmp_path / "again"
    generate_dataset(_config(), again)
    for path in sorted(out.iterdir()):
        assert (again / path.name).read_bytes() == path.read_bytes(), path.name
    other = tmp_path / "other"
    generate_dataset(_config(seed=1, clips=2), other)
    assert (other / "INDEX.tsv").read_text() != (out / "INDEX.tsv").read_text()
    # A clip does not depend on how many clips are made.
    assert (other / "syn01_001.bvh").read_bytes() == generate_clip_bytes(_config(seed=1), 0)


def generate_clip_bytes(cfg: SyntheticConfig, index: int) -> bytes:
    from walkvae.motion.bvh import format_bvh

    return format_bvh(generate_clip(cfg, clip_spec(cfg, index)).motion, cfg.unit_scale).encode()


def test_index_and_bvh_read_back_on_the_cmu_layout(dataset):
    out, rows = dataset
    assert list(rows[0]) == list(INDEX_COLUMNS)
    assert {r["category"] for r in rows} <= {"walk", "walk_turn"}
    assert len({r["subject"] for r in rows}) == 8
    reference = template_skeleton()
    cfg = _config()
    for index, row in enumerate(rows[:4]):
        motion = read_bvh(out / row["file"], CMU_UNIT_M)
        sk = motion.skeleton
        assert sk.num_joints == 31 and sk.names == reference.names
        assert sk.channels[0] == ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")
        assert all(c == ("Zrotation", "Yrotation", "Xrotation") for c in sk.channels[1:])
        assert motion.fps == FPS and motion.num_frames == int(row["frames"])
        # The file holds the generated motion (to the BVH's 6 decimals).
        generated = generate_clip(cfg, clip_spec(cfg, index)).motion
        assert np.abs(motion_fk(motion)[1] - motion_fk(generated)[1]).max() < 1e-4


@pytest.mark.mocap
def test_rig_template_is_the_cmu_rig(mocap_root):
    cmu = read_bvh(mocap_root / "cmu" / "02_01.bvh", CMU_UNIT_M)
    ours = template_skeleton()
    assert ours.names == cmu.skeleton.names
    assert np.array_equal(ours.parents, cmu.skeleton.parents)
    assert ours.channels == cmu.skeleton.channels
    assert sorted(ours.end_sites) == sorted(cmu.skeleton.end_sites)
    assert np.abs(ours.offsets - cmu.skeleton.offsets).max() < 0.05  # a mean body, within 5 cm per bone


def test_feet_planted_in_stance_and_clear_in_swing(dataset):
    out, rows = dataset
    cfg = _config()
    worst_toe, worst_flat = 0.0, 0.0
    for index, row in enumerate(rows):
        motion, pos, ends = _read(out, row)
        clip = generate_clip(cfg, clip_spec(cfg, index))
        names = motion.skeleton.names
        ground = min(pos[:, names.index(t), 1].min() for t in ("LeftToeBase", "RightToeBase"))
        for side, ankle, toe in ((LEFT, "LeftFoot", "LeftToeBase"), (RIGHT, "RightFoot", "RightToeBase")):
            track = clip.feet[side]
            both = lambda mask: mask[1:] & mask[:-1]  # noqa: E731 (frame pairs inside the mask)
            toe_speed = _planar_speed(pos[:, names.index(toe)], FPS)
            ankle_speed = _planar_speed(pos[:, names.index(ankle)], FPS)
            worst_toe = max(worst_toe, toe_speed[both(track.stance)].max())
            worst_flat = max(worst_flat, ankle_speed[both(track.flat)].max())
            # Mid swing: toe joint and toe tip well above the ground.
            mid = (track.swing > 0.2) & (track.swing < 0.8)
            tip = ends[names.index(toe)]
            assert pos[mid, names.index(toe), 1].min() - ground > 0.02, row["file"]
            assert tip[mid, 1].min() - ground > 0.015, row["file"]
            # Nothing goes through the floor.
            assert tip[:, 1].min() > ground - 0.005 and pos[:, names.index(ankle), 1].min() > ground
    assert worst_toe * 100 < 0.5  # cm/s: toes planted throughout stance
    assert worst_flat * 100 < 0.5  # cm/s: the ankle too while the foot is flat


def test_pelvis_bobs_and_arms_swing_against_the_legs():
    cfg = _config()
    for index in range(4):
        clip = generate_clip(cfg, clip_spec(cfg, index))
        names = clip.motion.skeleton.names
        pos = motion_fk(clip.motion)[1]
        fwd = np.stack([np.sin(clip.heading), np.zeros_like(clip.heading), np.cos(clip.heading)], axis=-1)
        period = 1.0 / clip.factors.cadence
        contacts = clip.steps.times[(clip.steps.times > 0) & (clip.steps.times < clip.motion.duration - period)]
        sides = clip.steps.sides[(clip.steps.times > 0) & (clip.steps.times < clip.motion.duration - period)]
        at = np.round(contacts * FPS).astype(int)
        mid = np.round((contacts + 0.5 * period) * FPS).astype(int)
        assert np.all(pos[mid, 0, 1] > pos[at, 0, 1] + 0.005)  # higher in single support than at contacts
        for frame, side in zip(at, sides, strict=True):
            ahead = lambda joint: (pos[frame, names.index(joint)] - pos[frame, 0]) @ fwd[frame]  # noqa: B023, E731
            same, other = ("LeftHand", "RightHand") if side == LEFT else ("RightHand", "LeftHand")
            leading = "LeftFoot" if side == LEFT else "RightFoot"
            assert ahead(leading) > 0.1 and ahead(same) < ahead(other)  # the arm opposite the leading leg is ahead


def test_step_lengths_turning_and_speed_recovered(dataset):
    out, rows = dataset
    errors_step, errors_turn = [], []
    for row in rows:
        motion, pos, _ = _read(out, row)
        names = motion.skeleton.names
        ankle_l, ankle_r = pos[:, names.index("LeftFoot")], pos[:, names.index("RightFoot")]
        for toe, true, mine, other in (
            ("LeftToeBase", float(row["true_step_left"]), ankle_l, ankle_r),
            ("RightToeBase", float(row["true_step_right"]), ankle_r, ankle_l),
        ):
            on = _contact_onsets(pos, names, toe, FPS)
            assert len(on) >= 2, row["file"]
            measured = np.linalg.norm((mine[on] - other[on])[:, [0, 2]], axis=-1)
            errors_step.append(np.abs(measured - true).max())
        yaw = _facing(pos, names)
        rate = np.degrees(yaw[-1] - yaw[0]) / motion.duration
        true_turn = float(row["true_turning_deg_s"])
        errors_turn.append(abs(rate - true_turn) / max(abs(true_turn), 1.0))
        # Speed: the root's mean planar speed, and about mean step length x cadence.
        root_speed = _planar_speed(pos[:, 0], FPS).mean()
        true_speed = float(row["true_speed"])
        # (within a few % only: a clip holds a part stride, and with unequal steps its two chords differ)
        assert abs(root_speed - true_speed) / true_speed < 0.06, row["file"]
        mean_step = 0.5 * (float(row["true_step_left"]) + float(row["true_step_right"]))
        assert abs(true_speed - mean_step * float(row["true_cadence"])) / true_speed < 0.08, row["file"]
    assert max(errors_step) < 0.02  # metres
    assert max(errors_turn) < 0.05  # relative (absolute deg/s below 1 deg/s)


def test_feature_proxies_recover_the_true_factors(dataset):
    """walkvae.features' own proxy extraction (contacts, step lengths, turning) on the clips at 60 fps."""
    from walkvae.common_skeleton import common_skeleton
    from walkvae.features.factors import ContactParams, clip_gait
    from walkvae.features.local_frame import JointRoles, features, reorder_joints
    from walkvae.motion.resample import resample

    params = compose([])["features"]
    roles = JointRoles.from_names(common_skeleton().names, params["joints"])
    contacts = ContactParams.from_config(params["contacts"])
    out, rows = dataset
    for row in rows:
        motion = resample(read_bvh(out / row["file"], CMU_UNIT_M), 60.0)
        pos = reorder_joints(motion_fk(motion)[1], motion.skeleton.names)
        feats, frame = features(pos, 60.0, roles, params["facing_sigma_s"], params["ground_percentile"])
        gait = clip_gait(pos, feats, frame, roles, contacts, 60.0)
        for measured, key in ((gait.steps_left, "true_step_left"), (gait.steps_right, "true_step_right")):
            assert len(measured) >= 2, row["file"]
            assert np.abs(measured - float(row[key])).max() < 0.02, (row["file"], key, measured)
        # Turning: the facing's slope away from the clip ends (the facing is smoothed over time).
        margin = 30
        t = np.arange(len(gait.yaw))[margin:-margin] / 60.0
        slope = np.degrees(np.polyfit(t, gait.yaw[margin:-margin], 1)[0])
        true_turn = float(row["true_turning_deg_s"])
        assert abs(slope - true_turn) <= 0.05 * max(abs(true_turn), 1.0), (row["file"], slope, true_turn)


def test_config_composes_with_synthetic_data():
    cfg = compose(["data=synthetic"])
    source = cfg["data"]["sources"]["synthetic"]
    assert source["root"] == cfg["synthetic"]["out_dir"] and source["rig"] == "cmu_motionbuilder"
    assert source["unit_scale"] == CMU_UNIT_M and source["tpose"] is False
    assert source["index"].endswith("INDEX.tsv") and source["categories"] == ["walk", "walk_turn"]
    assert SyntheticConfig.from_config(cfg["synthetic"]).clips >= 200
    splits = cfg["features"]["splits"]["sources"]["synthetic"]
    listed = splits["train"] + splits["val"] + splits["test"]
    assert sorted(listed) == sorted(cfg["synthetic"]["subjects"]) and len(set(listed)) == len(listed)


def test_bad_config_is_named():
    raw = yaml.safe_load((CONF_DIR / "synthetic" / "default.yaml").read_text())
    with pytest.raises(ParamsError, match=r"^synthetic\.stride: unknown key \(known: out_dir"):
        SyntheticConfig.from_config({**raw, "stride": 3})
    with pytest.raises(ParamsError, match=r"^synthetic\.style_jitter: missing"):
        SyntheticConfig.from_config({k: v for k, v in raw.items() if k != "style_jitter"})
    with pytest.raises(ParamsError, match=r"^synthetic\.style\.bobb: unknown key"):
        SyntheticConfig.from_config({**raw, "style": {**raw["style"], "bobb": 0.02}})
    with pytest.raises(ValueError, match=r"synthetic.factors.step_length_m"):
        SyntheticConfig.from_config({**raw, "factors": {**raw["factors"], "step_length_m": [0.8, 0.4]}})
    with pytest.raises(ParamsError, match=r"^synthetic\.subjects\.syn01\.height: unknown key \(known: scale"):
        SyntheticConfig.from_config({**raw, "subjects": {"syn01": {"height": 1.0}}})


def test_too_long_steps_for_the_body_fail_clearly():
    cfg = _config()
    spec = clip_spec(cfg, 0)
    spec = replace(spec, factors=replace(spec.factors, step_left=1.6))
    with pytest.raises(ValueError, match="beyond the leg's reach"):
        generate_clip(cfg, spec)
