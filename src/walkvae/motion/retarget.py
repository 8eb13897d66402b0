"""Retarget a motion from any mapped rig onto the common 21-joint skeleton.

The method, per clip:

1. **Joint map** (``conf/rig/<rig>.yaml``): each common joint names a source *point* — a source joint,
   a source joint's End Site, or a fixed offset in a source joint's frame (for rigs without fingers) —
   and the source joint whose rotation drives it. Alternatives may be listed; the first one present in
   the clip's skeleton is used.
2. **Rest-pose compensation.** In the bind pose (all local rotations identity) every global rotation is
   the identity, so the bind bone directions come straight from the offsets. For each common joint we
   compute once the source joint's *rest* global rotation ``R_j``: the rotation that turns the source's
   bind bone direction(s) onto the common skeleton's rest direction(s) (a shortest arc for one child,
   an orthogonal Procrustes fit for several), or onto a rig-specific rest direction given in the rig
   file (e.g. Bandai's ankle→ball bone points further down in a flat-footed stance than CMU's). A
   frame's rotation is then expressed relative to that rest and applied to the common rest (which is
   the identity): ``Q_j(t) = G_src(t) · R_j⁻¹``. Joints with several children (hips, chest) take the
   Procrustes rotation from their children's rest directions to their current directions, which also
   absorbs animated in-between source joints (CMU's LowerBack, Neck, clavicles).
3. **Scale.** Bone lengths are the common skeleton's. The source is mapped into the target's space by
   one uniform factor ``s`` = stance hip height ratio (leg chain + ankle height above the ball of the
   foot), and heights are taken relative to each clip's ground contact level of the toes.
4. **IK.** Analytic two-bone IK brings each ball of the foot (ToeBase) to the source's mapped ball
   position (with the foot's transferred orientation) and each wrist to the source's wrist relative to
   the shoulder, scaled by the arm-length ratio.

Per clip a report gives end-effector residuals and toe height / sliding during contact.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from walkvae.motion import quat
from walkvae.motion.fk import fk, motion_fk
from walkvae.motion.ik import two_bone
from walkvae.motion.skeleton import Motion, Skeleton

RIG_DIR = Path(__file__).resolve().parents[3] / "conf" / "rig"

LEGS = (("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"), ("RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"))
ARMS = (("LeftArm", "LeftForeArm", "LeftHand"), ("RightArm", "RightForeArm", "RightHand"))


class RetargetError(ValueError):
    """A rig file or a clip that cannot be retargeted; the message names the rig/clip and what is missing."""


# --------------------------------------------------------------------------------------------- config


@dataclass(frozen=True)
class CommonSkeleton:
    """The target skeleton and its ground-contact geometry.

    skeleton           joints, parents, rest offsets (metres; rest rotations are all identity)
    toe_height_m       height of the ToeBase joint above the ground when the foot is flat
    ankle_height_m     height of the foot joint above the ground when the foot is flat
    """

    skeleton: Skeleton
    toe_height_m: float
    ankle_height_m: float

    @property
    def leg_length(self) -> float:
        """Mean hip→knee→ankle chain length of both legs (m)."""
        sk = self.skeleton
        return float(
            np.mean(
                [
                    np.linalg.norm(sk.offsets[sk.index(k)]) + np.linalg.norm(sk.offsets[sk.index(a)])
                    for _, k, a, _ in LEGS
                ]
            )
        )


def common_skeleton(cfg: dict) -> CommonSkeleton:
    """Build the common skeleton from the ``skeleton`` config section (``conf/skeleton/common21.yaml``)."""
    try:
        joints = cfg["joints"]
        names = tuple(j["name"] for j in joints)
        parents = np.array([-1 if j["parent"] is None else names.index(j["parent"]) for j in joints])
        offsets = np.array([j["offset"] for j in joints], dtype=np.float64)
        ground = cfg["ground"]
        toe, ankle = float(ground["toe_height_m"]), float(ground["ankle_height_m"])
    except (KeyError, TypeError, ValueError) as err:
        raise RetargetError(
            f"skeleton config: missing or bad key ({err}); expected joints[name, parent, offset] and ground"
        ) from None
    channels = (("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"),) + (
        ("Zrotation", "Yrotation", "Xrotation"),
    ) * (len(names) - 1)
    return CommonSkeleton(Skeleton(names, parents, offsets, channels), toe, ankle)


@dataclass(frozen=True)
class SourcePoint:
    """Where a common joint sits on the source rig: ``joint`` plus an ``offset`` in its local frame
    (metres), or the joint's End Site when ``end_site`` is set."""

    joint: str
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    end_site: bool = False

    def describe(self) -> str:
        if self.end_site:
            return f"End Site of {self.joint!r}"
        return repr(self.joint) if not any(self.offset) else f"{self.joint!r} + {list(self.offset)} m"


