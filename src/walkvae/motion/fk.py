"""Forward kinematics, batched over frames with numpy."""

from __future__ import annotations

import functools

import numpy as np

from walkvae.motion import quat
from walkvae.motion.skeleton import Motion


def fk(local_rotations: np.ndarray, local_positions: np.ndarray, parents: np.ndarray):
    """Global rotations ``[..., J, 4]`` and positions ``[..., J, 3]`` from local ones.

    ``local_positions`` is each joint's translation in its parent's frame (the root's is global);
    ``parents[j] < j`` (depth-first order). For a few frames the joints of one depth are composed
    together (the Python loop runs over the depth, not the joints), each product in a handful of numpy
    calls (:func:`_mul_few`, :func:`_rotate_few`), since there the cost is the number of calls, not the
    arithmetic; for many frames joint by joint with :mod:`quat`, which keeps numpy on plain slices
    instead of gathered copies. Both give identical numbers.
    """
    global_rot = np.empty_like(local_rotations)
    global_pos = np.empty(np.broadcast_shapes(local_positions.shape, local_rotations.shape[:-1] + (3,)))
    global_rot[..., 0, :] = local_rotations[..., 0, :]
    global_pos[..., 0, :] = local_positions[..., 0, :]
    if int(np.prod(global_rot.shape[:-2])) <= _FEW_FRAMES:
        for joints, joint_parents in _depth_levels(tuple(int(p) for p in parents)):
            parent_rot = global_rot[..., joint_parents, :]
            global_pos[..., joints, :] = global_pos[..., joint_parents, :] + _rotate_few(
                parent_rot, local_positions[..., joints, :]
            )
            global_rot[..., joints, :] = _mul_few(parent_rot, local_rotations[..., joints, :])
        return global_rot, global_pos
    for joints, joint_parents in ((j, int(parents[j])) for j in range(1, len(parents))):
        parent_rot = global_rot[..., joint_parents, :]
        global_pos[..., joints, :] = global_pos[..., joint_parents, :] + quat.rotate(
            parent_rot, local_positions[..., joints, :]
        )
        global_rot[..., joints, :] = quat.mul(parent_rot, local_rotations[..., joints, :])
    return global_rot, global_pos


_FEW_FRAMES = 128

# quat.mul's four sums, each as (index of a_i * b_j among the 16 products, sign) in quat.mul's order
_MUL_TERMS = np.array([[0, 5, 10, 15], [1, 4, 11, 14], [2, 7, 8, 13], [3, 6, 9, 12]])
_MUL_SIGNS = np.array([[1.0, -1.0, -1.0, -1.0], [1.0, 1.0, 1.0, -1.0], [1.0, -1.0, 1.0, 1.0], [1.0, 1.0, -1.0, 1.0]])
# quat._cross's three differences u_i * v_j - u_k * v_l, as indices among the 9 products: the three
# u_i * v_j, then the three u_k * v_l
_CROSS_TERMS = np.array([5, 6, 1, 7, 2, 3])


def _mul_few(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`quat.mul` bit for bit, in six numpy calls instead of about forty: the same products, each
    negated where ``mul`` subtracts it (exact), summed in ``mul``'s order (``x - y`` is ``x + -y``)."""
    products = a[..., :, None] * b[..., None, :]
    terms = np.multiply(products.reshape(products.shape[:-2] + (16,))[..., _MUL_TERMS], _MUL_SIGNS,
                        dtype=products.dtype)
    return terms[..., 0] + terms[..., 1] + terms[..., 2] + terms[..., 3]


def _cross_few(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``quat._cross`` bit for bit: the same products and differences, gathered."""
    products = u[..., :, None] * v[..., None, :]
    terms = products.reshape(products.shape[:-2] + (9,))[..., _CROSS_TERMS]  # one gather for both halves
    return terms[..., :3] - terms[..., 3:]


def _rotate_few(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """:func:`quat.rotate` bit for bit, with :func:`_cross_few`."""
    u = q[..., 1:]
    t = 2.0 * _cross_few(u, v)
    return v + q[..., :1] * t + _cross_few(u, t)


@functools.lru_cache(maxsize=64)
def _depth_levels(parents: tuple[int, ...]) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(joints, their parents)`` per depth 1, 2, ... of the hierarchy."""
    depth = [0] * len(parents)
    for j in range(1, len(parents)):
        depth[j] = depth[parents[j]] + 1
    levels = []
    for d in range(1, max(depth, default=0) + 1):
        joints = np.array([j for j in range(len(parents)) if depth[j] == d])
        levels.append((joints, np.array([parents[j] for j in joints])))
    return levels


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
