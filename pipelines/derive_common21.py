"""Derive the numbers written in conf/skeleton/common21.yaml and conf/rig/bandai.yaml (run once, by hand).

    .venv/bin/python pipelines/derive_common21.py [--mocap ../shared/mocap]

Prints, as yaml to paste:
- the common skeleton's rest offsets: per CMU subject (one file each), every common bone's vector in
  the cgspeed bind pose (a T-pose facing +Z), then the mean length over subjects along the mean unit
  direction, left/right averaged as mirror images (x negated);
- the common skeleton's flat-foot heights of the ToeBase and foot joints: per CMU walk clip the 5th
  percentile of their heights, scaled to the common leg length, median over clips;
- Bandai's rest directions (conf/rig/bandai.yaml, rest_directions): the ankle->ball bone, and the
  layout of the hips' and chest's children.
Not a DVC stage: the yaml files are the source of truth, this script documents where they came from.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from walkvae.errors import run_stage
from walkvae.motion import quat
from walkvae.motion.bvh import read_bvh
from walkvae.motion.conventions import CM_M, CMU_UNIT_M
from walkvae.motion.fk import fk, motion_fk
from walkvae.motion.retarget import CommonSkeleton, bind_map, load_rig, procrustes, source_points
from walkvae.motion.skeleton import Skeleton

NAMES = (
    "Hips LeftUpLeg LeftLeg LeftFoot LeftToeBase RightUpLeg RightLeg RightFoot RightToeBase Spine Spine1 "
    "Neck1 Head LeftArm LeftForeArm LeftHand LeftHandIndex1 RightArm RightForeArm RightHand RightHandIndex1"
).split()
PARENTS = [
    None,
    "Hips",
    "LeftUpLeg",
    "LeftLeg",
    "LeftFoot",
    "Hips",
    "RightUpLeg",
    "RightLeg",
    "RightFoot",
    "Hips",
    "Spine",
    "Spine1",
    "Neck1",
    "Spine1",
    "LeftArm",
    "LeftForeArm",
    "LeftHand",
    "Spine1",
    "RightArm",
    "RightForeArm",
    "RightHand",
]
WALKS = {"walk", "walk_turn"}


def placeholder() -> CommonSkeleton:
    parents = np.array([-1 if p is None else NAMES.index(p) for p in PARENTS])
    return CommonSkeleton(Skeleton(tuple(NAMES), parents, np.ones((21, 3)), (("Xrotation",),) * 21), 0.0, 0.0)


def bind_points(motion, rig, common) -> np.ndarray:
    sk = motion.skeleton
    zero = quat.identity((1, sk.num_joints))
    _, pos = fk(zero, sk.offsets[None], sk.parents)
    return source_points(zero, pos, bind_map(rig, sk, common))[0]


def mirror_pairs() -> list[tuple[int, int]]:
    return [(NAMES.index(n), NAMES.index(n.replace("Left", "Right"))) for n in NAMES if n.startswith("Left")]


def common_offsets(files: list[Path], rig, common) -> np.ndarray:
    parents = common.skeleton.parents
    vecs = []
    for f in files:
        m = read_bvh(f, CMU_UNIT_M)
        p = bind_points(m.frames(0, 1), rig, common)
        vecs.append(np.array([p[j] - p[parents[j]] if j else np.zeros(3) for j in range(21)]))
    vecs = np.array(vecs)  # [S, 21, 3]
    length = np.linalg.norm(vecs, axis=-1).mean(0)
    direction = (vecs / np.maximum(np.linalg.norm(vecs, axis=-1, keepdims=True), 1e-12)).mean(0)
    flip = np.array([-1.0, 1.0, 1.0])
    for left, right in mirror_pairs():
        length[left] = length[right] = 0.5 * (length[left] + length[right])
        d = 0.5 * (direction[left] + direction[right] * flip)
        direction[left], direction[right] = d, d * flip
    direction[[0, 9, 10, 11, 12], 0] = 0.0  # the midline stays on the midline
    direction /= np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-12)
    return direction * length[:, None]


def heading_frame(points: np.ndarray) -> np.ndarray:
    """Yaw quaternions ``[F, 4]`` of the body's facing (hips + shoulders across x up)."""
    i = NAMES.index
    across = points[:, i("LeftUpLeg")] - points[:, i("RightUpLeg")] + points[:, i("LeftArm")] - points[:, i("RightArm")]
    fwd = np.cross(across, np.array([0.0, 1.0, 0.0]))
    return quat.from_yaw(np.arctan2(fwd[:, 0], fwd[:, 2]))