@dataclass(frozen=True)
class Rig:
    """A source rig's joint map (``conf/rig/<name>.yaml``).

    joints            common joint -> alternatives (first present in the clip's skeleton wins)
    required          source joints every clip must have
    rest_directions   common joint -> unit direction of its bone in this rig's rest pose (global, Y up,
                      facing +Z), where it differs from the common skeleton's rest direction
    """

    name: str
    joints: dict[str, tuple[SourcePoint, ...]]
    required: tuple[str, ...]
    rest_directions: dict[str, np.ndarray]


def _source_point(entry, rig: str, joint: str) -> SourcePoint:
    if isinstance(entry, str):
        return SourcePoint(entry)
    if isinstance(entry, dict) and "end_site" in entry:
        return SourcePoint(str(entry["end_site"]), end_site=True)
    if isinstance(entry, dict) and "joint" in entry:
        offset = tuple(float(v) for v in entry.get("offset_m", (0.0, 0.0, 0.0)))
        if len(offset) != 3:
            raise RetargetError(f"rig {rig!r}: joints.{joint}.offset_m must have 3 numbers")
        return SourcePoint(str(entry["joint"]), offset)
    raise RetargetError(
        f"rig {rig!r}: joints.{joint} must be a joint name, {{joint, offset_m}} or {{end_site}}, got {entry!r}"
    )


def rig_from_config(name: str, cfg: dict, common: CommonSkeleton) -> Rig:
    """Parse and check a rig config against the common skeleton (every common joint must be mapped)."""
    if not isinstance(cfg, dict) or "joints" not in cfg:
        raise RetargetError(f"rig {name!r}: no 'joints' map")
    mapping = cfg["joints"] or {}
    unknown = [j for j in mapping if j not in common.skeleton.names]
    if unknown:
        raise RetargetError(f"rig {name!r}: joints map names {unknown} which the common skeleton lacks")
    unmapped = [j for j in common.skeleton.names if j not in mapping]
    if unmapped:
        raise RetargetError(f"rig {name!r}: required common joint(s) {unmapped} are not mapped to any source joint")
    joints = {}
    for joint, entry in mapping.items():
        options = entry if isinstance(entry, list) else [entry]
        joints[joint] = tuple(_source_point(e, name, joint) for e in options)
    rest = {}
    for joint, d in (cfg.get("rest_directions") or {}).items():
        if joint not in common.skeleton.names or len(common.skeleton.children(common.skeleton.index(joint))) != 1:
            raise RetargetError(
                f"rig {name!r}: rest_directions.{joint} must name a common joint with exactly one child"
            )
        rest[joint] = np.asarray(d, dtype=np.float64) / np.linalg.norm(d)
    return Rig(name, joints, tuple(cfg.get("required") or ()), rest)


def load_rig(name: str, common: CommonSkeleton, rigs: dict | None = None, rig_dir: Path = RIG_DIR) -> Rig:
    """The rig called ``name``: from ``rigs`` (the ``retarget.rigs`` params) if given there, else from
    ``conf/rig/<name>.yaml`` — so adding a rig is adding one yaml file."""
    if rigs and name in rigs:
        return rig_from_config(name, rigs[name], common)
    path = Path(rig_dir) / f"{name}.yaml"
    if not path.exists():
        raise RetargetError(f"rig {name!r}: no rig file {path}")
    with open(path) as fh:
        return rig_from_config(name, yaml.safe_load(fh), common)


# ------------------------------------------------------------------------------------- joint mapping


