"""Retarget a motion from any mapped rig onto the common 21-joint skeleton.

The method, per clip:

1. **Joint map** (``conf/rig/<rig>.yaml``): each common joint names a source *point* — a source joint,
   a source joint's End Site, or a fixed offset in a source joint's frame (for rigs without fingers) —
   and the source joint whose rotation drives it. Alternatives may be listed; the first one present in
   the clip's skeleton is used.
2. **Rest-pose compensation.** In the bind pose (all local rotations identity) every global rotation is
   the identity, so bind bone directions come straight from the offsets. Per common joint we compute
   once its source joint's *rest* global rotation ``R_j``: the rotation that turns the bind bone
   direction(s) onto the rig's rest direction(s) — the common skeleton's, unless the rig file gives
   ``rest_directions`` (Bandai: its ankle→ball bone points further down with the foot flat; its hips'
   and chest's children sit elsewhere than the bind pose says). A frame's rotation is taken relative to
   that rest and applied to the common rest (the identity): ``Q_j(t) = G_src(t) · R_j⁻¹``, then swung
   so the bone follows the source bone's direction (opened by the rest-angle difference where the rig's
   rest differs). Joints with several children (hips, chest) take the Procrustes rotation from the
   rig's rest layout of the children to their current one; the children's offsets keep the common
   length and swing with the source's deviation from that layout, which keeps what in-between source
   joints (CMU's LowerBack, Neck, clavicles) do.

   A rig whose bind is no pose (``bind_pose: none``, e.g. every bone along its local +Y) gives nothing
   from its bind: each bone below a single-child joint follows the source bone's world direction
   (turned from its parent's frame by the least rotation), the hips' and chest's children take the
   common layout (or the ``rest_directions`` given) and follow the source's directions, and the pelvis
   point is rebuilt from the hip joints and the spine (:func:`pelvis_point`), so a root on the
   hip-joint line or anywhere else gives the same body. A file whose up axis is not Y (``up_axis: z``,
   or ``auto`` per file: :func:`detect_up`) is turned to Y-up as a whole first.
3. **Scale.** Bone lengths are the common skeleton's. The source is mapped into the target's space by
   one uniform factor ``s`` = stance hip height ratio (leg chain + ankle height above the ball of the
   foot), heights taken from each clip's toe contact level (:func:`map_to_target`).
   The body is placed so that its hip joints' midpoint is the source's (mapped) one.
4. **IK.** Analytic two-bone IK brings each ball of the foot (ToeBase) to the source's mapped ball
   position (with the foot's transferred orientation), lowering the hips where that is out of reach,
   and each wrist to the source's wrist relative to the shoulder, scaled by the arm-length ratio.

Per clip a report gives end-effector residuals and toe height / sliding during contact.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from walkvae.errors import WalkvaeError
from walkvae.motion import quat
from walkvae.motion.fk import fk, motion_fk
from walkvae.motion.ik import two_bone
from walkvae.motion.skeleton import Motion, Skeleton, skeleton_from_config
from walkvae.sections import strict_section

RIG_DIR = Path(__file__).resolve().parents[3] / "conf" / "rig"

LEGS = (("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"), ("RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"))
ARMS = (("LeftArm", "LeftForeArm", "LeftHand"), ("RightArm", "RightForeArm", "RightHand"))


class RetargetError(WalkvaeError, ValueError):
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
        lengths = np.linalg.norm(self.skeleton.offsets, axis=-1)
        return float(
            np.mean([lengths[self.skeleton.index(k)] + lengths[self.skeleton.index(a)] for _, k, a, _ in LEGS])
        )


def common_skeleton(cfg: dict) -> CommonSkeleton:
    """Build the common skeleton from the ``skeleton`` config section (``conf/skeleton/common21.yaml``)."""
    try:
        skeleton = skeleton_from_config(cfg)
    except ValueError as err:
        raise RetargetError(f"skeleton config: {err}") from None
    try:
        ground = cfg["ground"]
        toe, ankle = float(ground["toe_height_m"]), float(ground["ankle_height_m"])
    except (KeyError, TypeError, ValueError) as err:
        raise RetargetError(
            f"skeleton config: missing or bad key ({err}); expected ground.toe_height_m and ground.ankle_height_m"
        ) from None
    return CommonSkeleton(skeleton, toe, ankle)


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
    rest_directions   common joint -> unit direction of the bone *ending* at it (parent -> joint) in this
                      rig's rest pose (global, Y up, facing +Z), where it differs from the common
                      skeleton's rest direction or the rig's bind layout
    up_axis           ``y`` (when left out, :data:`RIG_OPTIONAL`), ``z`` (every file is Z-up) or ``auto``
                      (per file: the axis along which the head is above the feet); a clip that is not
                      Y-up is turned to Y-up
    bind_pose         ``rest`` (when left out: the bind pose, all rotations zero, is a pose, and the rest
                      layouts of the hips' and chest's children come from it) or ``none`` (the bind is
                      no pose, e.g. every bone along its local +Y: nothing is taken from it; every
                      common bone follows the source bone's world direction, the hips and chest
                      children keep the common layout, and the pelvis point is rebuilt from the hip
                      joints and the spine, so where the rig puts its root does not matter)
    """

    name: str
    joints: dict[str, tuple[SourcePoint, ...]]
    required: tuple[str, ...]
    rest_directions: dict[str, np.ndarray]
    up_axis: str
    bind_pose: str