def stance_foot_direction(files, unit, rig, common, side="Left") -> np.ndarray:
    """Median unit ankle->ball direction in the heading frame while that foot is flat and still."""
    i = NAMES.index
    dirs = []
    for f in files:
        m = read_bvh(f, unit)
        g_rot, g_pos = motion_fk(m)
        p = source_points(g_rot, g_pos, bind_map(rig, m.skeleton, common))
        a, t = p[:, i(f"{side}Foot")], p[:, i(f"{side}ToeBase")]
        fps = m.fps

        def speed(x, fps=fps):
            return np.linalg.norm(np.gradient(x, axis=0), axis=-1) * fps

        low = (a[:, 1] < np.percentile(a[:, 1], 5) + 0.01) & (t[:, 1] < np.percentile(t[:, 1], 5) + 0.01)
        still = (speed(a) < 0.15) & (speed(t) < 0.15)
        local = quat.rotate(quat.conjugate(heading_frame(p)), t - a)[low & still]
        dirs.append(local / np.linalg.norm(local, axis=-1, keepdims=True))
    d = np.median(np.concatenate(dirs), axis=0)
    return d / np.linalg.norm(d)


def rest_layout(files, unit, rig, common, joint: str) -> dict[str, np.ndarray]:
    """The rig's mean layout of ``joint``'s children: per frame their unit directions in the frame that
    best aligns them (Procrustes) to the common rest directions, median over frames, mirrored L/R."""
    sk = common.skeleton
    j = sk.index(joint)
    kids = sk.children(j)
    target = sk.offsets[kids] / np.linalg.norm(sk.offsets[kids], axis=-1, keepdims=True)
    local = []
    for f in files:
        m = read_bvh(f, unit)
        g_rot, g_pos = motion_fk(m)
        p = source_points(g_rot, g_pos, bind_map(rig, m.skeleton, common))
        cur = p[:, kids] - p[:, j : j + 1]
        cur /= np.linalg.norm(cur, axis=-1, keepdims=True)
        q = procrustes(np.broadcast_to(target, cur.shape), cur)
        local.append(quat.rotate(quat.conjugate(q)[:, None], cur))
    d = np.median(np.concatenate(local), axis=0)
    names = [sk.names[c] for c in kids]
    flip = np.array([-1.0, 1.0, 1.0])
    for a, name in enumerate(names):
        if name.startswith("Left"):
            b = names.index(name.replace("Left", "Right"))
            d[a] = d[b] = 0.5 * (d[a] + d[b] * flip)
            d[b] = d[b] * flip
        elif not name.startswith("Right"):
            d[a, 0] = 0.0
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return dict(zip(names, d, strict=True))


def pitch_yaw(d):
    return np.arcsin(d[1]), np.arctan2(d[0], d[2])


