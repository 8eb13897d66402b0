"""A constructed walk with known step lengths, speed, cadence and turning, on the 21 common joints."""

from __future__ import annotations

import numpy as np

from walkvae.common_skeleton import common_skeleton
from walkvae.features.local_frame import rotate_y

# Body-local offsets (x left, y up, z forward) of the joints that do not step, metres.
_BODY = {
    "Hips": (0.0, 0.95, 0.0), "LeftUpLeg": (0.1, 0.9, 0.0), "RightUpLeg": (-0.1, 0.9, 0.0),
    "Spine": (0.0, 1.05, 0.0), "Spine1": (0.0, 1.2, 0.0), "Neck1": (0.0, 1.45, 0.0), "Head": (0.0, 1.6, 0.02),
    "LeftArm": (0.18, 1.4, 0.0), "LeftForeArm": (0.2, 1.12, 0.0), "LeftHand": (0.2, 0.88, 0.05),
    "LeftHandIndex1": (0.2, 0.8, 0.07), "RightArm": (-0.18, 1.4, 0.0), "RightForeArm": (-0.2, 1.12, 0.0),
    "RightHand": (-0.2, 0.88, 0.05), "RightHandIndex1": (-0.2, 0.8, 0.07),
}  # fmt: skip
ANKLE_H, TOE_H, TOE_FWD, LIFT = 0.08, 0.03, 0.14, 0.12


def path_point(s: np.ndarray, curvature: float) -> np.ndarray:
    """Point ``[..., 3]`` at arc length ``s`` of a path from the origin facing +Z, turning left by ``curvature``."""
    s = np.asarray(s, dtype=np.float64)
    if abs(curvature) < 1e-12:
        return np.stack([np.zeros_like(s), np.zeros_like(s), s], axis=-1)
    k = curvature
    return np.stack([(1 - np.cos(k * s)) / k, np.zeros_like(s), np.sin(k * s) / k], axis=-1)


def constructed_walk(
    step_left: float = 0.7,
    step_right: float = 0.5,
    half_width: float = 0.1,
    step_time: float = 0.5,
    curvature: float = 0.0,
    steps: int = 12,
    fps: float = 60.0,
    yaw0: float = 0.0,
) -> tuple[np.ndarray, dict]:
    """Global positions ``[F, 21, 3]`` of a walk and its truth (speed, cadence, yaw rate, onset frames).

    Steps alternate left, right, ... every ``step_time`` seconds; the foot landing on step ``k`` lands
    ``step_left`` / ``step_right`` further along the path than the other foot, ``half_width`` to its side.
    The body travels the path at constant speed; the whole walk is then turned by ``yaw0`` about +Y.
    """
    lengths = [step_left if k % 2 == 0 else step_right for k in range(steps)]
    s_land = np.concatenate([[0.0], np.cumsum(lengths)])  # arc position of placement k (k=0: the initial right foot)
    side = np.array([(-1.0 if k % 2 == 0 else 1.0) for k in range(steps + 1)])  # placement 0 is the right foot
    heading = curvature * s_land
    normal = np.stack([np.cos(heading), np.zeros_like(heading), -np.sin(heading)], axis=-1)  # left of heading
    place = path_point(s_land, curvature) + half_width * side[:, None] * normal
    t_land = np.arange(steps + 1) * step_time  # placement k reached at time k * step_time
    frames = int(round(steps * step_time * fps)) + 1
    t = np.arange(frames) / fps
    speed = (s_land[-1] - s_land[0]) / (t_land[-1] - t_land[0])
    s_root = s_land[0] + speed * t - 0.5 * lengths[0]
    yaw_root = curvature * s_root
    root = path_point(s_root, curvature)
    index = common_skeleton().index
    out = np.zeros((frames, common_skeleton().num_joints, 3))
    for name, offset in _BODY.items():
        out[:, index(name)] = root + rotate_y(np.array(offset), yaw_root)
    swing = 0.8 * step_time
    for foot, first in (("Left", 1), ("Right", 0)):
        ks = np.arange(first, steps + 1, 2)  # placements of this foot; before its first, it stands at -1 step
        prev = np.concatenate([[ks[0] - 2], ks[:-1]])
        ankle = np.zeros((frames, 3))
        foot_yaw = np.zeros(frames)
        for i, f in enumerate(t):
            j = np.searchsorted(t_land[ks], f, side="right")  # placements already reached
            if j >= len(ks):
                target = source = ks[-1]
                u = 1.0
            else:
                target = ks[j]
                source = prev[j]
                u = np.clip((f - (t_land[target] - swing)) / swing, 0.0, 1.0)
            if source < 0:  # the left foot starts one right step behind the right foot
                src_yaw = -curvature * step_right
                src_normal = np.array([np.cos(src_yaw), 0.0, -np.sin(src_yaw)])
                src = path_point(-step_right, curvature) + half_width * src_normal
            else:
                src, src_yaw = place[source], heading[source]
            w = 3 * u**2 - 2 * u**3
            ankle[i] = (1 - w) * src + w * place[target]
            ankle[i, 1] = ANKLE_H + LIFT * np.sin(np.pi * u) ** 2
            foot_yaw[i] = (1 - w) * src_yaw + w * heading[target]
        toe = ankle + TOE_FWD * np.stack([np.sin(foot_yaw), np.zeros(frames), np.cos(foot_yaw)], axis=-1)
        toe[:, 1] = ankle[:, 1] - (ANKLE_H - TOE_H)
        hip = out[:, index(f"{foot}UpLeg")]
        out[:, index(f"{foot}Foot")] = ankle
        out[:, index(f"{foot}ToeBase")] = toe
        out[:, index(f"{foot}Leg")] = 0.5 * (hip + ankle) + rotate_y(np.array([0, 0, 0.05]), yaw_root)
    out = rotate_y(out, yaw0)
    truth = {
        "speed": speed,
        "cadence": 1.0 / step_time,
        "yaw_rate": curvature * speed,
        "yaw_start": yaw0 + yaw_root[0],
        "onsets_left": np.round(t_land[1::2] * fps).astype(int),
        "onsets_right": np.round(t_land[2::2] * fps).astype(int),
        "step_left": float(np.hypot(step_left, 2 * half_width)),
        "step_right": float(np.hypot(step_right, 2 * half_width)),
        "fps": fps,
    }
    return out, truth
