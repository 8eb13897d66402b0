"""BVH export of generated motion: joint rotations recovered from global positions on the common skeleton.

The decoder produces joint positions only. :func:`positions_to_motion` turns them into a rotation-driven
:class:`~walkvae.motion.skeleton.Motion` (root translation + one rotation per joint) that Blender's BVH
importer and any other BVH reader understand:

- the rest skeleton takes the bone *directions* of the common skeleton's conf offsets (or, without them,
  of the motion's mean body-local pose) and the bone *lengths* of the generated motion (median per bone);
- joints with several children (Hips, Spine1) get the rotation that best maps their rest child offsets
  onto the observed ones (Kabsch/SVD) — spine and head orientation from the neighbouring joints;
- joints with one child (limbs, spine, neck) aim that bone exactly at the child; the twist about the bone
  comes from the limb plane of a two-bone chain (upper, middle, end) where both the rest and the posed
  chain are bent, and is otherwise the smallest swing from the parent's frame; the two are blended by
  how bent the limb is, so the twist never pops;
- leaf joints keep their parent's orientation;
- every bone is aimed from its joint's *reconstructed* position, so bone-length deviations of the
  generated motion do not accumulate down a chain.

FK of the result reproduces the input exactly where the input's bones are rigid; otherwise the error per
joint is that joint's own bone-length deviation from the median (see :func:`fk_error`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from walkvae.common_skeleton import common_skeleton, require_common
from walkvae.motion import quat
from walkvae.motion.bvh import format_bvh
from walkvae.motion.fk import fk
from walkvae.motion.skeleton import Motion, Skeleton
from walkvae.sections import strict_section
from walkvae.synthesis import body

ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
EXPORT_KEYS = ("unit_scale", "rotation_channels", "end_site_fraction", "twist_min_sine")


@dataclass(frozen=True)
class ExportOptions:
    """``synthesis.export`` in params: see conf/synthesis/default.yaml (built by :meth:`from_params`)."""

    unit_scale: float
    rotation_channels: tuple[str, ...]
    end_site_fraction: float
    twist_min_sine: float

    @classmethod
    def from_params(cls, section: dict) -> ExportOptions:
        """Options from ``synthesis.export``; an unknown or missing key, or a number that is not finite or
        out of range, is a ValueError naming its key."""
        section = strict_section(section, EXPORT_KEYS, "synthesis.export")

        def number(key: str, low: float, high: float = math.inf) -> float:
            value = section[key]
            if isinstance(value, bool) or not isinstance(value, int | float) or not low <= value <= high:
                raise ValueError(f"synthesis.export.{key}: expected a finite number in [{low:g}, {high:g}], "
                                 f"got {value!r}")
            return float(value)

        channels = section["rotation_channels"]
        if isinstance(channels, str) or sorted(channels or ()) != sorted(ROTATION_CHANNELS):
            raise ValueError("synthesis.export.rotation_channels: expected an order of "
                             f"{', '.join(ROTATION_CHANNELS)}, got {channels!r}")
        return cls(
            unit_scale=number("unit_scale", 1e-9, 1e9),
            rotation_channels=tuple(channels),
            end_site_fraction=number("end_site_fraction", 0.0, 10.0),
            twist_min_sine=number("twist_min_sine", 0.0, 1.0),
        )


def skeleton_conf_parts(conf: dict | None) -> tuple[tuple[str, ...], np.ndarray, np.ndarray | None]:
    """Joint names, parents ``[J]`` and rest offsets ``[J, 3]`` of the ``skeleton`` conf, which must be the
    common skeleton (:func:`walkvae.common_skeleton.require_common`); ``None``: the common skeleton
    (``conf/skeleton/common21.yaml``) without its offsets, so that they are derived from the motion."""
    if conf is None:
        common = common_skeleton()
        return common.names, common.parents, None
    return require_common(conf, "skeleton conf")


def bone_lengths(positions: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Per-frame bone lengths ``[F, J]`` (0 for the root) of positions ``[F, J, 3]``."""
    lengths = np.zeros(positions.shape[:2])
    lengths[:, 1:] = np.linalg.norm(positions[:, 1:] - positions[:, parents[1:]], axis=-1)
    return lengths


