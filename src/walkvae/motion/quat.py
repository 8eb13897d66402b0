"""Batched quaternion maths on ``[..., 4]`` arrays, w-first (see ``conventions``).

Functions are pure: they return new arrays and never modify their inputs.
"""

from __future__ import annotations

import numpy as np

from walkvae.motion.conventions import AXIS_INDEX


def identity(shape: tuple[int, ...] = ()) -> np.ndarray:
    """Identity quaternions of the given leading shape: ``[*shape, 4]``."""
    q = np.zeros((*shape, 4))
    q[..., 0] = 1.0
    return q


def normalize(q: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    return q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), eps)


def conjugate(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


inverse = conjugate  # for unit quaternions


def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b``, then ``a``); broadcasts over leading axes."""
    a, b = np.asarray(a), np.asarray(b)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b, np.float16))
    out[..., 0] = aw * bw - ax * bx - ay * by - az * bz
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``u x v`` over ``[..., 3]`` (np.cross without its axis shuffling)."""
    ux, uy, uz = u[..., 0], u[..., 1], u[..., 2]
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    out = np.empty(np.broadcast_shapes(u.shape, v.shape), dtype=np.result_type(u, v, np.float16))
    out[..., 0] = uy * vz - uz * vy
    out[..., 1] = uz * vx - ux * vz
    out[..., 2] = ux * vy - uy * vx
    return out


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v [..., 3]`` by unit quaternions ``q [..., 4]``."""
    q, v = np.asarray(q), np.asarray(v)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * _cross(u, v)
    return v + w * t + _cross(u, t)


def from_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Quaternions from unit ``axis [..., 3]`` and ``angle [...]`` in radians."""
    half = 0.5 * np.asarray(angle)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def from_euler(angles: np.ndarray, order: str, degrees: bool = False, out: np.ndarray | None = None) -> np.ndarray:
    """Intrinsic Euler angles ``[..., 3]`` (radians, or degrees with ``degrees=True``, in ``order``, e.g.
    ``"ZYX"``) to quaternions (written into ``out [..., 4]`` when given, and returned).

    ``order="ZYX"`` gives ``Rz(a0) * Ry(a1) * Rx(a2)``, the BVH channel convention.
    """
    angles = np.asarray(angles, dtype=np.float64)
    angles = angles.transpose(angles.ndim - 1, *range(angles.ndim - 1))  # [3, ...] (np.moveaxis, 5x cheaper)
    c, s = _half_angle_cos_sin(angles, np.pi / 180.0 if degrees else 1.0)  # [K, ...], contiguous per angle
    axes = [AXIS_INDEX[a] for a in order.upper()]
    if len(set(axes)) == len(axes) == 3:
        return _tait_bryan(c, s, axes, out)
    comps = [c[0]] + [s[0] if 1 + axes[0] == i else np.zeros_like(c[0]) for i in (1, 2, 3)]
    for k in range(1, len(axes)):
        comps = _mul_axis(comps, axes[k], c[k], s[k])
    if out is None:
        return np.stack(comps, axis=-1)
    for i, comp in enumerate(comps):
        out[..., i] = comp
    return out


def _tait_bryan(c: np.ndarray, s: np.ndarray, axes: list[int], out: np.ndarray | None = None) -> np.ndarray:
    """``q_i(a) * q_j(b) * q_k(c)`` for three distinct axes ``i, j, k`` (``c, s [3, ...]``: cosines and
    sines of the half angles), the product written out: what :func:`_mul_axis` computes twice, without
    the terms that are zero. Written into ``out`` (a new array if ``None``)."""
    i, j, k = axes
    plus, minus = (np.add, np.subtract) if j == (i + 1) % 3 else (np.subtract, np.add)  # e_i x e_j = ±e_k
    cacb, sasb, sacb, casb = c[0] * c[1], s[0] * s[1], s[0] * c[1], c[0] * s[1]
    q = np.empty((*c.shape[1:], 4)) if out is None else out
    minus(cacb * c[2], sasb * s[2], out=q[..., 0])  # each sum straight into its component: no copy
    plus(sacb * c[2], casb * s[2], out=q[..., 1 + i])
    minus(casb * c[2], sacb * s[2], out=q[..., 1 + j])
    plus(cacb * s[2], sasb * c[2], out=q[..., 1 + k])
    return q


