"""The body-local frame of global joint positions, as the features use it (see ``conventions``).

Origin = the root (Hips) projected on the ground, heading = yaw of ``across x up`` where ``across`` is the
sum of the left-minus-right vectors of the shoulders and the hips. Functions take global positions
``[..., F, J, 3]`` in metres on the common 21-joint skeleton and return new arrays.
"""

from __future__ import annotations

import numpy as np

from walkvae.common_skeleton import common_skeleton
from walkvae.features.local_frame import rotate_y, yaw_of_across

__all__ = ["rotate_y"]


def root_on_ground(positions: np.ndarray) -> np.ndarray:
    """Hips projected on the ground plane: ``[..., 3]`` with y = 0 from ``[..., J, 3]``."""
    root = positions[..., common_skeleton().index("Hips"), :].copy()
    root[..., 1] = 0.0
    return root


def heading(positions: np.ndarray) -> np.ndarray:
    """Yaw (radians, + = left, 0 = facing +Z) of the body: ``[...]`` from ``[..., J, 3]``."""
    index = common_skeleton().index
    across = (positions[..., index("LeftArm"), :] - positions[..., index("RightArm"), :]) + (
        positions[..., index("LeftUpLeg"), :] - positions[..., index("RightUpLeg"), :]
    )
    return yaw_of_across(across)


def to_local(positions: np.ndarray, root: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Positions ``[..., J, 3]`` relative to ``root [..., 3]`` with the heading ``yaw [...]`` removed."""
    return rotate_y(positions - root[..., None, :], -np.asarray(yaw)[..., None])


def from_local(local: np.ndarray, root: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_local`."""
    return rotate_y(local, np.asarray(yaw)[..., None]) + root[..., None, :]


def ground_transform(positions: np.ndarray, yaw: float, offset: np.ndarray) -> np.ndarray:
    """Rotate ``[..., J, 3]`` by ``yaw`` about +Y through the origin, then translate by ``offset [3]``."""
    return rotate_y(positions, np.asarray(yaw, dtype=np.float64)) + np.asarray(offset)


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to ``(-pi, pi]``."""
    return np.arctan2(np.sin(angle), np.cos(angle))
