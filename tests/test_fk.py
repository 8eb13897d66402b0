"""Forward kinematics against scipy.spatial.transform as an independent oracle, on a real CMU file."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from walkvae.motion import quat
from walkvae.motion.bvh import read_bvh
from walkvae.motion.conventions import CMU_UNIT_M
from walkvae.motion.fk import end_site_positions, fk, global_positions, motion_fk


def oracle(motion, frames):
    """Global positions ``[len(frames), J, 3]`` from the file's Euler angles via scipy matrices."""
    sk = motion.skeleton
    out = np.zeros((len(frames), sk.num_joints, 3))
    for i, f in enumerate(frames):
        rots, pos = [], []
        for j in range(sk.num_joints):
            local = Rotation.from_quat(quat.to_xyzw(motion.rotations[f, j]))
            p = sk.parents[j]
            if p < 0:
                rots.append(local)
                pos.append(motion.positions[f, j])
            else:
                rots.append(rots[p] * local)
                pos.append(pos[p] + rots[p].apply(motion.positions[f, j]))
        out[i] = pos
    return out


def euler_oracle(path, motion, frames):
    """The same from the raw numbers of the file (ZYX Euler, CMU units) without our reader's rotations."""
    text = path.read_text()
    rows = text.split("Frame Time:")[1].splitlines()[1:]
    sk = motion.skeleton
    out = np.zeros((len(frames), sk.num_joints, 3))
    for i, f in enumerate(frames):
        vals = np.array(rows[f].split(), dtype=float)
        rots, pos = [], []
        col = 0
        for j in range(sk.num_joints):
            if j == 0:
                p0, col = vals[:3] * CMU_UNIT_M, 3
            local = Rotation.from_euler("ZYX", vals[col : col + 3], degrees=True)
            col += 3
            if j == 0:
                rots.append(local)
                pos.append(p0)
            else:
                p = sk.parents[j]
                rots.append(rots[p] * local)
                pos.append(pos[p] + rots[p].apply(sk.offsets[j]))
        out[i] = pos
    return out


@pytest.mark.mocap
def test_fk_matches_scipy_on_a_cmu_file(mocap_root):
    path = mocap_root / "cmu" / "02_01.bvh"
    motion = read_bvh(path, CMU_UNIT_M)
    frames = [0, 1, 57, motion.num_frames - 1]
    g_pos = global_positions(motion)
    np.testing.assert_allclose(g_pos[frames], oracle(motion, frames), atol=1e-9)
    np.testing.assert_allclose(g_pos[frames], euler_oracle(path, motion, frames), atol=1e-9)
    # plausible metres: a standing adult's head is 1.4-1.9 m above the feet
    head, toe = motion.skeleton.index("Head"), motion.skeleton.index("LeftToeBase")
    height = g_pos[1:, head, 1] - g_pos[1:, toe, 1]
    assert 1.2 < np.median(height) < 1.9


@pytest.mark.mocap
def test_batched_equals_per_frame(mocap_root):
    motion = read_bvh(mocap_root / "cmu" / "03_01.bvh", CMU_UNIT_M).frames(0, 40)
    g_rot, g_pos = motion_fk(motion)
    for f in (0, 13, 39):
        r, p = fk(motion.rotations[f], motion.positions[f], motion.skeleton.parents)
        np.testing.assert_allclose(r, g_rot[f], atol=1e-14)
        np.testing.assert_allclose(p, g_pos[f], atol=1e-14)
    # extra leading batch axes work too
    r2, p2 = fk(motion.rotations.reshape(4, 10, -1, 4), motion.positions.reshape(4, 10, -1, 3), motion.skeleton.parents)
    np.testing.assert_allclose(p2.reshape(g_pos.shape), g_pos, atol=1e-14)


def test_two_bone_chain_by_hand():
    parents = np.array([-1, 0, 1])
    rot = quat.identity((1, 3))
    rot[0, 0] = quat.from_axis_angle(np.array([0, 0, 1.0]), np.pi / 2)  # root turns +90 about Z
    rot[0, 1] = quat.from_axis_angle(np.array([0, 0, 1.0]), np.pi / 2)
    pos = np.array([[[1.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0]]])
    _, g = fk(rot, pos, parents)
    np.testing.assert_allclose(g[0], [[1, 0, 0], [1, 1, 0], [0, 1, 0]], atol=1e-12)


@pytest.mark.mocap
def test_end_sites_sit_beyond_their_joint(mocap_root):
    motion = read_bvh(mocap_root / "cmu" / "02_01.bvh", CMU_UNIT_M).frames(0, 5)
    g_rot, g_pos = motion_fk(motion)
    ends = end_site_positions(motion)
    for j, offset in motion.skeleton.end_sites.items():
        np.testing.assert_allclose(np.linalg.norm(ends[j] - g_pos[:, j], axis=-1), np.linalg.norm(offset), atol=1e-12)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_few_frame_products_are_quats_bit_for_bit(dtype):
    from walkvae.motion.fk import _mul_few, _rotate_few

    rng = np.random.default_rng(3)
    a = quat.normalize(rng.normal(size=(6, 5, 4))).astype(dtype)
    b = quat.normalize(rng.normal(size=(6, 5, 4))).astype(dtype)
    v = rng.normal(size=(5, 3)).astype(dtype)  # broadcast over the leading axis, as offsets are
    for got, want in ((_mul_few(a, b), quat.mul(a, b)), (_rotate_few(a, v), quat.rotate(a, v))):
        assert got.dtype == want.dtype and got.shape == want.shape
        np.testing.assert_array_equal(got, want)


@pytest.mark.mocap
def test_few_and_many_frames_give_identical_numbers(mocap_root):
    motion = read_bvh(mocap_root / "cmu" / "03_01.bvh", CMU_UNIT_M).frames(0, 300)
    g_rot, g_pos = motion_fk(motion)  # joint by joint
    for n in (1, 13, 128):  # by depth
        r, p = fk(motion.rotations[:n], motion.positions[:n], motion.skeleton.parents)
        np.testing.assert_array_equal(r, g_rot[:n])
        np.testing.assert_array_equal(p, g_pos[:n])
