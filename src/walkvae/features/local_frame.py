"""Body-local 66-dof features per frame, and their inverse (integration back to global positions).

Channel layout of a feature frame ``[66]`` (:func:`num_channels` = 3 per joint + 3):

* ``3j .. 3j+2`` for joint ``j`` of the common skeleton (:func:`walkvae.common_skeleton.common_skeleton`,
  the order of ``conf/skeleton/common21.yaml``; ``j = 0..20``, channels ``0..62``): the joint's
  position in the **body-local frame** of that frame, in metres. The frame's origin is the root (Hips)
  projected onto the ground (the ground height estimated once per clip from the feet), its ``+Y`` is up
  and its ``+Z`` is the body's forward direction ``across x up`` with ``across = (LeftArm - RightArm) +
  (LeftUpLeg - RightUpLeg)`` projected on the ground and optionally Gaussian-smoothed over time
  (``walkvae.motion.conventions``). Hence ``x`` = towards the body's left, ``y`` = height above ground.
  The root's own local ``x`` and ``z`` are always 0.
* ``63`` (:data:`VEL_X`), ``64`` (:data:`VEL_Z`): the root's planar velocity from this frame to the next,
  expressed in this frame's local axes, in **metres per second** (``x`` left, ``z`` forward).
* ``65`` (:data:`YAW_RATE`): the change of the facing angle from this frame to the next, in **radians per
  second**, positive = turning left.

All three velocity channels are *per second* (``per-frame value * fps``) so they do not depend on the
frame rate. They are forward differences; the last frame repeats the previous frame's values (it is
never needed to integrate). :func:`integrate` inverts :func:`features` exactly: with the first frame's
ground origin, facing and the clip's ground height it recovers every global joint position.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from walkvae.common_skeleton import common_skeleton
from walkvae.motion.conventions import UP_AXIS
from walkvae.sections import strict_section

#: The root velocity channels: the last three of a frame (``3J``, ``3J + 1``, ``3J + 2`` for ``J`` joints).
VEL_X, VEL_Z, YAW_RATE = -3, -2, -1


def num_joints() -> int:
    """Joints of the common skeleton (21): the body-local positions of a feature frame."""
    return common_skeleton().num_joints


def num_channels() -> int:
    """Channels of a feature frame (66): three per joint of the common skeleton and the three root velocities."""
    return 3 * num_joints() + 3


#: The joints that define the body frame and the ground, by role (``features.joints`` in conf overrides).
#: The roles of ``features.joints`` (conf/features/default.yaml names their joints).
ROLE_KEYS = ("root", "left_shoulder", "right_shoulder", "left_hip", "right_hip", "left_foot", "right_foot")


@dataclass(frozen=True)
class JointRoles:
    """Indices (into the 21-joint order) of the joints with a role in the body frame and the factors."""

    root: int
    left_shoulder: int
    right_shoulder: int
    left_hip: int
    right_hip: int
    left_foot: tuple[int, ...]
    right_foot: tuple[int, ...]

    @property
    def feet(self) -> tuple[int, ...]:
        return self.left_foot + self.right_foot

    @classmethod
    def from_names(cls, names: Sequence[str], roles: Mapping[str, object]) -> JointRoles:
        """Resolve role -> joint name(s) (``features.joints``: every role of ``ROLE_KEYS``, none other)
        against ``names``."""
        merged = strict_section(roles, ROLE_KEYS, "features.joints")
        names = list(names)

        def index(role: str, name: str) -> int:
            if name not in names:
                raise KeyError(f"features.joints.{role}: joint {name!r} is not in the skeleton ({', '.join(names)})")
            return names.index(name)

        def indices(role: str) -> tuple[int, ...]:
            value = merged[role]
            return tuple(index(role, n) for n in ([value] if isinstance(value, str) else value))

        return cls(
            root=index("root", merged["root"]),
            left_shoulder=index("left_shoulder", merged["left_shoulder"]),
            right_shoulder=index("right_shoulder", merged["right_shoulder"]),
            left_hip=index("left_hip", merged["left_hip"]),
            right_hip=index("right_hip", merged["right_hip"]),
            left_foot=indices("left_foot"),
            right_foot=indices("right_foot"),
        )


@dataclass(frozen=True)
class BodyFrame:
    """The body frame of every frame of a clip.

    origin  ``[F, 3]`` root projected onto the ground (``y`` = the clip's ground height)
    yaw     ``[F]`` facing angle about +Y (radians, unwrapped, + = left, 0 = facing +Z)
    ground  the clip's ground height (metres)
    """

    origin: np.ndarray
    yaw: np.ndarray
    ground: float


def rotate_y(v: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotate vectors ``[..., 3]`` about +Y by ``angle`` (radians; broadcasts against ``v[..., 0]``):
    ``(c x + s z, y, -s x + c z)``, written into one new array (no broadcast copies of the components
    and no stack, which for one pose cost more than the arithmetic)."""
    c, s = np.cos(angle), np.sin(angle)
    x, z = v[..., 0], v[..., 2]
    out = np.empty((*np.broadcast_shapes(x.shape, np.shape(c)), 3))
    np.add(c * x, s * z, out=out[..., 0])
    out[..., 1] = v[..., 1]
    np.add(-s * x, c * z, out=out[..., 2])
    return out


def ground_height(positions: np.ndarray, foot_joints: Sequence[int], percentile: float) -> float:
    """Ground height of a clip: a low percentile over frames of the lowest foot joint ``[F, J, 3] -> float``."""
    lowest = positions[:, list(foot_joints), UP_AXIS].min(axis=1)
    return float(np.percentile(lowest, percentile))


def yaw_of_across(across: np.ndarray) -> np.ndarray:
    """Facing angle ``[...]`` (radians, + = left, 0 = facing +Z) of ``across [..., 3]`` (left minus right):
    forward = across x up = (-across_z, 0, across_x), yaw = atan2(forward_x, forward_z)."""
    return np.arctan2(-across[..., 2], across[..., 0])


def facing_yaw(positions: np.ndarray, roles: JointRoles, sigma_frames: float = 0.0) -> np.ndarray:
    """Unwrapped facing angle ``[F]`` (radians) from ``across x up``, ``across`` smoothed by a Gaussian."""
    p = positions
    across = (p[:, roles.left_shoulder] - p[:, roles.right_shoulder]) + (p[:, roles.left_hip] - p[:, roles.right_hip])
    across = across.copy()
    across[:, UP_AXIS] = 0.0
    if sigma_frames > 0:
        across = gaussian_filter1d(across, sigma_frames, axis=0, mode="nearest")
    norm = np.linalg.norm(across, axis=-1)
    if np.any(norm < 1e-9):
        raise ValueError(f"facing undefined: shoulders and hips coincide in {int(np.sum(norm < 1e-9))} frame(s)")
    return np.unwrap(yaw_of_across(across))


def body_frame(
    positions: np.ndarray, fps: float, roles: JointRoles, sigma_s: float, ground_percentile: float
) -> BodyFrame:
    """The :class:`BodyFrame` of global positions ``[F, J, 3]`` at ``fps`` (``sigma_s`` in seconds)."""
    ground = ground_height(positions, roles.feet, ground_percentile)
    origin = positions[:, roles.root].copy()
    origin[:, UP_AXIS] = ground
    return BodyFrame(origin=origin, yaw=facing_yaw(positions, roles, sigma_s * fps), ground=ground)


def to_local(positions: np.ndarray, frame: BodyFrame) -> np.ndarray:
    """Global positions ``[F, J, 3]`` in the body frame of each frame ``[F, J, 3]``."""
    return rotate_y(positions - frame.origin[:, None], -frame.yaw[:, None])


def root_velocities(frame: BodyFrame, fps: float) -> np.ndarray:
    """``[F, 3]``: local planar root velocity x, z (m/s) and yaw rate (rad/s), forward differences."""
    delta = np.diff(frame.origin, axis=0)
    local = rotate_y(delta, -frame.yaw[:-1])
    out = np.stack([local[:, 0], local[:, 2], np.diff(frame.yaw)], axis=-1) * fps
    if len(out) == 0:
        return np.zeros((len(frame.yaw), 3))
    return np.concatenate([out, out[-1:]], axis=0)


def features(
    positions: np.ndarray,
    fps: float,
    roles: JointRoles,
    sigma_s: float = 0.0,
    ground_percentile: float = 5.0,
) -> tuple[np.ndarray, BodyFrame]:
    """Features ``[F, 66]`` of global positions ``[F, 21, 3]`` (metres, ``fps``), and their body frame.

    ``sigma_s`` is the Gaussian smoothing (seconds) of the facing direction; ``ground_percentile`` the
    percentile of the lowest foot joint's height that sets the clip's ground.
    """
    positions = np.asarray(positions, dtype=np.float64)
    joints = num_joints()
    if positions.ndim != 3 or positions.shape[1:] != (joints, 3):
        raise ValueError(f"features: positions must be [F, {joints}, 3], got {positions.shape}")
    frame = body_frame(positions, fps, roles, sigma_s, ground_percentile)
    local = to_local(positions, frame).reshape(len(positions), -1)
    return np.concatenate([local, root_velocities(frame, fps)], axis=-1), frame


def integrate(
    feats: np.ndarray,
    fps: float,
    origin: np.ndarray | None = None,
    yaw0: float = 0.0,
) -> np.ndarray:
    """Global joint positions ``[F, 21, 3]`` from features ``[F, 66]`` by integrating the root velocities.

    ``origin`` ``[3]`` is the first frame's ground origin (``x``, ground height, ``z``; default 0) and
    ``yaw0`` its facing (radians; 0 = facing +Z). Frame ``t + 1``'s origin is frame ``t``'s plus its
    local velocity rotated by its yaw, divided by ``fps``; the yaw likewise.
    """
    feats = np.asarray(feats, dtype=np.float64)
    joints = num_joints()
    if feats.ndim != 2 or feats.shape[1] != 3 * joints + 3:
        raise ValueError(f"integrate: features must be [F, {3 * joints + 3}], got {feats.shape}")
    dt = 1.0 / fps
    yaw = yaw0 + np.concatenate([[0.0], np.cumsum(feats[:-1, YAW_RATE] * dt)])
    local_vel = np.zeros((len(feats) - 1, 3))
    local_vel[:, 0], local_vel[:, 2] = feats[:-1, VEL_X], feats[:-1, VEL_Z]
    steps = rotate_y(local_vel, yaw[:-1]) * dt
    start = np.zeros(3) if origin is None else np.asarray(origin, dtype=np.float64)
    origins = start + np.concatenate([np.zeros((1, 3)), np.cumsum(steps, axis=0)], axis=0)
    local = feats[:, : 3 * joints].reshape(len(feats), joints, 3)
    return rotate_y(local, yaw[:, None]) + origins[:, None]


def reorder_joints(positions: np.ndarray, names: Sequence[str], order: Sequence[str] | None = None) -> np.ndarray:
    """Positions ``[F, J, 3]`` of the joints ``names`` picked by name into ``order`` ``[F, len(order), 3]``
    (default: the common skeleton's order)."""
    names = list(names)
    order = common_skeleton().names if order is None else order
    missing = [n for n in order if n not in names]
    if missing:
        raise KeyError(f"skeleton lacks joint(s) {', '.join(missing)} needed for the features (has {', '.join(names)})")
    return positions[:, [names.index(n) for n in order]]