@dataclass(frozen=True)
class BoundMap:
    """A rig map resolved against one clip's skeleton: per common joint, the source joint index and
    the point's offset in that joint's frame (metres)."""

    joint: np.ndarray  # [21] int
    offset: np.ndarray  # [21, 3]


def bind_map(rig: Rig, source: Skeleton, common: CommonSkeleton, clip: str = "") -> BoundMap:
    """Resolve ``rig`` on ``source``; :class:`RetargetError` names the rig, the clip and the missing joint."""
    where = f"rig {rig.name!r}, clip {clip!r}"
    missing = [j for j in rig.required if j not in source.names]
    if missing:
        raise RetargetError(f"{where}: required source joint(s) {missing} not in the clip's skeleton")
    joints, offsets = [], []
    for name in common.skeleton.names:
        point = next((p for p in rig.joints[name] if p.joint in source.names), None)
        if point is None:
            options = " or ".join(p.describe() for p in rig.joints[name])
            raise RetargetError(f"{where}: joint map {name} -> {options} names a joint the rig lacks")
        j = source.index(point.joint)
        if point.end_site:
            if j not in source.end_sites:
                raise RetargetError(f"{where}: joint map {name} -> End Site of {point.joint!r}, which has none")
            offsets.append(source.end_sites[j])
        else:
            offsets.append(np.array(point.offset))
        joints.append(j)
    return BoundMap(np.array(joints), np.array(offsets, dtype=np.float64))


def source_points(global_rot: np.ndarray, global_pos: np.ndarray, bound: BoundMap) -> np.ndarray:
    """Global positions ``[F, 21, 3]`` of the mapped points from source FK ``[F, Js, 4]``, ``[F, Js, 3]``."""
    return global_pos[:, bound.joint] + quat.rotate(global_rot[:, bound.joint], bound.offset)


# ---------------------------------------------------------------------------------- rest compensation


def _unit(v: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), eps)