#: What a rig map may leave out, and what leaving it out means (see :class:`Rig`): no source joints
#: required beyond the mapped ones, no rest directions other than the bind's, Y up, the bind a pose. A rig
#: map has no other keys; ``joints`` it must have.
RIG_OPTIONAL = {"required": [], "rest_directions": {}, "up_axis": "y", "bind_pose": "rest"}


#: A ``{joint: J}`` source point without ``offset_m`` is J itself.
SOURCE_POINT_OPTIONAL = {"offset_m": (0.0, 0.0, 0.0)}


def _source_point(entry, rig: str, joint: str) -> SourcePoint:
    if isinstance(entry, str):
        return SourcePoint(entry)
    if isinstance(entry, dict) and "end_site" in entry:
        return SourcePoint(str(entry["end_site"]), end_site=True)
    if isinstance(entry, dict) and "joint" in entry:
        point = strict_section(entry, ("joint",), f"retarget.rigs.{rig}.joints.{joint}", SOURCE_POINT_OPTIONAL)
        offset = tuple(float(v) for v in point["offset_m"])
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
    cfg = strict_section(cfg, ("joints",), f"retarget.rigs.{name}", RIG_OPTIONAL)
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
    for joint, d in (cfg["rest_directions"] or {}).items():
        if joint not in common.skeleton.names or joint == common.skeleton.names[0]:
            raise RetargetError(f"rig {name!r}: rest_directions.{joint} must name a non-root common joint")
        d = np.asarray(d, dtype=np.float64)
        if d.shape != (3,) or np.linalg.norm(d) < 1e-9:
            raise RetargetError(f"rig {name!r}: rest_directions.{joint} must be a non-zero [x, y, z]")
        rest[joint] = d / np.linalg.norm(d)
    up_axis = str(cfg["up_axis"]).lower()
    if up_axis not in UP_AXES:
        raise RetargetError(f"rig {name!r}: up_axis must be one of {', '.join(UP_AXES)}, got {cfg['up_axis']!r}")
    bind_pose = str(cfg["bind_pose"]).lower()
    if bind_pose not in BIND_POSES:
        raise RetargetError(f"rig {name!r}: bind_pose must be one of {', '.join(BIND_POSES)}, got {cfg['bind_pose']!r}")
    return Rig(name, joints, tuple(cfg["required"] or ()), rest, up_axis, bind_pose)


UP_AXES = ("y", "z", "auto")
BIND_POSES = ("rest", "none")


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


def bind_points(source: Skeleton, rig: Rig, common: CommonSkeleton) -> dict[str, np.ndarray]:
    """The mapped points of ``rig`` on ``source`` in its bind pose (all rotations identity; file units,
    except that ``offset_m`` points are added as they are): common joint -> position ``[3]``."""
    zero = quat.identity((1, source.num_joints))
    _, pos = fk(zero, source.offsets[None], source.parents)
    points = source_points(zero, pos, bind_map(rig, source, common))[0]
    return dict(zip(common.skeleton.names, points, strict=True))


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


@dataclass(frozen=True)
class RestPose:
    """A rig's rest pose on one clip's skeleton, as the retarget needs it.

    rotations  per common joint, the global rotation ``[21, 4]`` of its source joint in the rig's rest
    layouts    per joint with several children, the unit rest directions ``[C, 3]`` of those children
               (in the common rest frame): where the rig's hips / chest put them
    widen      per joint whose bone to its child has a rig-specific rest direction, how much wider
               (radians) the angle between its parent bone and that bone is in the common rest
               (in the plane of the two bones: a bind pose's joint frames need not mean anything)
    """

    rotations: np.ndarray
    layouts: dict[int, np.ndarray]
    widen: dict[int, float]
    from_positions: bool = False


