"""Analytic inverse kinematics, batched over frames, in global rotations.

Rotations are w-first unit quaternions (``conventions``); positions are metres.
"""

from __future__ import annotations

import numpy as np

from walkvae.motion import quat


def _unit(v: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), eps)


def two_bone(
    root: np.ndarray,
    mid: np.ndarray,
    end: np.ndarray,
    target: np.ndarray,
    root_rot: np.ndarray,
    mid_rot: np.ndarray,
    fallback_pole: np.ndarray,
    eps: float = 1e-4,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two-bone IK: move ``end`` onto ``target`` by rotating the root and middle joints.

    root, mid, end, target  global positions ``[F, 3]`` (e.g. hip, knee, ankle, ankle target)
    root_rot, mid_rot       global rotations ``[F, 4]`` of the root and middle joints
    fallback_pole           ``[F, 3]`` bend direction to use where the chain is straight

    The chain keeps its bend plane (the middle joint's side of the root→target line); targets out of
    reach are clamped to just under full extension. Returns the new global rotations of the root and
    middle joints and the reached end position ``[F, 3]``.
    """
    l1 = np.linalg.norm(mid - root, axis=-1)
    l2 = np.linalg.norm(end - mid, axis=-1)
    to_target = target - root
    dist = np.clip(np.linalg.norm(to_target, axis=-1), np.abs(l1 - l2) + eps, l1 + l2 - eps)
    u = _unit(to_target)
    pole = mid - root
    pole = pole - np.sum(pole * u, axis=-1, keepdims=True) * u
    fb = fallback_pole - np.sum(fallback_pole * u, axis=-1, keepdims=True) * u
    straight = np.linalg.norm(pole, axis=-1, keepdims=True) < 1e-6 * np.maximum(l1, 1e-9)[..., None]
    v = _unit(np.where(straight, fb, pole))
    cos_a = np.clip((l1**2 + dist**2 - l2**2) / (2 * l1 * dist), -1.0, 1.0)
    sin_a = np.sqrt(1.0 - cos_a**2)
    new_mid = root + l1[..., None] * (cos_a[..., None] * u + sin_a[..., None] * v)
    new_end = root + dist[..., None] * u
    new_root_rot = quat.mul(quat.between(mid - root, new_mid - root), root_rot)
    # The middle joint's bone direction after the root moved, then swung onto the new end.
    moved_bone = quat.rotate(quat.mul(new_root_rot, quat.conjugate(root_rot)), end - mid)
    new_mid_rot = quat.mul(
        quat.between(moved_bone, new_end - new_mid),
        quat.mul(quat.mul(new_root_rot, quat.conjugate(root_rot)), mid_rot),
    )
    return quat.normalize(new_root_rot), quat.normalize(new_mid_rot), new_end