def rest_offsets(positions: np.ndarray, parents: np.ndarray, conf_offsets: np.ndarray | None) -> np.ndarray:
    """Rest offsets ``[J, 3]`` for positions ``[F, J, 3]``.

    Single bones: the conf's direction (else the mean body-local pose's) with the median generated length.
    The children of a branching joint (pelvis, shoulders + neck) move together, so their offsets keep the
    generated motion's shape (a Procrustes mean over frames), turned as a whole onto the conf's directions.
    """
    local = body.to_local(positions, body.root_on_ground(positions), body.heading(positions))
    bones = np.zeros_like(local)
    bones[:, 1:] = local[:, 1:] - local[:, parents[1:]]
    if conf_offsets is not None and np.all(np.linalg.norm(conf_offsets[1:], axis=-1) > 1e-9):
        directions = conf_offsets.copy()
    else:
        directions = bones.mean(axis=0)
    directions[1:] /= np.linalg.norm(directions[1:], axis=-1, keepdims=True)
    offsets = directions * np.median(bone_lengths(positions, parents), axis=0)[:, None]
    offsets[0] = 0.0
    for j in range(len(parents)):
        kids = np.flatnonzero(parents == j)
        if len(kids) > 1:
            shape = procrustes_mean(bones[:, kids])
            offsets[kids] = quat.rotate(kabsch(shape, offsets[kids][None])[0], shape)
    return offsets


def procrustes_mean(vectors: np.ndarray) -> np.ndarray:
    """The rigid shape ``[K, 3]`` of vectors ``[F, K, 3]``: every frame rotated onto frame 0, then averaged."""
    to_first = kabsch(vectors[0], vectors)  # rotation taking frame 0's vectors onto frame f's
    return quat.rotate(quat.conjugate(to_first)[:, None], vectors).mean(axis=0)


def kabsch_matrix(rest: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """Rotation matrices ``[F, 3, 3]`` best mapping rest vectors ``[K, 3]`` onto observed ``[F, K, 3]``."""
    h = np.einsum("ki,fkj->fij", rest, observed)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.swapaxes(vt, -1, -2) @ np.swapaxes(u, -1, -2)))
    fix = np.ones(u.shape[:-1])
    fix[:, -1] = d
    return np.swapaxes(vt, -1, -2) @ (fix[:, :, None] * np.swapaxes(u, -1, -2))


