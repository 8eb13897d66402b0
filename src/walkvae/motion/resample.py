"""Resampling a motion to a new frame rate: slerp of joint rotations, lerp of translations."""

from __future__ import annotations

import numpy as np

from walkvae.motion import quat
from walkvae.motion.skeleton import Motion


def sample_times(num_frames: int, fps: float, target_fps: float) -> np.ndarray:
    """Fractional source frame indices of the target frames spanning the clip (``[G]``)."""
    duration = (num_frames - 1) / fps
    count = int(np.floor(duration * target_fps + 1e-9)) + 1
    return np.arange(count) * (fps / target_fps)


def resample(motion: Motion, target_fps: float) -> Motion:
    """``motion`` at ``target_fps``; any ratio (integer, inverse or not) works.

    Target frame ``k`` lies at source time ``k * fps / target_fps``; frames that fall on a source
    frame copy it exactly.
    """
    t = sample_times(motion.num_frames, motion.fps, target_fps)
    i0 = np.minimum(np.floor(t + 1e-9).astype(int), motion.num_frames - 1)
    i1 = np.minimum(i0 + 1, motion.num_frames - 1)
    alpha = np.clip(t - i0, 0.0, 1.0)
    alpha = np.where(alpha < 1e-9, 0.0, alpha)
    rotations = quat.slerp(motion.rotations[i0], motion.rotations[i1], alpha[:, None])
    exact = alpha == 0.0
    rotations[exact] = motion.rotations[i0[exact]]
    a = alpha[:, None, None]
    positions = (1.0 - a) * motion.positions[i0] + a * motion.positions[i1]
    return motion.with_values(rotations=rotations, positions=positions, fps=float(target_fps))