def procrustes(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotations ``[..., 4]`` best taking directions ``a [..., C, 3]`` onto ``b [..., C, 3]`` (Kabsch)."""
    h = np.einsum("...ci,...cj->...ij", b, a)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(u @ vt))
    u = u.copy()
    u[..., :, -1] *= d[..., None]
    return quat.from_matrix(u @ vt)


def rest_rotations(
    rig: Rig, source: Skeleton, bound: BoundMap, common: CommonSkeleton, clip: str = ""
) -> tuple[np.ndarray, dict[int, np.ndarray]]:
    """Per common joint, the global rotation ``[21, 4]`` its source joint has in the rig's rest pose
    (the pose whose bone directions are the common skeleton's rest directions, or the rig's own
    ``rest_directions``), and for joints with several children the source's unit child directions
    ``[C, 3]`` in that rest pose."""
    zero = quat.identity((1, source.num_joints))
    _, bind_pos = fk(zero, source.offsets[None], source.parents)
    points = source_points(zero, bind_pos, bound)[0]
    sk = common.skeleton
    rest = quat.identity((sk.num_joints,))
    rest_dirs = {}
    for j in range(sk.num_joints):
        kids = sk.children(j)
        if not kids:
            rest[j] = rest[sk.parents[j]]
            continue
        bind_dirs = points[kids] - points[j]
        short = [sk.names[c] for c, d in zip(kids, bind_dirs, strict=True) if np.linalg.norm(d) < 1e-6]
        if short:
            raise RetargetError(
                f"rig {rig.name!r}, clip {clip!r}: bone {sk.names[j]} -> {short} has zero length on the source rig"
            )
        if len(kids) == 1:
            target = rig.rest_directions.get(sk.names[j], sk.offsets[kids[0]])
            rest[j] = quat.between(bind_dirs[0], target)
        else:
            rest[j] = procrustes(_unit(bind_dirs), _unit(sk.offsets[kids]))
            rest_dirs[j] = quat.rotate(rest[j], _unit(bind_dirs))
    return rest, rest_dirs


# -------------------------------------------------------------------------------------------- retarget


@dataclass(frozen=True)
class RetargetSettings:
    """``retarget`` params: contact thresholds and the IK switches (see conf/retarget/default.yaml)."""

    ground_percentile: float = 5.0
    contact_height_m: float = 0.04
    contact_speed_mps: float = 0.35
    ik_legs: bool = True
    ik_arms: bool = True

    @classmethod
    def from_config(cls, cfg: dict) -> RetargetSettings:
        contact = cfg.get("contact", {})
        ik = cfg.get("ik", {})
        return cls(
            ground_percentile=float(cfg.get("ground_percentile", cls.ground_percentile)),
            contact_height_m=float(contact.get("height_m", cls.contact_height_m)),
            contact_speed_mps=float(contact.get("speed_mps", cls.contact_speed_mps)),
            ik_legs=bool(ik.get("legs", True)),
            ik_arms=bool(ik.get("arms", True)),
        )


def _chain_length(points: np.ndarray, ids: list[int]) -> float:
    """Median over frames of the summed segment lengths along ``ids`` in ``points [F, J, 3]``."""
    segments = [np.linalg.norm(points[:, b] - points[:, a], axis=-1) for a, b in zip(ids[:-1], ids[1:], strict=True)]
    return float(np.median(np.sum(segments, axis=0)))


def _rotations(points: np.ndarray, src_rot: np.ndarray, rest: np.ndarray, rest_dirs: dict, sk: Skeleton) -> np.ndarray:
    """Global rotations ``[F, 21, 4]`` of the common joints (step 2 of the module docstring):
    ``G_src · R⁻¹``, or for joints with several children the rotation from the source's rest child
    directions to its current ones."""
    q = quat.mul(src_rot, quat.conjugate(rest)[None])
    for j, dirs in rest_dirs.items():
        kids = sk.children(j)
        cur = _unit(points[:, kids] - points[:, j : j + 1])
        q[:, j] = procrustes(np.broadcast_to(dirs, cur.shape), cur)
    return quat.normalize(q)


def _contact(toe: np.ndarray, fps: float, ground: float, settings: RetargetSettings) -> np.ndarray:
    """Boolean ``[F]``: the toe ``[F, 3]`` is low (above ``ground``) and slow (horizontal speed)."""
    speed = np.linalg.norm(np.gradient(toe[:, [0, 2]], axis=0), axis=-1) * fps
    return (toe[:, 1] - ground < settings.contact_height_m) & (speed < settings.contact_speed_mps)


def _stats(values: np.ndarray) -> tuple[float, float]:
    return (float(np.mean(values)), float(np.max(values))) if values.size else (float("nan"), float("nan"))


def retarget(
    motion: Motion, rig: Rig, common: CommonSkeleton, settings: RetargetSettings | None = None, clip: str = ""
) -> tuple[Motion, dict]:
    """Retarget ``motion`` (any rig, metres) onto the common skeleton.

    Returns the common-skeleton :class:`Motion` (same frames and fps) and a report dict: ``scale``,
    end-effector residuals after IK (``feet_residual_*``, ``hands_residual_*``, metres), toe height
    above the ground during contact for the result and the mapped source (``contact_toe_height_*``,
    ``source_contact_toe_height_*``) and the mean horizontal toe speed during the source's contacts
    (``sliding_mps``, ``source_sliding_mps``).
    """
    settings = settings or RetargetSettings()
    clip = clip or motion.source
    sk = common.skeleton
    idx = {n: sk.index(n) for n in sk.names}
    bound = bind_map(rig, motion.skeleton, common, clip)
    rest, rest_dirs = rest_rotations(rig, motion.skeleton, bound, common, clip)
    src_grot, src_gpos = motion_fk(motion)
    src_rot = src_grot[:, bound.joint]
    points = source_points(src_grot, src_gpos, bound)  # [F, 21, 3]

    # Scale and ground: stance hip height ratio, heights from each rig's toe contact level.
    toes = [idx[leg[3]] for leg in LEGS]
    ankles = [idx[leg[2]] for leg in LEGS]
    src_toe_h = float(np.percentile(points[:, toes, 1], settings.ground_percentile))
    src_ankle_h = float(np.percentile(points[:, ankles, 1], settings.ground_percentile))
    src_leg = np.mean([_chain_length(points, [idx[a], idx[b], idx[c]]) for a, b, c, _ in LEGS])
    scale = (common.leg_length + common.ankle_height_m - common.toe_height_m) / (src_leg + src_ankle_h - src_toe_h)
    mapped = points * scale
    mapped[..., 1] = (points[..., 1] - src_toe_h) * scale + common.toe_height_m

    g_rot = _rotations(points, src_rot, rest, rest_dirs, sk)
    root_pos = mapped[:, 0]

    def positions(rot):
        local = np.broadcast_to(sk.offsets, rot.shape[:2] + (3,)).copy()
        local[:, 0] = root_pos
        local_rot = _local(rot, sk.parents)
        return fk(local_rot, local, sk.parents)[1]

    pos = positions(g_rot)
    foot_targets, hand_targets = [], []
    for hip, knee, ankle, toe in LEGS:
        h, k, a, t = idx[hip], idx[knee], idx[ankle], idx[toe]
        toe_target = mapped[:, t]
        ankle_target = toe_target - quat.rotate(g_rot[:, a], sk.offsets[t])
        foot_targets.append((t, toe_target))
        if settings.ik_legs:
            g_rot[:, h], g_rot[:, k], _ = two_bone(
                pos[:, h],
                pos[:, k],
                pos[:, a],
                ankle_target,
                g_rot[:, h],
                g_rot[:, k],
                quat.rotate(g_rot[:, h], np.array([0.0, 0.0, 1.0])),
            )
    for arm, fore, hand in ARMS:
        s, e, w = idx[arm], idx[fore], idx[hand]
        src_arm = _chain_length(points, [s, e, w])
        tgt_arm = np.linalg.norm(sk.offsets[e]) + np.linalg.norm(sk.offsets[w])
        hand_target = pos[:, s] + (points[:, w] - points[:, s]) * (tgt_arm / src_arm)
        hand_targets.append((w, hand_target))
        if settings.ik_arms:
            g_rot[:, s], g_rot[:, e], _ = two_bone(
                pos[:, s],
                pos[:, e],
                pos[:, w],
                hand_target,
                g_rot[:, s],
                g_rot[:, e],
                quat.rotate(g_rot[:, s], np.array([0.0, 0.0, -1.0])),
            )
    local_rot = quat.unroll(_local(g_rot, sk.parents))
    local_pos = np.broadcast_to(sk.offsets, local_rot.shape[:2] + (3,)).copy()
    local_pos[:, 0] = root_pos
    out = Motion(sk, local_rot, local_pos, motion.fps, motion.source)
    final = fk(local_rot, local_pos, sk.parents)[1]

    report = {"scale": float(scale), "frames": motion.num_frames}
    report.update(_residuals(final, mapped, foot_targets, hand_targets, toes, motion.fps, common, settings))
    return out, report


def _local(global_rot: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Local rotations ``[F, J, 4]`` from global ones."""
    local = global_rot.copy()
    local[:, 1:] = quat.mul(quat.conjugate(global_rot[:, parents[1:]]), global_rot[:, 1:])
    return quat.normalize(local)


def _residuals(final, mapped, foot_targets, hand_targets, toes, fps, common: CommonSkeleton, settings) -> dict:
    feet = np.concatenate([np.linalg.norm(final[:, j] - t, axis=-1) for j, t in foot_targets])
    hands = np.concatenate([np.linalg.norm(final[:, j] - t, axis=-1) for j, t in hand_targets])
    heights, src_heights, slide, src_slide = [], [], [], []
    for t in toes:
        contact = _contact(mapped[:, t], fps, common.toe_height_m, settings)
        heights.append(final[contact, t, 1])
        src_heights.append(mapped[contact, t, 1])
        for store, traj in ((slide, final[:, t]), (src_slide, mapped[:, t])):
            speed = np.linalg.norm(np.gradient(traj[:, [0, 2]], axis=0), axis=-1) * fps
            store.append(speed[contact])
    report = {}
    for key, values in (
        ("feet_residual", feet),
        ("hands_residual", hands),
        ("contact_toe_height", np.concatenate(heights)),
        ("source_contact_toe_height", np.concatenate(src_heights)),
    ):
        report[f"{key}_mean_m"], report[f"{key}_max_m"] = _stats(values)
    report["contact_frames"] = int(sum(h.size for h in heights))
    report["sliding_mps"] = _stats(np.concatenate(slide))[0]
    report["source_sliding_mps"] = _stats(np.concatenate(src_slide))[0]
    return report
