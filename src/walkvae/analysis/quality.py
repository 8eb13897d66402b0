"""Physical plausibility of motion clips: foot skating, bone-length deviation, acceleration, jerk.

All functions take global joint positions ``[N, F, J, 3]`` (metres, Y up, N clips of F frames) at
``fps`` frames per second, and report in the units of the report (cm, cm/s, m/s², m/s³).
"""

from __future__ import annotations

import numpy as np

from walkvae.motion.conventions import GROUND_AXES, UP_AXIS


def _check(positions: np.ndarray, min_frames: int = 2) -> np.ndarray:
    positions = np.asarray(positions, dtype=float)
    if positions.ndim == 3:
        positions = positions[None]
    if positions.ndim != 4 or positions.shape[-1] != 3:
        raise ValueError(f"positions must be [N, F, J, 3], got shape {positions.shape}")
    if positions.shape[1] < min_frames:
        raise ValueError(f"need at least {min_frames} frames, got {positions.shape[1]}")
    return positions


def foot_contacts(positions: np.ndarray, feet: list[int], heights_m: list[float]) -> np.ndarray:
    """Contact mask ``[N, F, len(feet)]``: foot joint ``feet[k]`` is below ``heights_m[k]`` (up axis)."""
    positions = _check(positions, 1)
    if len(feet) != len(heights_m):
        raise ValueError(f"{len(feet)} foot joints but {len(heights_m)} contact heights")
    return positions[:, :, feet, UP_AXIS] < np.asarray(heights_m, dtype=float)


def foot_skating(positions: np.ndarray, fps: float, feet: list[int], heights_m: list[float]) -> dict:
    """Mean horizontal speed (cm/s) of foot joints over the frame steps where the foot is in contact.

    A step f → f+1 counts as in contact when the joint is below its contact height at both ends.
    Returns ``{"skating_cm_s": float (NaN if no contact at all), "contact_fraction": float}``.
    """
    positions = _check(positions)
    contact = foot_contacts(positions, feet, heights_m)
    both = contact[:, 1:] & contact[:, :-1]
    horizontal = positions[:, :, feet][..., list(GROUND_AXES)]
    speed = np.linalg.norm(np.diff(horizontal, axis=1), axis=-1) * fps * 100.0
    n = int(both.sum())
    return {
        "skating_cm_s": float(speed[both].mean()) if n else float("nan"),
        "contact_fraction": float(contact.mean()),
    }


def bone_lengths(positions: np.ndarray, parents: list[int] | np.ndarray) -> np.ndarray:
    """Bone lengths ``[N, F, J-1]`` (metres) from each non-root joint to its parent."""
    positions = _check(positions, 1)
    parents = np.asarray(parents)
    child = np.flatnonzero(parents >= 0)
    return np.linalg.norm(positions[:, :, child] - positions[:, :, parents[child]], axis=-1)


def bone_length_deviation(positions: np.ndarray, parents: list[int] | np.ndarray) -> float:
    """Std over frames of each bone's length (cm), averaged over bones and clips."""
    return float(bone_lengths(positions, parents).std(axis=1).mean() * 100.0)


def mean_acceleration(positions: np.ndarray, fps: float) -> float:
    """Mean norm of joint acceleration (m/s²), second finite difference, over clips, frames and joints."""
    positions = _check(positions, 3)
    return float(np.linalg.norm(np.diff(positions, n=2, axis=1), axis=-1).mean() * fps**2)


def mean_jerk(positions: np.ndarray, fps: float) -> float:
    """Mean norm of joint jerk (m/s³), third finite difference, over clips, frames and joints."""
    positions = _check(positions, 4)
    return float(np.linalg.norm(np.diff(positions, n=3, axis=1), axis=-1).mean() * fps**3)


def quality_summary(
    positions: np.ndarray, fps: float, parents: list[int] | np.ndarray, feet: list[int], heights_m: list[float]
) -> dict:
    """All quality figures of ``positions [N, F, J, 3]`` in one dict."""
    skating = foot_skating(positions, fps, feet, heights_m)
    return {
        "foot_skating_cm_s": skating["skating_cm_s"],
        "contact_fraction": skating["contact_fraction"],
        "bone_length_std_cm": bone_length_deviation(positions, parents),
        "acceleration_m_s2": mean_acceleration(positions, fps),
        "jerk_m_s3": mean_jerk(positions, fps),
    }