def rest_pose(rig: Rig, source: Skeleton, bound: BoundMap, common: CommonSkeleton, clip: str = "") -> RestPose:
    """The rig's rest pose: the pose whose bone directions are the common skeleton's, except where the
    rig file gives ``rest_directions``.

    In the bind pose (all local rotations identity) every global rotation is the identity, so a source
    joint's rest rotation is the shortest arc from its bind bone direction to its rest direction (one
    child), the Procrustes fit of its children's bind directions to the common rest ones (several; the
    layout of the children is the bind layout unless the rig file gives it), or its parent's (none).
    """
    zero = quat.identity((1, source.num_joints))
    _, bind_pos = fk(zero, source.offsets[None], source.parents)
    points = source_points(zero, bind_pos, bound)[0]
    sk = common.skeleton
    given = {sk.index(n): d for n, d in rig.rest_directions.items()}
    no_bind = rig.bind_pose == "none"
    rotations = quat.identity((sk.num_joints,))
    layouts, widen = {}, {}
    for j in range(sk.num_joints):
        kids = sk.children(j)
        if not kids:
            rotations[j] = rotations[sk.parents[j]]
            continue
        bind_dirs = points[kids] - points[j]
        short = [sk.names[c] for c, d in zip(kids, bind_dirs, strict=True) if np.linalg.norm(d) < 1e-6]
        if short:
            names = [source.names[bound.joint[sk.index(c)]] for c in short]
            raise RetargetError(
                f"rig {rig.name!r}, clip {clip!r}: bone {sk.names[j]} -> {', '.join(short)} has zero length on the "
                f"source rig: joints.{short[0]} -> {names[0]!r} sits where joints.{sk.names[j]} -> "
                f"{source.names[bound.joint[j]]!r} does (a joint mapped to its parent, or to a zero-length "
                "in-between joint?)"
            )
        if len(kids) == 1:
            rest_dir = given.get(kids[0], _unit(sk.offsets[kids[0]]))
            rotations[j] = quat.between(bind_dirs[0], rest_dir)
            if kids[0] in given and j > 0:
                common_bones = (_unit(sk.offsets[j]), _unit(sk.offsets[kids[0]]))
                widen[j] = bend_difference(common_bones, (given.get(j, common_bones[0]), rest_dir))
        elif no_bind:
            layouts[j] = np.array([given.get(c, d) for c, d in zip(kids, _unit(sk.offsets[kids]), strict=True)])
        else:
            rotations[j] = procrustes(_unit(bind_dirs), _unit(sk.offsets[kids]))
            layout = quat.rotate(rotations[j], _unit(bind_dirs))
            layouts[j] = np.array([given.get(c, d) for c, d in zip(kids, layout, strict=True)])
    return RestPose(rotations, layouts, widen, from_positions=no_bind)


def bend_difference(common_bones: tuple[np.ndarray, np.ndarray], rig_bones: tuple[np.ndarray, np.ndarray]) -> float:
    """How much wider (radians) the angle between a parent bone and its child bone is in the common rest
    than in the rig's rest, each given as unit ``(parent bone, bone)`` directions.

    Signed by side: the rig's bone bends away from its parent towards one side; where the common bone
    bends to the other side of its parent (a head tilted forward on the rig, back on the common
    skeleton), the common angle counts as negative, so the correction swings the bone across its parent
    instead of opening it further on the rig's side.
    """
    (p_c, c), (p_r, r) = common_bones, rig_bones
    angle_c = float(np.arccos(np.clip(p_c @ c, -1.0, 1.0)))
    angle_r = float(np.arccos(np.clip(p_r @ r, -1.0, 1.0)))
    side_c, side_r = c - (c @ p_c) * p_c, r - (r @ p_r) * p_r
    if min(np.linalg.norm(side_c), np.linalg.norm(side_r)) > 1e-6 and side_c @ side_r < 0:
        angle_c = -angle_c
    return angle_c - angle_r


# -------------------------------------------------------------------------------------------- retarget


@dataclass(frozen=True)
class RetargetSettings:
    """``retarget`` params: contact thresholds and the IK switches (see conf/retarget/default.yaml)."""

    ground_percentile: float
    contact_height_m: float
    contact_speed_mps: float
    ik_legs: bool
    ik_arms: bool
    lower_root: bool
    root_smooth_s: float

    @classmethod
    def from_config(cls, cfg: dict) -> RetargetSettings:
        """From the whole ``retarget`` section (its other keys are the stage's, the rigs' and the checks')."""
        cfg = strict_section(cfg, RETARGET_KEYS, "retarget")
        contact = strict_section(cfg["contact"], ("height_m", "speed_mps"), "retarget.contact")
        ik = strict_section(cfg["ik"], ("legs", "arms", "lower_root", "root_smooth_s"), "retarget.ik")
        return cls(
            ground_percentile=float(cfg["ground_percentile"]),
            contact_height_m=float(contact["height_m"]),
            contact_speed_mps=float(contact["speed_mps"]),
            ik_legs=bool(ik["legs"]),
            ik_arms=bool(ik["arms"]),
            lower_root=bool(ik["lower_root"]),
            root_smooth_s=float(ik["root_smooth_s"]),
        )


