"""Quaternion maths checked against scipy.spatial.transform.Rotation (scalar-last there, w-first here)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from walkvae.motion import quat

ORDERS = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]


def random_quats(shape, seed=0):
    return quat.normalize(np.random.default_rng(seed).normal(size=(*shape, 4)))


def scipy_rot(q):
    return Rotation.from_quat(quat.to_xyzw(q).reshape(-1, 4))


@pytest.mark.parametrize("order", ORDERS + ["ZX", "Y", "XZ"])
def test_from_euler_is_intrinsic_in_listed_order(order):
    angles = np.random.default_rng(1).uniform(-np.pi, np.pi, size=(20, 3, len(order)))
    q = quat.from_euler(angles, order)
    expected = Rotation.from_euler(order, angles.reshape(-1, len(order))).as_matrix()
    np.testing.assert_allclose(quat.to_matrix(q).reshape(-1, 3, 3), expected, atol=1e-12)
    # the same as the product of single-axis rotations, first listed outermost
    axes = {"X": [1, 0, 0], "Y": [0, 1, 0], "Z": [0, 0, 1]}
    product = quat.identity(angles.shape[:-1])
    for k, a in enumerate(order):
        product = quat.mul(product, quat.from_axis_angle(np.array(axes[a], float), angles[..., k]))
    np.testing.assert_allclose(q, product, atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_to_euler_inverts_from_euler(order):
    angles = np.random.default_rng(2).uniform(-1.4, 1.4, size=(50, 3))
    np.testing.assert_allclose(quat.to_euler(quat.from_euler(angles, order), order), angles, atol=1e-10)


def test_mul_matches_matrix_product_and_scipy():
    a, b = random_quats((30, 5), 3), random_quats((30, 5), 4)
    ab = quat.mul(a, b)
    np.testing.assert_allclose(quat.to_matrix(ab), quat.to_matrix(a) @ quat.to_matrix(b), atol=1e-12)
    np.testing.assert_allclose(scipy_rot(ab).as_matrix(), (scipy_rot(a) * scipy_rot(b)).as_matrix(), atol=1e-12)


def test_rotate_matches_scipy_and_broadcasts():
    q = random_quats((40,), 5)
    v = np.random.default_rng(6).normal(size=(40, 3))
    np.testing.assert_allclose(quat.rotate(q, v), scipy_rot(q).apply(v), atol=1e-12)
    one = np.array([0.3, -1.0, 2.0])
    np.testing.assert_allclose(quat.rotate(q, one), scipy_rot(q).apply(one), atol=1e-12)


def test_batched_equals_per_item():
    a, b = random_quats((7, 4), 7), random_quats((7, 4), 8)
    v = np.random.default_rng(9).normal(size=(7, 4, 3))
    batched_mul, batched_rot = quat.mul(a, b), quat.rotate(a, v)
    for i in range(7):
        for j in range(4):
            np.testing.assert_allclose(batched_mul[i, j], quat.mul(a[i, j], b[i, j]), atol=1e-15)
            np.testing.assert_allclose(batched_rot[i, j], quat.rotate(a[i, j], v[i, j]), atol=1e-15)


def test_functions_do_not_modify_inputs():
    a, b = random_quats((5,), 10), random_quats((5,), 11)
    a0, b0 = a.copy(), b.copy()
    for f in (lambda: quat.mul(a, b), lambda: quat.slerp(a, b, 0.3), lambda: quat.unroll(a), lambda: quat.conjugate(a)):
        f()
    np.testing.assert_array_equal(a, a0)
    np.testing.assert_array_equal(b, b0)


def test_matrix_round_trip_and_conjugate_inverse():
    q = random_quats((25,), 12)
    back = quat.from_matrix(quat.to_matrix(q))
    np.testing.assert_allclose(np.abs(np.sum(back * q, axis=-1)), 1.0, atol=1e-12)
    assert np.all(back[:, 0] >= 0)
    np.testing.assert_allclose(quat.mul(q, quat.conjugate(q)), quat.identity((25,)), atol=1e-12)


def test_slerp_endpoints_midpoint_and_shortest_path():
    a, b = random_quats((10,), 13), random_quats((10,), 14)
    np.testing.assert_allclose(quat.to_matrix(quat.slerp(a, b, 0.0)), quat.to_matrix(a), atol=1e-12)
    np.testing.assert_allclose(quat.to_matrix(quat.slerp(a, b, 1.0)), quat.to_matrix(b), atol=1e-12)
    mid = quat.slerp(a, b, 0.5)
    ang = lambda x, y: 2 * np.arccos(np.clip(np.abs(np.sum(x * y, -1)), 0, 1))  # noqa: E731
    np.testing.assert_allclose(ang(a, mid), ang(mid, b), atol=1e-9)
    np.testing.assert_allclose(ang(a, mid), 0.5 * ang(a, b), atol=1e-9)
    np.testing.assert_allclose(quat.slerp(a, -b, 0.5) * np.sign(np.sum(quat.slerp(a, -b, 0.5) * mid, -1))[:, None],
                               mid, atol=1e-12)  # -b is the same rotation: same path
    near = quat.normalize(a + 1e-10)
    assert np.all(np.isfinite(quat.slerp(a, near, 0.5)))


def test_between_rotates_u_onto_v_including_opposite():
    rng = np.random.default_rng(15)
    u, v = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    u[0], v[0] = [1.0, 0, 0], [-2.0, 0, 0]
    q = quat.between(u, v)
    un, vn = u / np.linalg.norm(u, axis=-1, keepdims=True), v / np.linalg.norm(v, axis=-1, keepdims=True)
    np.testing.assert_allclose(quat.rotate(q, un), vn, atol=1e-9)


def test_yaw_positive_turns_left_from_z_to_x():
    angles = np.array([-2.0, -0.5, 0.0, 0.7, 3.0])
    np.testing.assert_allclose(quat.yaw(quat.from_yaw(angles)), angles, atol=1e-12)
    np.testing.assert_allclose(quat.rotate(quat.from_yaw(np.pi / 2), np.array([0, 0, 1.0])), [1, 0, 0], atol=1e-12)


def test_unroll_makes_series_continuous():
    q = random_quats((1,), 16)[0]
    series = np.stack([q * s for s in (1, -1, -1, 1, -1)])
    out = quat.unroll(series)
    assert np.all(np.sum(out[1:] * out[:-1], axis=-1) > 0)
    np.testing.assert_allclose(np.abs(out), np.abs(series))


@pytest.mark.parametrize("order", ["ZYX", "XZY", "ZXZ", "YX"])
def test_from_euler_into_out_gives_the_same_numbers(order):
    angles = np.random.default_rng(4).uniform(-400, 400, size=(5, 7, len(order)))
    out = np.full((5, 7, 4), np.nan)
    assert quat.from_euler(angles, order, degrees=True, out=out) is out
    np.testing.assert_array_equal(out, quat.from_euler(angles, order, degrees=True))