def _half_angle_cos_sin(angles: np.ndarray, to_radians: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """``cos`` and ``sin`` of half the ``angles`` (times ``to_radians``; new contiguous arrays), from the
    tangent of a quarter: numpy's float64 ``tan`` is vectorised where its ``sin`` and ``cos`` are not (a
    third of the time; within 2.3e-16 of them). Computed in place: this is the cost of reading BVH."""
    t = np.multiply(angles, 0.25 * to_radians, order="C")
    np.tan(t, out=t)
    t2 = t * t
    r = t2 + 1.0
    np.reciprocal(r, out=r)
    c = np.subtract(1.0, t2, out=t2)
    c *= r
    t *= 2.0
    t *= r
    return c, t


def _mul_axis(q: list[np.ndarray], axis: int, c: np.ndarray, s: np.ndarray) -> list[np.ndarray]:
    """``q * (c, s e_axis)`` on components ``[w, x, y, z]``: the product with a rotation about one
    coordinate axis (``c, s``: cosine and sine of the half angle), written out term by term."""
    a, b, d = 1 + axis, 1 + (axis + 1) % 3, 1 + (axis + 2) % 3
    w, va, vb, vd = q[0], q[a], q[b], q[d]
    out = [None] * 4
    out[0] = w * c - va * s
    out[a] = va * c + w * s
    out[b] = vb * c + vd * s
    out[d] = vd * c - vb * s
    return out


def to_euler(q: np.ndarray, order: str) -> np.ndarray:
    """Quaternions to intrinsic Euler angles ``[..., 3]`` in radians, inverse of :func:`from_euler`."""
    from scipy.spatial.transform import Rotation

    flat = to_xyzw(q).reshape(-1, 4)
    angles = Rotation.from_quat(flat).as_euler(order.upper())
    return angles.reshape(*q.shape[:-1], 3)


def to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.roll(q, -1, axis=-1)


def from_xyzw(q: np.ndarray) -> np.ndarray:
    return np.roll(q, 1, axis=-1)


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Unit quaternions ``[..., 4]`` to rotation matrices ``[..., 3, 3]``."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
        ],
        axis=-1,
    ).reshape(*q.shape[:-1], 3, 3)


def from_matrix(m: np.ndarray) -> np.ndarray:
    """Rotation matrices ``[..., 3, 3]`` to unit quaternions ``[..., 4]`` with ``w >= 0``."""
    from scipy.spatial.transform import Rotation

    flat = Rotation.from_matrix(m.reshape(-1, 3, 3)).as_quat()
    q = from_xyzw(flat).reshape(*m.shape[:-2], 4)
    return q * np.where(q[..., :1] < 0, -1.0, 1.0)


def between(u: np.ndarray, v: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    """Shortest-arc rotation taking direction ``u`` to direction ``v`` (``[..., 3]``, any length)."""
    u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), eps)
    v = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), eps)
    w = 1.0 + np.sum(u * v, axis=-1, keepdims=True)
    xyz = np.cross(u, v)
    # Opposite vectors: rotate by pi about any axis orthogonal to u.
    opposite = w[..., 0] < eps
    if np.any(opposite):
        ortho = np.cross(u, np.array([1.0, 0.0, 0.0]))
        small = np.linalg.norm(ortho, axis=-1, keepdims=True) < 1e-6
        ortho = np.where(small, np.cross(u, np.array([0.0, 1.0, 0.0])), ortho)
        xyz = np.where(opposite[..., None], ortho, xyz)
        w = np.where(opposite[..., None], 0.0, w)
    return normalize(np.concatenate([w, xyz], axis=-1))


def same_hemisphere(q: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Flip ``q`` where needed so that ``dot(q, reference) >= 0`` (q and -q are the same rotation)."""
    return q * np.where(np.sum(q * reference, axis=-1, keepdims=True) < 0, -1.0, 1.0)


def unroll(q: np.ndarray) -> np.ndarray:
    """Make a time series ``[F, ..., 4]`` continuous by flipping signs frame to frame."""
    out = q.copy()
    for f in range(1, len(out)):
        out[f] = same_hemisphere(out[f], out[f - 1])
    return out


def slerp(a: np.ndarray, b: np.ndarray, t: np.ndarray, eps: float = 1e-8) -> np.ndarray:
    """Spherical interpolation from ``a`` to ``b`` at ``t`` (broadcast ``[...]``), shortest path."""
    b = same_hemisphere(b, a)
    t = np.asarray(t)[..., None]
    cos = np.clip(np.sum(a * b, axis=-1, keepdims=True), -1.0, 1.0)
    theta = np.arccos(cos)
    sin = np.sin(theta)
    linear = sin < eps
    safe_sin = np.where(linear, 1.0, sin)
    wa = np.where(linear, 1.0 - t, np.sin((1.0 - t) * theta) / safe_sin)
    wb = np.where(linear, t, np.sin(t * theta) / safe_sin)
    return normalize(wa * a + wb * b)


def yaw(q: np.ndarray) -> np.ndarray:
    """Heading angle (radians about +Y, + = left) of the rotated forward axis."""
    forward = rotate(q, np.array([0.0, 0.0, 1.0]))
    return np.arctan2(forward[..., 0], forward[..., 2])


def from_yaw(angle: np.ndarray) -> np.ndarray:
    return from_axis_angle(np.array([0.0, 1.0, 0.0]), angle)