#: The keys of ``retarget`` (conf/retarget/default.yaml): the stage's folders and report, the rig maps, the
#: settings of :class:`RetargetSettings`, the rig checks' ranges and the stage's figure.
RETARGET_KEYS = ("rigs", "in_dir", "out_dir", "report", "rig_dir", "ground_percentile", "contact", "ik", "checks",
                 "plot")  # fmt: skip


def _chain_length(points: np.ndarray, ids: list[int]) -> float:
    """Median over frames of the summed segment lengths along ``ids`` in ``points [F, J, 3]``."""
    segments = [np.linalg.norm(points[:, b] - points[:, a], axis=-1) for a, b in zip(ids[:-1], ids[1:], strict=True)]
    return float(np.median(np.sum(segments, axis=0)))


def rest_relative(src_rot: np.ndarray, rest: RestPose) -> np.ndarray:
    """Each mapped source joint's global rotation ``[F, 21, 4]`` relative to the rig's rest, applied to
    the common rest (identity): ``G_src · R⁻¹``."""
    return quat.normalize(quat.mul(src_rot, quat.conjugate(rest.rotations)[None]))


def transferred_bones(points: np.ndarray, rest: RestPose, sk: Skeleton) -> np.ndarray:
    """The source's bone vectors ``[F, 21, 3]`` (parent point -> point; zero at the root), each bone below
    a joint in ``rest.widen`` opened by that angle in the plane of its parent bone and itself (the rig's
    rest bend taken out). These are the directions the common bones take, and the arm chains the hands
    are placed along."""
    bones = np.zeros_like(points)
    bones[:, 1:] = points[:, 1:] - points[:, sk.parents[1:]]
    for j, angle in rest.widen.items():
        child = sk.children(j)[0]
        axis = _unit(np.cross(bones[:, j], bones[:, child]))
        bones[:, child] = quat.rotate(quat.from_axis_angle(axis, np.full(len(points), angle)), bones[:, child])
    return bones


def _rotations(points: np.ndarray, bones: np.ndarray, relative: np.ndarray, rest: RestPose, sk: Skeleton) -> np.ndarray:
    """Global rotations ``[F, 21, 4]`` of the common joints.

    Each starts as its source joint's rotation relative to the rig's rest (``relative``), or, for a rig
    without a bind pose (``rest.from_positions``), as its parent's. A joint with
    one child then swings so its bone points along the transferred source bone (``bones``, which also
    absorbs folded-away source joints, e.g. CMU's LeftFingerBase). A joint with several children (hips,
    chest) takes the Procrustes rotation from its rest layout of children to the source's current one.
    """
    q = relative.copy()
    for j in range(sk.num_joints):
        kids = sk.children(j)
        if rest.from_positions and j > 0:
            q[:, j] = q[:, sk.parents[j]]  # no bind to take a twist from: the least turn from the parent
        if len(kids) == 1:
            q[:, j] = quat.mul(quat.between(quat.rotate(q[:, j], sk.offsets[kids[0]]), bones[:, kids[0]]), q[:, j])
        elif len(kids) > 1:
            current = _unit(points[:, kids] - points[:, j : j + 1])
            q[:, j] = procrustes(np.broadcast_to(rest.layouts[j], current.shape), current)
    return quat.normalize(q)


def _child_offsets(points: np.ndarray, rot: np.ndarray, rest: RestPose, sk: Skeleton) -> np.ndarray:
    """Local translations ``[F, 21, 3]``: the rest offsets, except below joints with several children.

    Those children (hips, shoulders, neck) may hang on source joints the common skeleton folds away
    (CMU's LowerBack, Neck and clavicles, Bandai's Shoulder_L/R), which move them relative to their
    parent: each such offset keeps its common length and turns, in the parent's frame, by the swing of
    the source's child direction away from its rest layout (none for a rigidly attached child).
    """
    local = np.broadcast_to(sk.offsets, points.shape[:2] + (3,)).copy()
    for j, layout in rest.layouts.items():
        for c, rest_dir in zip(sk.children(j), layout, strict=True):
            current = quat.rotate(quat.conjugate(rot[:, j]), points[:, c] - points[:, j])
            local[:, c] = quat.rotate(quat.between(np.broadcast_to(rest_dir, current.shape), current), sk.offsets[c])
    return local


