"""Benchmark and check of the synthetic gait set: generation speed, foot skating, clearance, factor recovery.

    .venv/bin/python bench/synthetic.py [--clips N] [--figure bench/out/synthetic.png]

Generates the configured set (conf/synthetic/default.yaml) into a temporary folder, times it, reads every
clip back from its BVH file and measures, by FK: toe and flat-foot ankle speed in stance (skating, cm/s),
toe clearance in mid swing, the step lengths at contact onsets and the turning rate against the true
factors, and the same with walkvae.features' own proxy extraction (at 60 fps). Prints one figure per line.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from walkvae.config import CONF_DIR, compose
from walkvae.motion.bvh import format_bvh, read_bvh
from walkvae.motion.conventions import CMU_UNIT_M
from walkvae.motion.fk import end_site_positions, motion_fk
from walkvae.synthetic.dataset import SyntheticConfig, clip_spec, generate_clip, generate_dataset
from walkvae.synthetic.gait import LEFT, RIGHT
from walkvae.synthetic.plot import stick_figure


def planar_speed(track: np.ndarray, fps: float) -> np.ndarray:
    return np.linalg.norm(np.diff(track[:, [0, 2]], axis=0), axis=-1) * fps


def say(label: str, text: str) -> None:
    print(f"{label:<28}{text}")


def feature_proxies(motion, params):
    """Step lengths per foot and the facing slope (deg/s) by walkvae.features at 60 fps."""
    from walkvae.common_skeleton import common_skeleton
    from walkvae.features.factors import ContactParams, clip_gait
    from walkvae.features.local_frame import JointRoles, features, reorder_joints
    from walkvae.motion.resample import resample

    roles = JointRoles.from_names(common_skeleton().names, params["joints"])
    m60 = resample(motion, 60.0)
    pos = reorder_joints(motion_fk(m60)[1], m60.skeleton.names)
    feats, frame = features(pos, 60.0, roles, params["facing_sigma_s"], params["ground_percentile"])
    gait = clip_gait(pos, feats, frame, roles, ContactParams.from_config(params["contacts"]), 60.0)
    t = np.arange(len(gait.yaw))[30:-30] / 60.0
    return gait.steps_left, gait.steps_right, np.degrees(np.polyfit(t, gait.yaw[30:-30], 1)[0])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", type=int, default=None, help="clips to generate (default: the config's)")
    parser.add_argument("--figure", default="bench/out/synthetic.png", help="stick-figure PNG of the first clip")
    args = parser.parse_args()
    raw = yaml.safe_load((CONF_DIR / "synthetic" / "default.yaml").read_text())
    if args.clips:
        raw["clips"] = args.clips
    cfg = SyntheticConfig.from_config(raw)

    start = time.perf_counter()
    specs = [clip_spec(cfg, i) for i in range(cfg.clips)]
    clips = [generate_clip(cfg, s) for s in specs]
    t_motion = time.perf_counter() - start
    start = time.perf_counter()
    for c in clips:
        format_bvh(c.motion, cfg.unit_scale)
    t_format = time.perf_counter() - start
    frames = sum(c.motion.num_frames for c in clips)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "synthetic"
        start = time.perf_counter()
        generate_dataset(cfg, out)
        t_total = time.perf_counter() - start
        say("clips", f"{cfg.clips} ({frames} frames at {cfg.fps:g} fps, {frames / cfg.fps / 60:.1f} min)")
        say(
            "generate_dataset", f"{t_total:.2f} s  ({cfg.clips / t_total:.0f} clips/s, {frames / t_total:.0f} frames/s)"
        )
        say("  motion only", f"{t_motion:.2f} s  ({1000 * t_motion / cfg.clips:.1f} ms/clip)")
        say("  BVH text only", f"{t_format:.2f} s  ({t_format / max(t_total, 1e-9):.0%} of the total)")
        with open(out / "INDEX.tsv") as fh:
            rows = list(csv.DictReader(fh, delimiter="\t"))
        params = compose([])["features"]
        toe_speed, flat_speed, clearance = [], [], []
        step_err, turn_err, feat_step_err, feat_turn_err, speed_err = [], [], [], [], []
        for row, clip in zip(rows, clips, strict=True):
            motion = read_bvh(out / row["file"], CMU_UNIT_M)
            global_rot, pos = motion_fk(motion)
            ends = end_site_positions(motion, global_rot, pos)
            names = motion.skeleton.names
            ground = min(pos[:, names.index(t), 1].min() for t in ("LeftToeBase", "RightToeBase"))
            ankles = {LEFT: pos[:, names.index("LeftFoot")], RIGHT: pos[:, names.index("RightFoot")]}
            for side, toe in ((LEFT, "LeftToeBase"), (RIGHT, "RightToeBase")):
                track = clip.feet[side]
                pair = lambda m: m[1:] & m[:-1]  # noqa: E731
                toe_speed.append(planar_speed(pos[:, names.index(toe)], cfg.fps)[pair(track.stance)])
                flat_speed.append(planar_speed(ankles[side], cfg.fps)[pair(track.flat)])
                mid = (track.swing > 0.2) & (track.swing < 0.8)
                clearance.append(ends[names.index(toe)][mid, 1].min() - ground)
                # Own measurement: ankle distance at the planned contact onsets inside the clip.
                onset = np.round(clip.steps.times[clip.steps.sides == side] * cfg.fps).astype(int)
                onset = onset[(onset > 0) & (onset < motion.num_frames)]
                dist = np.linalg.norm((ankles[side][onset] - ankles[-side][onset])[:, [0, 2]], axis=-1)
                step_err.append(np.abs(dist - clip.factors.step_length(side)))
            across = pos[:, names.index("LeftArm")] - pos[:, names.index("RightArm")]
            across += pos[:, names.index("LeftUpLeg")] - pos[:, names.index("RightUpLeg")]
            yaw = np.unwrap(np.arctan2(-across[:, 2], across[:, 0]))
            rate = np.degrees(yaw[-1] - yaw[0]) / motion.duration
            turn_err.append(abs(rate - clip.factors.turning_deg_s))
            speed_err.append(abs(planar_speed(pos[:, 0], cfg.fps).mean() - clip.speed) / clip.speed)
            sl, sr, slope = feature_proxies(motion, params)
            feat_step_err.append(np.abs(np.concatenate([sl - clip.factors.step_left, sr - clip.factors.step_right])))
            feat_turn_err.append(abs(slope - clip.factors.turning_deg_s))
        toe_speed, flat_speed = np.concatenate(toe_speed) * 100, np.concatenate(flat_speed) * 100
        step_err, feat_step_err = np.concatenate(step_err) * 100, np.concatenate(feat_step_err) * 100
        true_turn = np.array([abs(c.factors.turning_deg_s) for c in clips])
        rel = lambda e: np.array(e) / np.maximum(true_turn, 1.0)  # noqa: E731
        say("skating, toes in stance", f"mean {toe_speed.mean():.4f} max {toe_speed.max():.4f} cm/s")
        say("skating, ankle while flat", f"mean {flat_speed.mean():.4f} max {flat_speed.max():.4f} cm/s")
        print(
            f"toe-tip clearance mid swing min {100 * min(clearance):.1f} cm, median {100 * np.median(clearance):.1f} cm"
        )
        say("step length error (FK)", f"mean {step_err.mean():.3f} max {step_err.max():.3f} cm")
        say("turning error (FK)", f"max {max(turn_err):.4f} deg/s, max relative {rel(turn_err).max():.2%}")
        say("speed vs root speed", f"max relative {max(speed_err):.2%}")
        say("features proxy step error", f"mean {feat_step_err.mean():.3f} max {feat_step_err.max():.3f} cm")
        say(
            "features proxy turning", f"max {max(feat_turn_err):.3f} deg/s, max relative {rel(feat_turn_err).max():.2%}"
        )
        if args.figure:
            first = read_bvh(out / rows[0]["file"], CMU_UNIT_M)
            turning = next(r for r in rows if r["category"] == "walk_turn")
            stick_figure(first, args.figure, title=f"{rows[0]['file']} (straight)")
            second = Path(args.figure).with_name(Path(args.figure).stem + "_turn.png")
            stick_figure(read_bvh(out / turning["file"], CMU_UNIT_M), second, seconds=2.0,
                         title=f"{turning['file']} ({float(turning['true_turning_deg_s']):+.0f} deg/s)")  # fmt: skip
            say("figures", f"{args.figure}, {second}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
