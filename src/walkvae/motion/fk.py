"""Forward kinematics, batched over frames with numpy."""

from __future__ import annotations

import numpy as np

from walkvae.motion import quat
from walkvae.motion.skeleton import Motion


def fk(local_rotations: np.ndarray, local_positions: np.ndarray, parents: np.ndarray):
    """Global rotations ``[..., J, 4]`` and positions ``[..., J, 3]`` from local ones.

    ``local_positions`` is each joint's translation in its parent's frame (the root's is global);
    ``parents[j] < j`` (depth-first order).
    """
    global_rot = np.empty_like(local_rotations)
    global_pos = np.empty(np.broadcast_shapes(local_positions.shape, local_rotations.shape[:-1] + (3,)))
    global_rot[..., 0, :] = local_rotations[..., 0, :]
    global_pos[..., 0, :] = local_positions[..., 0, :]
    for j in range(1, len(parents)):
        p = parents[j]
        global_pos[..., j, :] = global_pos[..., p, :] + quat.rotate(global_rot[..., p, :], local_positions[..., j, :])
        global_rot[..., j, :] = quat.mul(global_rot[..., p, :], local_rotations[..., j, :])
    return global_rot, global_pos


def motion_fk(motion: Motion):
    """Global rotations ``[F, J, 4]`` and positions ``[F, J, 3]`` (metres) of a :class:`Motion`."""
    return fk(motion.rotations, motion.positions, motion.skeleton.parents)


def global_positions(motion: Motion) -> np.ndarray:
    return motion_fk(motion)[1]


def end_site_positions(motion: Motion, global_rot=None, global_pos=None) -> dict[int, np.ndarray]:
    """Global positions ``[F, 3]`` of each End Site, keyed by the index of its joint."""
    if global_rot is None:
        global_rot, global_pos = motion_fk(motion)
    return {
        j: global_pos[:, j] + quat.rotate(global_rot[:, j], offset)
        for j, offset in motion.skeleton.end_sites.items()
    }
