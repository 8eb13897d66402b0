"""How many leading frames of a clip are its T-pose and the blend out of it.

cgspeed's BVH conversions start with a T-pose frame. On the Motionbuilder rig the motion starts at
frame 1; on the Daz-style rig the pose blends from the T-pose into the motion over a few more frames
(at 120 fps: four frames in which the arms come down), which are no motion either. During the blend
the body moves steadily away from the T-pose; once the motion has started its distance from the
T-pose levels off. So the motion starts at the first frame ``k >= 1`` after which the mean distance
of the joints from their T-pose places (relative to the root, metres) grows by less than ``growth``
(a fraction) per frame.

Some files start with frames that are not even the T-pose: the bind pose at the origin (CMU 07_12 and
09_10, on both rigs, before their motion), held for up to five frames at 120 fps and left with a jump
of the root by one to two metres in one frame. No body moves that fast, so every frame up to the last
such jump near the start is dropped too (:func:`lead_in_end`).

Pure functions (forward kinematics only): rig-agnostic, any joints, any rotation orders.
"""

from __future__ import annotations

import numpy as np

from walkvae.motion.fk import fk
from walkvae.motion.skeleton import Motion


def leading_positions(motion: Motion, frames: int) -> np.ndarray:
    """Global joint positions ``[frames, J, 3]`` of the first ``frames`` frames (at most all of them)."""
    frames = min(frames, motion.num_frames)
    return fk(motion.rotations[:frames], motion.positions[:frames], motion.skeleton.parents)[1]


def blend_window(motion: Motion, max_frames: int) -> int:
    """How many leading frames :func:`blend_end` looks at."""
    return max(1, min(int(max_frames), motion.num_frames - 1)) + 1


def distance_from_first_pose(motion: Motion, frames: int, positions: np.ndarray | None = None) -> np.ndarray:
    """Mean distance ``[frames]`` (metres) of the joints from where they are in frame 0, each joint
    taken relative to the root (so travel does not count). ``positions``: the first frames'
    :func:`leading_positions`, when already computed (at least ``frames`` of them)."""
    frames = min(frames, motion.num_frames)
    pos = leading_positions(motion, frames) if positions is None else positions[:frames]
    relative = pos - pos[:, :1]
    return np.linalg.norm(relative - relative[:1], axis=-1).mean(axis=-1)


def blend_end(motion: Motion, growth: float, max_frames: int, positions: np.ndarray | None = None) -> int:
    """The first motion frame after a T-pose at frame 0 (the number of frames to drop): the first frame
    ``k >= 1`` whose next frame is less than ``1 + growth`` times as far from the T-pose, at most
    ``max_frames`` (and never the whole clip). 1 for a T-pose followed directly by the motion.
    ``positions``: the :func:`leading_positions` of the first :func:`blend_window` frames, if computed."""
    last = blend_window(motion, max_frames) - 1
    distance = distance_from_first_pose(motion, last + 1, positions)
    for k in range(1, last):
        if distance[k + 1] <= (1.0 + growth) * distance[k]:
            return k
    return last


def lead_in_end(motion: Motion, max_root_speed_mps: float, max_frames: int) -> int:
    """How many leading frames end in a jump of the root: ``k + 1`` for the last frame ``k < max_frames``
    from which the root moves faster than ``max_root_speed_mps`` to frame ``k + 1``, 0 where it never
    does (and never the whole clip). Root translations only: no forward kinematics."""
    last = min(int(max_frames), motion.num_frames - 2)
    if last < 0:
        return 0
    root = motion.positions[: last + 2, 0]
    step = np.linalg.norm(np.diff(root, axis=0), axis=-1)
    jumps = np.flatnonzero(step > max_root_speed_mps / motion.fps)
    return int(jumps[-1]) + 1 if len(jumps) else 0