def kabsch(rest: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """Rotations ``[F, 4]`` best mapping rest vectors ``[K, 3]`` onto observed ``[F, K, 3]`` (least squares)."""
    return quat.from_matrix(kabsch_matrix(rest, observed))


def frame_from(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """Rotation matrices ``[..., 3, 3]`` whose columns are the orthonormal frame of two vectors."""
    e1 = primary / np.linalg.norm(primary, axis=-1, keepdims=True)
    e2 = secondary - np.sum(secondary * e1, axis=-1, keepdims=True) * e1
    e2 = e2 / np.maximum(np.linalg.norm(e2, axis=-1, keepdims=True), 1e-12)
    return np.stack([e1, e2, np.cross(e1, e2)], axis=-1)


def bend_sine(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``|sin|`` of the angle between vectors ``[..., 3]``."""
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    return cross / np.maximum(np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1), 1e-12)


def aim_single(parent_rot: np.ndarray, rest_bone: np.ndarray, bone: np.ndarray, rest_next: np.ndarray | None,
               next_bone: np.ndarray | None, min_sine: float) -> np.ndarray:
    """Global rotations ``[F, 4]`` aiming ``rest_bone [3]`` at ``bone [F, 3]``, twist as in the module doc."""
    carried = quat.rotate(parent_rot, rest_bone)
    swing = quat.normalize(quat.mul(quat.between(carried, bone), parent_rot))
    if rest_next is None or next_bone is None or bend_sine(rest_bone, rest_next) < min_sine:
        return swing
    plane_m = frame_from(bone, next_bone) @ frame_from(rest_bone, rest_next).T
    plane = quat.same_hemisphere(quat.from_matrix(plane_m), swing)
    weight = np.clip(bend_sine(bone, next_bone) / min_sine - 1.0, 0.0, 1.0)
    return quat.slerp(swing, plane, weight)


def unroll(q: np.ndarray) -> np.ndarray:
    """``quat.unroll`` vectorised: a series ``[F, ..., 4]`` made continuous by sign flips (cumulative)."""
    dots = np.sum(q[1:] * q[:-1], axis=-1, keepdims=True)
    signs = np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=0)
    return np.concatenate([q[:1], q[1:] * signs], axis=0)


def solve_rotations(positions: np.ndarray, parents: np.ndarray, offsets: np.ndarray,
                    min_sine: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """Global rotations ``[F, J, 4]`` and reconstructed positions ``[F, J, 3]`` for positions ``[F, J, 3]``."""
    num_frames, num_joints = positions.shape[:2]
    children = [[c for c in range(num_joints) if parents[c] == j] for j in range(num_joints)]
    rot = np.tile(quat.identity(), (num_frames, num_joints, 1))
    fk_pos = np.empty_like(positions)
    fk_pos[:, 0] = positions[:, 0]
    for j in range(num_joints):
        if j > 0:
            p = parents[j]
            fk_pos[:, j] = fk_pos[:, p] + quat.rotate(rot[:, p], np.broadcast_to(offsets[j], (num_frames, 3)))
        kids = children[j]
        parent_rot = rot[:, parents[j]] if j > 0 else quat.identity((num_frames,))
        if not kids:
            rot[:, j] = parent_rot
        elif len(kids) > 1:
            rot[:, j] = kabsch(offsets[kids], positions[:, kids] - fk_pos[:, j, None])
        else:
            c = kids[0]
            grand = children[c][0] if len(children[c]) == 1 else None
            bone = positions[:, c] - fk_pos[:, j]
            rest_next = offsets[grand] if grand is not None else None
            next_bone = positions[:, grand] - positions[:, c] if grand is not None else None
            rot[:, j] = aim_single(parent_rot, offsets[c], bone, rest_next, next_bone, min_sine)
        rot[:, j] = unroll(rot[:, j])
    return rot, fk_pos


@dataclass(frozen=True)
class RigidSkeleton:
    """Fixed bone offsets ``[J, 3]`` to project generated positions onto (no stretching bones).

    The training data has the common skeleton's bone lengths exactly (the retarget scales every rig to
    them), so projecting a decoded clip onto them only removes decoder error; a BVH on the same offsets
    then reproduces the projected motion exactly.
    """

    parents: np.ndarray
    offsets: np.ndarray
    min_sine: float  # synthesis.export.twist_min_sine

    @classmethod
    def from_conf(cls, skeleton_conf: dict | None, min_sine: float) -> RigidSkeleton | None:
        """From the skeleton conf's offsets, or ``None`` when it has none (``min_sine``:
        ``synthesis.export.twist_min_sine``)."""
        _, parents, offsets = skeleton_conf_parts(skeleton_conf)
        return None if offsets is None else cls(parents, offsets, min_sine)

    def project(self, positions: np.ndarray) -> np.ndarray:
        """Positions ``[F, J, 3]`` with every bone at its rest length, aimed as in the input.

        The positions :func:`solve_rotations` reconstructs, without solving the rotations: a fan of
        children (pelvis, chest) is the rest fan turned by the least-squares rotation (Kabsch), any other
        bone points from its reconstructed parent at the input child. Joints are taken a depth of the tree
        at a time (every single-child bone of a depth in one step); a fan's rotation is Horn's quaternion,
        the leading eigenvector of a 4x4 matrix linear in the observed offsets (see
        :func:`leading_eigenvector`), and the turned fan is quadratic in that quaternion, so each is one
        matrix product with constants computed once.
        """
        positions = np.asarray(positions, dtype=np.float64)
        out = np.empty_like(positions)
        out[:, 0] = positions[:, 0]
        for step in self._plan:
            if step[0] == "fan":
                _, j, kids, to_horn, shift, to_fan = step
                observed = (positions[:, kids] - out[:, j, None]).reshape(len(positions), -1)
                q = leading_eigenvector((observed @ to_horn + shift).reshape(-1, 4, 4))
                out[:, kids] = out[:, j, None] + ((q[:, :, None] * q[:, None, :]).reshape(-1, 16) @ to_fan).reshape(
                    len(positions), len(kids), 3)
            else:
                _, joints, kids, lengths = step
                parent = out[:, joints]
                bone = positions[:, kids] - parent
                norm = np.maximum(np.sqrt(np.einsum("fki,fki->fk", bone, bone))[..., None], 1e-12)
                out[:, kids] = parent + lengths * bone / norm
        return out

    @cached_property
    def _plan(self) -> list[tuple]:
        """The steps of :meth:`project`, parents before children: ``("fan", j, kids, to_horn [3K, 16],
        shift [16], to_fan [16, 3K])`` for a joint of several children, ``("bones", joints, kids, lengths [n, 1])`` for
        the single-child joints of one depth."""
        parents = np.asarray(self.parents)
        offsets = np.asarray(self.offsets, dtype=np.float64)
        lengths = np.linalg.norm(offsets, axis=-1)
        depth = np.zeros(len(parents), dtype=int)
        for j in range(1, len(parents)):
            depth[j] = depth[parents[j]] + 1
        plan = []
        for d in range(depth.max(initial=0)):
            singles = []
            for j in np.flatnonzero(depth == d):
                kids = np.flatnonzero(parents == j)
                if len(kids) > 1:
                    plan.append(("fan", int(j), kids, *_horn_constants(offsets[kids])))
                elif len(kids) == 1:
                    singles.append((int(j), int(kids[0])))
            if singles:
                joints, kids = (np.array(v) for v in zip(*singles, strict=True))
                plan.append(("bones", joints, kids, lengths[kids][:, None]))
        return plan


# Horn's matrix N (4x4, quaternion w, x, y, z) as a linear map of M = sum_k rest_k observed_k^T: N[a, b] =
# sum over (i, j) of HORN[a, b, i, j] * M[i, j]; its leading eigenvector is the rotation taking rest onto
# observed. QUAT_MATRIX[a, b, i, j]: the rotation matrix of a unit quaternion, R[i, j] = sum q_a q_b QUAT_MATRIX.
HORN = np.zeros((4, 4, 3, 3))
for (_a, _b), _terms in {
    (0, 0): ((0, 0, 1), (1, 1, 1), (2, 2, 1)), (0, 1): ((1, 2, 1), (2, 1, -1)), (0, 2): ((2, 0, 1), (0, 2, -1)),
    (0, 3): ((0, 1, 1), (1, 0, -1)), (1, 1): ((0, 0, 1), (1, 1, -1), (2, 2, -1)), (1, 2): ((0, 1, 1), (1, 0, 1)),
    (1, 3): ((2, 0, 1), (0, 2, 1)), (2, 2): ((0, 0, -1), (1, 1, 1), (2, 2, -1)), (2, 3): ((1, 2, 1), (2, 1, 1)),
    (3, 3): ((0, 0, -1), (1, 1, -1), (2, 2, 1)),
}.items():
    for _i, _j, _sign in _terms:
        HORN[_a, _b, _i, _j] = HORN[_b, _a, _i, _j] = _sign
QUAT_MATRIX = np.zeros((4, 4, 3, 3))
for (_i, _j), _terms in {
    (0, 0): ((0, 0, 1), (1, 1, 1), (2, 2, -1), (3, 3, -1)), (1, 1): ((0, 0, 1), (1, 1, -1), (2, 2, 1), (3, 3, -1)),
    (2, 2): ((0, 0, 1), (1, 1, -1), (2, 2, -1), (3, 3, 1)),
    (0, 1): ((1, 2, 1), (2, 1, 1), (0, 3, -1), (3, 0, -1)), (1, 0): ((1, 2, 1), (2, 1, 1), (0, 3, 1), (3, 0, 1)),
    (0, 2): ((1, 3, 1), (3, 1, 1), (0, 2, 1), (2, 0, 1)), (2, 0): ((1, 3, 1), (3, 1, 1), (0, 2, -1), (2, 0, -1)),
    (1, 2): ((2, 3, 1), (3, 2, 1), (0, 1, -1), (1, 0, -1)), (2, 1): ((2, 3, 1), (3, 2, 1), (0, 1, 1), (1, 0, 1)),
}.items():
    for _a, _b, _sign in _terms:
        QUAT_MATRIX[_a, _b, _i, _j] = _sign
del _a, _b, _i, _j, _sign, _terms


def _horn_constants(rest: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For rest vectors ``[K, 3]``: ``to_horn [3K, 16]`` and ``shift [16]`` (observed ``[3K]`` -> Horn's
    matrix, shifted and scaled for :func:`leading_eigenvector`, flattened) and ``to_fan [16, 3K]`` (the
    outer product of a unit quaternion with itself -> the rest vectors rotated).

    Observed vectors are the rest ones turned, give or take the decoder's error, so Horn's matrix has
    about the eigenvalues of the rest fan's own: ``s1 + s2 + s3``, ``s1 - s2 - s3``, ``-s1 + s2 - s3``,
    ``-s1 - s2 + s3`` (``s`` the singular values of the rest vectors' Gram matrix). Shifted by ``s2`` the
    other three are at most ``s1 - s3`` in magnitude, and scaled by the leading one's inverse it is about 1.
    """
    to_horn = np.einsum("abij,ki->kjab", HORN, rest).reshape(3 * len(rest), 16)
    to_fan = np.einsum("abij,kj->abki", QUAT_MATRIX, rest).reshape(16, 3 * len(rest))
    s = np.linalg.svd(rest.T @ rest, compute_uv=False)
    s2 = s[1] if len(s) > 1 else 0.0
    scale = 1.0 / max(float(s.sum() + s2), 1e-12)
    return to_horn * scale, (s2 * scale) * np.eye(4).reshape(16), to_fan


def leading_eigenvector(a: np.ndarray, squarings: int = 8, tolerance: float = 1e-12) -> np.ndarray:
    """Unit eigenvectors ``[F, 4]`` of the largest eigenvalue of symmetric ``a [F, 4, 4]`` whose other
    eigenvalues are well below it in magnitude and whose largest is near 1 (as :func:`_horn_constants`
    makes Horn's matrix): ``a`` squared ``squarings`` times is that eigenvector's outer product with itself
    times a number, give or take (ratio of the eigenvalues)^256; its largest column, normalised, is the
    eigenvector. A matrix where that leaves a residual over ``tolerance`` or a negative eigenvalue (a pose
    far from the rest fan) is solved by ``numpy.linalg.eigh`` instead; one with a non-finite entry gives NaN."""
    b = a
    for _ in range(squarings):
        b = b @ b
    rows = np.arange(len(a))
    q = b[rows, :, np.argmax(np.abs(np.diagonal(b, axis1=1, axis2=2)), axis=1)]
    q /= np.sqrt(np.einsum("fa,fa->f", q, q))[:, None]
    aq = np.einsum("fab,fb->fa", a, q)
    value = np.einsum("fa,fa->f", q, aq)
    residual = aq - value[:, None] * q
    # the squares single out the eigenvalue largest in magnitude: the largest one only where it is positive
    bad = ~((np.einsum("fa,fa->f", residual, residual) <= tolerance**2) & (value > 0))
    if bad.any():
        solvable = bad & np.isfinite(a).all(axis=(1, 2))
        q[bad] = np.nan
        if solvable.any():
            q[solvable] = np.linalg.eigh(a[solvable])[1][:, :, -1]
    return q


def local_rotations(global_rot: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Local rotations ``[F, J, 4]`` from global ones."""
    local = global_rot.copy()
    local[:, 1:] = quat.mul(quat.conjugate(global_rot[:, parents[1:]]), global_rot[:, 1:])
    return unroll(quat.normalize(local))


def positions_to_motion(positions: np.ndarray, fps: float, skeleton_conf: dict | None, options: ExportOptions,
                        source: str = "walkvae",
                        offsets: np.ndarray | None = None) -> Motion:
    """A rotation-driven :class:`Motion` on the common skeleton reproducing global ``positions [F, 21, 3]``.

    ``offsets [J, 3]`` fixes the rest skeleton (e.g. :class:`RigidSkeleton`'s, for projected positions);
    by default it is derived as in :func:`rest_offsets`.
    """
    positions = np.asarray(positions, dtype=np.float64)
    names, parents, conf_offsets = skeleton_conf_parts(skeleton_conf)
    if positions.ndim != 3 or positions.shape[1:] != (len(names), 3) or not np.all(np.isfinite(positions)):
        raise ValueError(f"positions must be finite [F, {len(names)}, 3], got {positions.shape}")
    offsets = rest_offsets(positions, parents, conf_offsets) if offsets is None else np.asarray(offsets, float)
    global_rot, _ = solve_rotations(positions, parents, offsets, options.twist_min_sine)
    rotations = local_rotations(global_rot, parents)
    channels = tuple(
        (ROOT_CHANNELS if j == 0 else ()) + tuple(options.rotation_channels) for j in range(len(names))
    )
    leaves = [j for j in range(len(names)) if j not in parents]
    end_sites = {j: offsets[j] * options.end_site_fraction for j in leaves}
    skeleton = Skeleton(names, parents, offsets, channels, end_sites)
    local_pos = np.broadcast_to(offsets, positions.shape).copy()
    local_pos[:, 0] = positions[:, 0]
    return Motion(skeleton, rotations, local_pos, fps, source)


def fk_error(motion: Motion, positions: np.ndarray) -> np.ndarray:
    """Per-frame, per-joint distance ``[F, J]`` (metres) between FK of ``motion`` and ``positions``."""
    _, pos = fk(motion.rotations, motion.positions, motion.skeleton.parents)
    return np.linalg.norm(pos - positions, axis=-1)


def bvh_text(positions: np.ndarray, fps: float, skeleton_conf: dict | None, options: ExportOptions,
             offsets: np.ndarray | None = None) -> str:
    """BVH text of generated global positions ``[F, 21, 3]`` (``offsets`` as in :func:`positions_to_motion`)."""
    motion = positions_to_motion(positions, fps, skeleton_conf, options, offsets=offsets)
    return format_bvh(motion, options.unit_scale)


def write_bvh_positions(path: str | os.PathLike, positions: np.ndarray, fps: float, skeleton_conf: dict | None,
                        options: ExportOptions, offsets: np.ndarray | None = None) -> None:
    """Write :func:`bvh_text` to ``path`` atomically."""
    from walkvae.files import atomic_write_text

    atomic_write_text(path, bvh_text(positions, fps, skeleton_conf, options, offsets))