def from_pitch_yaw(pitch, yaw):
    return np.array([np.cos(pitch) * np.sin(yaw), np.sin(pitch), np.cos(pitch) * np.cos(yaw)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mocap", type=Path, default=Path("../shared/mocap"))
    args = parser.parse_args()
    common = placeholder()
    rig = load_rig("cmu_motionbuilder", common)
    with open(args.mocap / "cmu" / "INDEX.tsv") as fh:
        rows = list(csv.DictReader(fh, delimiter="\t"))
    first_per_subject = {}
    walks = []
    for r in rows:
        first_per_subject.setdefault(r["subject"], args.mocap / "cmu" / r["file"])
        if r["category"] in WALKS:
            walks.append((r["subject"], args.mocap / "cmu" / r["file"]))
    offsets = common_offsets(sorted(first_per_subject.values()), rig, common)
    common = CommonSkeleton(
        common.skeleton.__class__(common.skeleton.names, common.skeleton.parents, offsets, common.skeleton.channels),
        0,
        0,
    )
    leg = common.leg_length
    print(f"# {len(first_per_subject)} CMU subjects")
    print("joints:")
    for n, p, o in zip(NAMES, PARENTS, offsets, strict=True):
        print(f"  - {{name: {n}, parent: {p if p else 'null'}, offset: [{o[0]:.4f}, {o[1]:.4f}, {o[2]:.4f}]}}")
    # Flat-foot heights, one or two walks per subject.
    per_subject: dict[str, int] = {}
    toe_h, ankle_h, cmu_walks = [], [], []
    i = NAMES.index
    for subject, f in walks:
        if per_subject.get(subject, 0) >= 2:
            continue
        per_subject[subject] = per_subject.get(subject, 0) + 1
        cmu_walks.append(f)
        m = read_bvh(f, CMU_UNIT_M)
        g_rot, g_pos = motion_fk(m.frames(1))
        p = source_points(g_rot, g_pos, bind_map(rig, m.skeleton, common))
        src_leg = np.median(
            np.linalg.norm(p[:, i("LeftLeg")] - p[:, i("LeftUpLeg")], axis=-1)
            + np.linalg.norm(p[:, i("LeftFoot")] - p[:, i("LeftLeg")], axis=-1)
        )
        toe_h.append(np.percentile(p[:, [i("LeftToeBase"), i("RightToeBase")], 1], 5) * leg / src_leg)
        ankle_h.append(np.percentile(p[:, [i("LeftFoot"), i("RightFoot")], 1], 5) * leg / src_leg)
    print(f"ground:  # {len(toe_h)} CMU walks")
    print(f"  toe_height_m: {np.median(toe_h):.4f}")
    print(f"  ankle_height_m: {np.median(ankle_h):.4f}")
    cmu_stance = stance_foot_direction(cmu_walks, CMU_UNIT_M, rig, common)
    cmu_rest = offsets[i("LeftToeBase")] / np.linalg.norm(offsets[i("LeftToeBase")])
    bandai = sorted((args.mocap / "bandai").glob("dataset-*_walk_*.bvh"))[:12]
    brig = load_rig("bandai", common)
    b_stance = stance_foot_direction(bandai, CM_M, brig, common)
    (ps, ys), (pr, yr), (pb, yb) = pitch_yaw(cmu_stance), pitch_yaw(cmu_rest), pitch_yaw(b_stance)
    print(
        f"# CMU stance pitch {np.degrees(ps):.1f} yaw {np.degrees(ys):.1f}; CMU rest pitch {np.degrees(pr):.1f} "
        f"yaw {np.degrees(yr):.1f}; Bandai stance pitch {np.degrees(pb):.1f} yaw {np.degrees(yb):.1f}"
    )
    left = from_pitch_yaw(pb + pr - ps, yb + yr - ys)
    print("rest_directions:")
    print(f"  LeftToeBase: [{left[0]:.4f}, {left[1]:.4f}, {left[2]:.4f}]")
    print(f"  RightToeBase: [{-left[0]:.4f}, {left[1]:.4f}, {left[2]:.4f}]")
    for joint in ("Hips", "Spine1"):
        for name, d in rest_layout(bandai, CM_M, brig, common, joint).items():
            print(f"  {name}: [{d[0]:.4f}, {d[1]:.4f}, {d[2]:.4f}]")


if __name__ == "__main__":
    run_stage(main)