def _contact(toe: np.ndarray, fps: float, ground: float, settings: RetargetSettings) -> np.ndarray:
    """Boolean ``[F]``: the toe ``[F, 3]`` is low (above ``ground``) and slow (horizontal speed)."""
    speed = np.linalg.norm(np.gradient(toe[:, [0, 2]], axis=0), axis=-1) * fps
    return (toe[:, 1] - ground < settings.contact_height_m) & (speed < settings.contact_speed_mps)


def _stats(values: np.ndarray) -> tuple[float, float]:
    return (float(np.mean(values)), float(np.max(values))) if values.size else (float("nan"), float("nan"))


def map_to_target(points: np.ndarray, common: CommonSkeleton, settings: RetargetSettings) -> tuple[np.ndarray, float]:
    """The source points ``[F, 21, 3]`` in the target's space, and the scale ``s``.

    ``s`` is the ratio of stance hip heights (leg chain + ankle height above the ball of the foot);
    heights are measured from the clip's toe contact level (a low percentile of the toes' heights),
    which lands on the common skeleton's flat-foot toe height, so the ground is ``y = 0``.
    """
    idx = common.skeleton.index
    toe_h = float(np.percentile(points[:, [idx(leg[3]) for leg in LEGS], 1], settings.ground_percentile))
    ankle_h = float(np.percentile(points[:, [idx(leg[2]) for leg in LEGS], 1], settings.ground_percentile))
    leg = np.mean([_chain_length(points, [idx(a), idx(b), idx(c)]) for a, b, c, _ in LEGS])
    scale = (common.leg_length + common.ankle_height_m - common.toe_height_m) / (leg + ankle_h - toe_h)
    mapped = points * scale
    mapped[..., 1] = (points[..., 1] - toe_h) * scale + common.toe_height_m
    return mapped, float(scale)


def _leg_ik(g_rot, pos, mapped, sk: Skeleton, settings: RetargetSettings, fps: float):
    """Two-bone IK of both legs (in place on ``g_rot``): each ball of the foot onto its mapped source
    position, the foot keeping its transferred orientation. Lowers the root first where a target is out
    of reach (smoothed over ``settings.root_smooth_s``). Returns the root drop ``[F]`` and the
    ``(toe joint, target [F, 3])`` pairs."""
    idx = sk.index
    ankle_targets = {
        leg: mapped[:, idx(leg[3])] - quat.rotate(g_rot[:, idx(leg[2])], sk.offsets[idx(leg[3])]) for leg in LEGS
    }
    drop = np.zeros(len(pos))
    if settings.ik_legs and settings.lower_root:
        drop = smooth_envelope(root_drop(pos, ankle_targets, sk), settings.root_smooth_s * fps)
    pos[..., 1] -= drop[:, None]
    for leg, target in ankle_targets.items():
        h, k, a = idx(leg[0]), idx(leg[1]), idx(leg[2])
        if settings.ik_legs:
            forward = quat.rotate(g_rot[:, h], np.array([0.0, 0.0, 1.0]))  # knees bend forward
            g_rot[:, h], g_rot[:, k], _ = two_bone(
                pos[:, h], pos[:, k], pos[:, a], target, g_rot[:, h], g_rot[:, k], forward
            )
    return drop, [(idx(leg[3]), mapped[:, idx(leg[3])]) for leg in LEGS]


def _arm_ik(g_rot, pos, points, bones, sk: Skeleton, settings: RetargetSettings):
    """Two-bone IK of both arms (in place on ``g_rot``): each wrist onto the end of the source's
    transferred arm chain (upper arm + forearm of ``bones``, so a rig's bent-elbow rest is taken out)
    from the shoulder, scaled by the arm-length ratio. Returns the ``(wrist joint, target [F, 3])`` pairs."""
    targets = []
    for arm, fore, hand in ARMS:
        s, e, w = sk.index(arm), sk.index(fore), sk.index(hand)
        ratio = (np.linalg.norm(sk.offsets[e]) + np.linalg.norm(sk.offsets[w])) / _chain_length(points, [s, e, w])
        target = pos[:, s] + (bones[:, e] + bones[:, w]) * ratio
        targets.append((w, target))
        if settings.ik_arms:
            back = quat.rotate(g_rot[:, s], np.array([0.0, 0.0, -1.0]))  # elbows bend backward
            g_rot[:, s], g_rot[:, e], _ = two_bone(
                pos[:, s], pos[:, e], pos[:, w], target, g_rot[:, s], g_rot[:, e], back
            )
    return targets


