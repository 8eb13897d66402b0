"""Resampling: 120 -> 60 keeps every other frame, 30 -> 60 midpoints are the half-way slerp, and
non-integer ratios (100 -> 60) interpolate at the right times (scipy's Slerp as the oracle)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from walkvae.motion import quat
from walkvae.motion.resample import resample, sample_times
from walkvae.motion.skeleton import Motion, Skeleton


def random_motion(frames: int, fps: float, seed: int = 0) -> Motion:
    rng = np.random.default_rng(seed)
    sk = Skeleton(("root", "a", "b"), np.array([-1, 0, 1]), np.array([[0, 0, 0], [0, 1, 0], [0, 1, 0.0]]),
                  (("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"),
                   ("Zrotation", "Yrotation", "Xrotation"), ("Zrotation", "Yrotation", "Xrotation")))
    # a smooth random walk of rotations (steps < 30 deg), signs scrambled to test shortest-path handling
    steps = quat.from_euler(rng.normal(scale=0.15, size=(frames, 3, 3)), "ZYX")
    rot = np.empty_like(steps)
    rot[0] = steps[0]
    for f in range(1, frames):
        rot[f] = quat.mul(rot[f - 1], steps[f])
    rot *= rng.choice([-1.0, 1.0], size=(frames, 3, 1))
    pos = np.broadcast_to(sk.offsets, (frames, 3, 3)).copy()
    pos[:, 0] = np.cumsum(rng.normal(size=(frames, 3)), axis=0)
    return Motion(sk, rot, pos, fps=fps, source="random")


def same_rotation(a, b, atol=1e-9):
    np.testing.assert_allclose(quat.to_matrix(a), quat.to_matrix(b), atol=atol)


def test_120_to_60_keeps_every_other_frame_exactly():
    m = random_motion(101, 120.0)
    r = resample(m, 60.0)
    assert r.fps == 60.0 and r.num_frames == 51
    np.testing.assert_array_equal(r.rotations, m.rotations[::2])
    np.testing.assert_array_equal(r.positions, m.positions[::2])
    assert r.duration == pytest.approx(m.duration)
    assert resample(random_motion(100, 120.0), 60.0).num_frames == 50  # 99/120 s: last even frame is 98


def test_30_to_60_midpoints_are_the_halfway_slerp():
    m = random_motion(12, 30.0, seed=1)
    r = resample(m, 60.0)
    assert r.num_frames == 23
    np.testing.assert_array_equal(r.rotations[::2], m.rotations)
    for j in range(3):
        oracle = Slerp(np.arange(12), Rotation.from_quat(quat.to_xyzw(m.rotations[:, j])))
        halfway = oracle(np.arange(11) + 0.5)
        same_rotation(r.rotations[1::2, j], quat.from_xyzw(halfway.as_quat()))
    np.testing.assert_allclose(r.positions[1::2], 0.5 * (m.positions[:-1] + m.positions[1:]), atol=1e-12)


def test_100_to_60_non_integer_ratio():
    m = random_motion(50, 100.0, seed=2)
    r = resample(m, 60.0)
    t = sample_times(50, 100.0, 60.0)
    assert r.num_frames == len(t) == 30  # 0.49 s at 60 fps: 30 frames
    np.testing.assert_allclose(t, np.arange(30) * 5 / 3)
    for j in range(3):
        oracle = Slerp(np.arange(50), Rotation.from_quat(quat.to_xyzw(m.rotations[:, j])))(t)
        same_rotation(r.rotations[:, j], quat.from_xyzw(oracle.as_quat()))
    for axis in range(3):
        np.testing.assert_allclose(r.positions[:, 0, axis], np.interp(t, np.arange(50), m.positions[:, 0, axis]))
    np.testing.assert_array_equal(r.rotations[::3], m.rotations[::5][: len(r.rotations[::3])])  # exact hits


def test_same_rate_is_identity_and_output_is_unit():
    m = random_motion(20, 60.0, seed=3)
    r = resample(m, 60.0)
    np.testing.assert_array_equal(r.rotations, m.rotations)
    r = resample(m, 47.0)
    np.testing.assert_allclose(np.linalg.norm(r.rotations, axis=-1), 1.0, atol=1e-12)
    assert r.skeleton is m.skeleton and r.source == m.source


def test_input_not_modified():
    m = random_motion(9, 30.0, seed=4)
    rot, pos = m.rotations.copy(), m.positions.copy()
    resample(m, 60.0)
    np.testing.assert_array_equal(m.rotations, rot)
    np.testing.assert_array_equal(m.positions, pos)
