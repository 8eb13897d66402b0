"""The same motion on a rig with another bind pose: the rigs a retarget must handle from its yaml map.

:func:`odd_bind` re-expresses a clip on a rig whose bind pose is no pose at all (the layout of some
exporters): every bone along its joint's local +Y (bone lengths kept; the legs and clavicles point up
with all rotations zero), the root moved onto the line of two joints (the hip joints), and a different
Euler channel order per joint. :func:`z_up` turns a whole clip, offsets and root motion included, into
Z-up axes. In both, every joint's world position is unchanged frame by frame (rotated as a whole for
:func:`z_up`), so a retarget that depends only on the motion gives the same result on the new rig.

How the rotations are rewritten: a joint's new frame is its old one turned by a constant ``B_j``, the
rotation that takes the new bind direction (+Y) of its bone onto the old one (the bone to its first
child with a non-zero offset, or to its End Site). The new global rotation is ``G_j · B_j`` and the
offsets are ``B_parent⁻¹ · o`` (``|o|`` along +Y for that first child), so ``G_p · B_p · B_p⁻¹ · o``
places every joint where it was.
"""

from __future__ import annotations

import numpy as np

from walkvae.motion import quat
from walkvae.motion.fk import fk
from walkvae.motion.retarget import rotate_whole
from walkvae.motion.skeleton import Motion, Skeleton

ORDERS = ("ZXY", "XYZ", "YZX", "ZYX", "YXZ", "XZY")
_UP = np.array([0.0, 1.0, 0.0])


def _bone_direction(sk: Skeleton, offsets: np.ndarray, j: int) -> np.ndarray | None:
    """The old bind vector of joint ``j``'s bone: to its first child with a non-zero offset, else its End Site."""
    for c in sk.children(j):
        if np.linalg.norm(offsets[c]) > 1e-9:
            return offsets[c]
    end = sk.end_sites.get(j)
    return end if end is not None and np.linalg.norm(end) > 1e-9 else None


def _channels(sk: Skeleton, orders) -> tuple[tuple[str, ...], ...]:
    out = []
    for j in range(sk.num_joints):
        order = orders[j % len(orders)]
        positions = tuple(c for c in sk.channels[j] if c.lower().endswith("position"))
        if j == 0 and not positions:
            positions = ("Xposition", "Yposition", "Zposition")
        out.append(positions + tuple(f"{a}rotation" for a in order))
    return tuple(out)


def odd_bind(motion: Motion, root_between: tuple[str, str] | None = None, orders=ORDERS) -> Motion:
    """``motion`` on a rig whose bones all lie along their joints' local +Y in the bind pose.

    root_between  two joint names (e.g. the hip joints): the root moves to the midpoint of their bind
                  positions, the root's children's offsets shift to match, so the root sits on that line
    orders        Euler channel orders, one per joint in turn (written by the BVH writer per joint)

    Joints that carry animated translations (position channels below the root) keep them, rewritten
    into the new parent frame.
    """
    sk = motion.skeleton
    offsets = sk.offsets.copy()
    positions = motion.positions.copy()
    rotations = motion.rotations
    if root_between is not None:
        zero = quat.identity((1, sk.num_joints))
        bind = fk(zero, offsets[None], sk.parents)[1][0]
        d = 0.5 * (bind[sk.index(root_between[0])] + bind[sk.index(root_between[1])]) - bind[0]
        positions[:, 0] = positions[:, 0] + quat.rotate(rotations[:, 0], d)
        for c in sk.children(0):
            offsets[c] = offsets[c] - d
            positions[:, c] = positions[:, c] - d
    b = quat.identity((sk.num_joints,))
    for j in range(sk.num_joints):
        bone = _bone_direction(sk, offsets, j)
        if bone is not None:
            b[j] = quat.between(_UP, bone)
        elif j:
            b[j] = b[sk.parents[j]]
    parents = sk.parents
    new_offsets = offsets.copy()
    new_offsets[1:] = quat.rotate(quat.conjugate(b[parents[1:]]), offsets[1:])
    new_positions = positions.copy()
    new_positions[:, 1:] = quat.rotate(quat.conjugate(b[parents[1:]])[None], positions[:, 1:])
    # Joints whose translation is the bind offset get it exactly (no rounding drift from the rotation).
    fixed = np.all(np.isclose(positions[:, 1:], offsets[None, 1:], atol=1e-12), axis=0).all(axis=-1)
    new_positions[:, 1:][:, fixed] = new_offsets[1:][fixed]
    new_rot = rotations.copy()
    new_rot[:, 0] = quat.mul(rotations[:, 0], b[0])
    new_rot[:, 1:] = quat.mul(quat.mul(quat.conjugate(b[parents[1:]])[None], rotations[:, 1:]), b[None, 1:])
    end_sites = {j: quat.rotate(quat.conjugate(b[j]), o) for j, o in sk.end_sites.items()}
    skeleton = Skeleton(sk.names, parents, new_offsets, _channels(sk, orders), end_sites)
    return Motion(skeleton, quat.normalize(new_rot), new_positions, motion.fps, motion.source)


# Y-up (facing +Z) to Z-up (facing -Y): +90° about X.
Y_TO_Z_UP = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.array(np.pi / 2))


def z_up(motion: Motion) -> Motion:
    """``motion`` in Z-up axes (a Y-up clip facing +Z ends up facing -Y): the whole world turned by
    :data:`Y_TO_Z_UP` (offsets, End Sites, root motion; joint frames conjugated)."""
    return rotate_whole(motion, Y_TO_Z_UP)