@dataclass(frozen=True)
class RetargetTrace:
    """One clip's retarget with the arrays the rig checks (``walkvae.motion.rig_check``) read.

    motion   the common-skeleton :class:`Motion`
    report   the report dict of :func:`retarget`
    bound    the rig map resolved on the clip's skeleton
    rest     the rig's rest pose
    points   the source's mapped points ``[F, 21, 3]`` (metres, source space)
    mapped   the same in the target's space (scaled, ground at ``y = 0``)
    bones    the transferred source bone vectors ``[F, 21, 3]`` (rest bends taken out)
    final    the result's global joint positions ``[F, 21, 3]``
    rotations  the result's global joint rotations ``[F, 21, 4]``
    bind     the source's mapped points in its bind pose ``[21, 3]`` (source space, turned to Y-up
             where the rig's ``up_axis`` turned the clip)
    rig      the rig map used
    """

    motion: Motion
    report: dict
    bound: BoundMap
    rest: RestPose
    points: np.ndarray
    mapped: np.ndarray
    bones: np.ndarray
    final: np.ndarray
    rotations: np.ndarray
    bind: np.ndarray | None = None
    rig: Rig | None = None


def retarget(
    motion: Motion, rig: Rig, common: CommonSkeleton, settings: RetargetSettings, clip: str = ""
) -> tuple[Motion, dict]:
    """Retarget ``motion`` (any rig, metres) onto the common skeleton.

    Returns the common-skeleton :class:`Motion` (same frames and fps) and a report dict: ``scale``,
    ``root_drop_max_m``, end-effector residuals after IK (``feet_residual_*`` for the balls of the feet,
    ``hands_residual_*`` for the wrists, metres), toe height above the ground during contact for the
    result and the mapped source (``contact_toe_height_*``, ``source_contact_toe_height_*``) and the
    mean horizontal toe speed during the source's contacts (``sliding_mps``, ``source_sliding_mps``).
    """
    trace = retarget_trace(motion, rig, common, settings, clip)
    return trace.motion, trace.report


def retarget_trace(
    motion: Motion, rig: Rig, common: CommonSkeleton, settings: RetargetSettings, clip: str = ""
) -> RetargetTrace:
    """:func:`retarget`, keeping the intermediate arrays (:class:`RetargetTrace`)."""
    clip = clip or motion.source
    sk = common.skeleton
    bound = bind_map(rig, motion.skeleton, common, clip)
    src_grot, src_gpos = motion_fk(motion)
    points = source_points(src_grot, src_gpos, bound)  # [F, 21, 3]
    up = detect_up(points, sk)
    turn = {"y": None, "z": quat.between(np.array([0.0, 0.0, 1.0]), Y_UP), "auto": quat.between(up, Y_UP)}[rig.up_axis]
    if turn is not None and not np.allclose(quat.rotate(turn, Y_UP), Y_UP, atol=1e-9):
        motion = rotate_whole(motion, turn)
        bound = BoundMap(bound.joint, quat.rotate(turn, bound.offset))
        src_grot, src_gpos = motion_fk(motion)
        points = source_points(src_grot, src_gpos, bound)
    rest = rest_pose(rig, motion.skeleton, bound, common, clip)
    if rig.bind_pose == "none":
        points[:, 0] = pelvis_point(points, sk)
    mapped, scale = map_to_target(points, common, settings)

    relative = rest_relative(src_grot[:, bound.joint], rest)
    bones = transferred_bones(points, rest, sk)
    g_rot = _rotations(points, bones, relative, rest, sk)
    local_pos = _child_offsets(points, g_rot, rest, sk)
    local_pos[:, 0] = mapped[:, 0]
    pos = fk(_local(g_rot, sk.parents), local_pos, sk.parents)[1]
    # Anchor the body at the hip joints, not the pelvis root: rigs place the root differently above
    # the hip joints (Bandai 2 cm, CMU 10 cm), and the legs hang from the hip joints.
    hips = [sk.index(leg[0]) for leg in LEGS]
    shift = mapped[:, hips].mean(axis=1) - pos[:, hips].mean(axis=1)
    local_pos[:, 0] += shift
    pos += shift[:, None]
    lift = knee_bend_lift(pos, mapped, g_rot, bones, rest, sk, settings.root_smooth_s * motion.fps)
    local_pos[:, 0, 1] += lift
    pos[..., 1] += lift[:, None]
    drop, foot_targets = _leg_ik(g_rot, pos, mapped, sk, settings, motion.fps)
    local_pos[:, 0, 1] -= drop
    hand_targets = _arm_ik(g_rot, pos, points, bones, sk, settings)

    local_rot = quat.unroll(_local(g_rot, sk.parents))
    out = Motion(sk, local_rot, local_pos, motion.fps, motion.source)
    final = fk(local_rot, local_pos, sk.parents)[1]
    report = {"scale": scale, "frames": motion.num_frames, "root_drop_max_m": float(drop.max()),
              "file_up_axis": axis_name(up)}  # fmt: skip
    toes = [j for j, _ in foot_targets]
    report.update(_residuals(final, mapped, foot_targets, hand_targets, toes, motion.fps, common, settings))
    zero = quat.identity((1, motion.skeleton.num_joints))
    bind = source_points(zero, fk(zero, motion.skeleton.offsets[None], motion.skeleton.parents)[1], bound)[0]
    return RetargetTrace(out, report, bound, rest, points, mapped, bones, final, quat.normalize(g_rot), bind, rig)




Y_UP = np.array([0.0, 1.0, 0.0])


def detect_up(points: np.ndarray, sk: Skeleton) -> np.ndarray:
    """The file's up axis ``[3]`` (a signed unit axis): the one along which the head is furthest above
    the feet on average over the clip's mapped points ``[F, 21, 3]``."""
    feet = [sk.index(leg[2]) for leg in LEGS]
    v = np.mean(points[:, sk.index("Head")] - points[:, feet].mean(axis=1), axis=0)
    axis = np.zeros(3)
    k = int(np.argmax(np.abs(v)))
    axis[k] = 1.0 if v[k] >= 0 else -1.0
    return axis


def axis_name(axis: np.ndarray) -> str:
    k = int(np.argmax(np.abs(axis)))
    return ("+" if axis[k] > 0 else "-") + "xyz"[k]


def rotate_whole(motion: Motion, w: np.ndarray) -> Motion:
    """``motion`` with its whole world turned by ``w`` (offsets, End Sites and root motion rotated, each
    joint's frame conjugated), so every joint's world position becomes ``w · p``."""
    sk = motion.skeleton
    skeleton = Skeleton(sk.names, sk.parents, quat.rotate(w, sk.offsets), sk.channels,
                        {j: quat.rotate(w, o) for j, o in sk.end_sites.items()})  # fmt: skip
    rot = quat.normalize(quat.mul(quat.mul(w, motion.rotations), quat.conjugate(w)))
    return Motion(skeleton, rot, quat.rotate(w, motion.positions), motion.fps, motion.source)


def pelvis_point(points: np.ndarray, sk: Skeleton) -> np.ndarray:
    """The pelvis (root) point ``[F, 3]`` rebuilt from the source's hip joints and lowest spine joint:
    where the common skeleton's Hips sits relative to its own hip joints and spine, in the frame of
    the hip line (left minus right) and the hips' midpoint -> spine direction, scaled by the hip
    width. For rigs whose root sits elsewhere (on the hip-joint line, on the ground) or whose bind
    gives no layout of the hips' children."""
    left, right, spine = sk.index(LEGS[0][0]), sk.index(LEGS[1][0]), sk.index("Spine")

    def frame(p):
        mid = 0.5 * (p[..., left, :] + p[..., right, :])
        across = p[..., left, :] - p[..., right, :]
        x = _unit(across)
        up = p[..., spine, :] - mid
        y = _unit(up - np.sum(up * x, axis=-1, keepdims=True) * x)
        return mid, np.linalg.norm(across, axis=-1), x, y, np.cross(x, y)

    zero = quat.identity((1, sk.num_joints))
    rest = fk(zero, sk.offsets[None], sk.parents)[1][0]
    mid_c, width_c, x_c, y_c, z_c = frame(rest)
    hips = rest[0] - mid_c
    coef = np.array([hips @ x_c, hips @ y_c, hips @ z_c]) / width_c
    mid, width, x, y, z = frame(points)
    w = np.median(width)
    return mid + w * (coef[0] * x + coef[1] * y + coef[2] * z)


def knee_bend_lift(pos, mapped, g_rot, bones, rest: RestPose, sk: Skeleton, sigma: float) -> np.ndarray:
    """How far ``[F]`` (m) to raise the root, for a rig whose rest pose bends the knee (a
    ``rest_directions`` entry for the shin, e.g. the Daz-style rig's 7.7°): the stance leg's
    hip-to-ankle distance becomes that of its transferred thigh and shin (common lengths, the rest bend
    taken out), so the leg IK bends the knee as the source does less its rest bend instead of as far
    as the source's hip height asks. The stance leg is the one whose ball of the foot is lower; the
    lift is smoothed by a Gaussian of ``sigma`` frames. Zero for rigs without such an entry."""
    idx = sk.index
    if not all(idx(leg[1]) in rest.widen for leg in LEGS):
        return np.zeros(len(pos))
    lifts = []
    for hip, knee, ankle, toe in LEGS:
        h, k, a, t = idx(hip), idx(knee), idx(ankle), idx(toe)
        target = mapped[:, t] - quat.rotate(g_rot[:, a], sk.offsets[t])
        chain = np.linalg.norm(sk.offsets[k]) * _unit(bones[:, k]) + np.linalg.norm(sk.offsets[a]) * _unit(bones[:, a])
        reach = np.sum(chain**2, axis=-1)
        v = pos[:, h] - target
        horizontal = v[:, 0] ** 2 + v[:, 2] ** 2
        lifts.append(np.where(reach > horizontal, np.sqrt(np.maximum(reach - horizontal, 0.0)) - v[:, 1], 0.0))
    left_lower = mapped[:, idx(LEGS[0][3]), 1] < mapped[:, idx(LEGS[1][3]), 1]
    lift = np.where(left_lower, lifts[0], lifts[1])
    if sigma <= 0:
        return lift
    from scipy.ndimage import gaussian_filter1d

    return gaussian_filter1d(lift, sigma, mode="nearest")


def smooth_envelope(x: np.ndarray, sigma: float) -> np.ndarray:
    """A smooth curve ``[F]`` at or (nearly) above ``x``: a running maximum over ±2σ frames, then a
    Gaussian of σ frames (σ ≤ 0: ``x`` itself)."""
    if sigma <= 0 or not np.any(x):
        return x
    from scipy.ndimage import gaussian_filter1d, maximum_filter1d

    return gaussian_filter1d(maximum_filter1d(x, size=int(4 * sigma) + 1, mode="nearest"), sigma, mode="nearest")


def root_drop(pos: np.ndarray, ankle_targets: dict, sk: Skeleton, reach: float = 0.999) -> np.ndarray:
    """Per frame, how far ``[F]`` (m) to lower the root so that both ankle targets are within
    ``reach`` × leg length of their hips (0 where they already are)."""
    drop = np.zeros(len(pos))
    for (hip, knee, ankle, _), target in ankle_targets.items():
        length = reach * (np.linalg.norm(sk.offsets[sk.index(knee)]) + np.linalg.norm(sk.offsets[sk.index(ankle)]))
        v = target - pos[:, sk.index(hip)]
        disc = v[:, 1] ** 2 - np.sum(v**2, axis=-1) + length**2
        need = np.where(disc >= 0, -v[:, 1] - np.sqrt(np.maximum(disc, 0.0)), -v[:, 1])
        drop = np.maximum(drop, np.where(np.linalg.norm(v, axis=-1) > length, need, 0.0))
    return np.maximum(drop, 0.0)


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


# ------------------------------------------------------------------------------------------ clip stores


class RigCache:
    """Rigs loaded once by name; a rig that fails to load keeps failing with the same message."""

    def __init__(self, common: CommonSkeleton, rigs: dict | None = None, rig_dir: Path = RIG_DIR):
        self.common, self.rigs, self.rig_dir = common, rigs, Path(rig_dir)
        self._loaded: dict[str, Rig | RetargetError] = {}

    def get(self, name: str) -> Rig:
        if name not in self._loaded:
            try:
                self._loaded[name] = load_rig(name, self.common, self.rigs, self.rig_dir)
            except RetargetError as err:
                self._loaded[name] = err
        rig = self._loaded[name]
        if isinstance(rig, RetargetError):
            raise rig
        return rig


def check_source_rigs(sources: dict, rig_cache: RigCache) -> dict[str, Rig]:
    """Each source's rig (``data.sources.<name>.rig``), loaded before any work: a source without a rig
    or with one that does not load is a :class:`RetargetError` naming the source, the key and why."""
    rigs = {}
    for name, cfg in sources.items():
        rig = (cfg or {}).get("rig") if isinstance(cfg, dict) else None
        if not rig:
            raise RetargetError(
                f"data.sources.{name}.rig: missing; name the source's rig map (conf/rig/<rig>.yaml, "
                f"known: {', '.join(known_rigs(rig_cache))})"
            )
        try:
            rigs[name] = rig_cache.get(str(rig))
        except RetargetError as err:
            raise RetargetError(f"data.sources.{name}.rig: {err} (known: {', '.join(known_rigs(rig_cache))})") from None
    return rigs


def known_rigs(rig_cache: RigCache) -> list[str]:
    """The rig names a source may use: ``retarget.rigs`` and the files of the rig folder."""
    return sorted(set(rig_cache.rigs or ()) | {p.stem for p in rig_cache.rig_dir.glob("*.yaml")})


def retarget_clip(
    motion: Motion,
    rig: str | Rig,
    common: CommonSkeleton,
    settings: RetargetSettings,
    rigs: dict | None = None,
    clip: str = "",
) -> tuple[Motion, dict]:
    """Retarget one clip given its rig by name (``conf/rig/<rig>.yaml`` or ``rigs[rig]``) or as a
    :class:`Rig`; the entry point for callers outside the stage (benchmarks, the app)."""
    if isinstance(rig, str):
        rig = load_rig(rig, common, rigs)
    return retarget(motion, rig, common, settings, clip)

