"""Plausibility checks of a rig map on retargeted clips (``walkvae rig check``, the retarget report).

A wrong map often retargets without an error and gives a body that moves, just wrongly. Each check
measures one figure per clip from a :class:`~walkvae.motion.retarget.RetargetTrace` and
:func:`warnings` turns the implausible ones into one line each that names the likely mistake
(thresholds: ``retarget.checks`` in ``conf/retarget/default.yaml``). Directions are horizontal unless
said otherwise; the reference *forward* is where the feet point (ankle → ball of the foot), which
does not depend on which leg is called left.

- ``pelvis_pitch_deg`` / ``pelvis_yaw_deg``: the result's pelvis forward axis against that forward
  (pitch + = tilted forward, nose down), median over frames;
- ``hips_facing_deg`` / ``shoulders_facing_deg``: the angle between forward and the facing of the
  source's hip line (left hip − right hip) × up, and of its shoulder line: 180° = that pair swapped;
- ``legs_lateral_m``: mean offset of the left leg (hip, knee and ankle) from the right one along the
  body's left axis (negative: the "left" leg is on the right);
- ``layout_rest_deg`` / ``layout_motion_deg`` (hips, chest): the worst child's angle from the common
  rest layout after the best-fit rotation, in the rig's rest (a figure only: rigs place their hip
  joints differently, which the retarget absorbs) and (median) over frames, from the source's current
  directions;
- ``bone_direction_deg``: the worst bone's median angle between the result's bone and the transferred
  source bone (``bone_direction_joint`` names it), over the bones below single-child joints (the hips'
  and chest's children keep the common layout);
- ``contact_toe_height_m`` (the retarget report's; NaN and no warning without contact frames) and
  ``below_ground_fraction``: share of frames with a foot joint more than ``below_ground_m`` under the ground;
- ``up_axis``: the axis along which the head is above the feet in the clip as retargeted (after the
  rig's ``up_axis`` turn; ``+y`` unless the map's ``up_axis`` does not fit the file) and
  ``file_up_axis``, the file's own;
- ``bind_legs_deg``: the angle of the bind pose's legs (hip → ankle, both) from straight down the
  clip's up axis: a few degrees in a T-pose, 87° on Bandai (bones along X: the map gives the hips'
  children's rest layout), 180° in a bind whose bones all lie along +Y (no pose: the map must say
  ``bind_pose: none``, or give the hips' children ``rest_directions``);
- ``scale`` (the retarget report's, with ``source_leg_m``, the source's hip → ankle length in metres)
  and ``bone_length_ratio_min`` / ``_max``: the source bones' lengths after scaling over the common ones.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from walkvae.motion import quat
from walkvae.motion.retarget import ARMS, LEGS, CommonSkeleton, RetargetTrace, axis_name, detect_up
from walkvae.sections import field_names, strict_section

UP = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True)
class CheckSettings:
    """``retarget.checks``: the largest (or smallest) plausible value of each figure."""

    pelvis_pitch_max_deg: float
    pelvis_yaw_max_deg: float
    facing_max_deg: float
    layout_max_deg: float
    bone_direction_max_deg: float
    legs_lateral_min_m: float
    contact_toe_height_m: tuple[float, float]
    below_ground_m: float
    below_ground_max_fraction: float
    scale_range: tuple[float, float]
    bone_length_ratio_range: tuple[float, float]
    min_bone_m: float
    bind_legs_max_deg: float

    @classmethod
    def from_config(cls, cfg: dict) -> CheckSettings:
        """From the ``retarget.checks`` mapping, which sets every figure's limit."""
        cfg = strict_section(cfg, field_names(cls), "retarget.checks")
        ranges = {f.name for f in fields(cls) if f.type == "tuple[float, float]"}
        values = {}
        for key, value in cfg.items():
            try:
                values[key] = tuple(float(v) for v in value) if key in ranges else float(value)
            except (TypeError, ValueError):
                raise ValueError(f"retarget.checks.{key}: expected a number or [low, high], got {value!r}") from None
            if key in ranges and len(values[key]) != 2:
                raise ValueError(f"retarget.checks.{key}: expected [low, high], got {value!r}")
        return cls(**values)


def _horizontal_unit(v: np.ndarray) -> np.ndarray:
    h = v * np.array([1.0, 0.0, 1.0])
    return h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-9)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle ``[...]`` between vectors ``a`` and ``b`` ``[..., 3]``, degrees."""
    cos = np.sum(a * b, axis=-1) / np.maximum(np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1), 1e-12)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _median_deg(values: np.ndarray) -> float:
    return float(np.median(values)) if values.size else float("nan")


def facing(points: np.ndarray, left: int, right: int) -> np.ndarray:
    """Per frame the horizontal unit facing ``[F, 3]`` of a left/right pair: (left − right) × up."""
    return _horizontal_unit(np.cross(points[:, left] - points[:, right], UP))


def feet_forward(points: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """Per frame the horizontal unit direction ``[F, 3]`` the feet point in (ankle → ball, both feet)."""
    idx = names.index
    toes = sum(points[:, idx(leg[3])] - points[:, idx(leg[2])] for leg in LEGS)
    return _horizontal_unit(toes)


def orientation_figures(trace: RetargetTrace, names: tuple[str, ...]) -> dict:
    """Pelvis pitch and yaw, the hip and shoulder lines' facing, the feet's sides (see the module docstring)."""
    idx = names.index
    points = trace.mapped
    forward = feet_forward(points, names)
    left_axis = np.cross(UP, forward)
    pelvis = quat.rotate(trace.rotations[:, idx("Hips")], np.array([0.0, 0.0, 1.0]))
    pitch = np.degrees(np.arctan2(-pelvis[:, 1], np.sum(pelvis * forward, axis=-1)))
    yaw = np.degrees(np.arctan2(np.sum(pelvis * left_axis, axis=-1), np.sum(pelvis * forward, axis=-1)))
    hips = facing(points, idx(LEGS[0][0]), idx(LEGS[1][0]))
    shoulders = facing(points, idx(ARMS[0][0]), idx(ARMS[1][0]))
    left_leg, right_leg = ([idx(j) for j in leg[:3]] for leg in LEGS)  # hip, knee, ankle
    lateral = np.sum((points[:, left_leg] - points[:, right_leg]).mean(axis=1) * left_axis, axis=-1)
    return {
        "pelvis_pitch_deg": _median_deg(pitch),
        "pelvis_yaw_deg": _median_deg(yaw),
        "hips_facing_deg": _median_deg(_angle_deg(hips, forward)),
        "shoulders_facing_deg": _median_deg(_angle_deg(shoulders, forward)),
        "hips_shoulders_deg": _median_deg(_angle_deg(hips, shoulders)),
        "legs_lateral_m": float(np.mean(lateral)),
    }


def layout_figures(trace: RetargetTrace, common: CommonSkeleton) -> dict:
    """Worst child angle (deg) of the hips' and chest's layouts after the best-fit rotation: in the rig's
    rest against the common rest, and over frames (median) against the source's current directions."""
    sk = common.skeleton
    rest, motion = [], []
    for j, layout in trace.rest.layouts.items():
        kids = sk.children(j)
        rest.append(float(np.max(_angle_deg(layout, sk.offsets[kids]))))
        current = trace.points[:, kids] - trace.points[:, j : j + 1]
        fitted = quat.rotate(trace.rotations[:, j : j + 1], np.broadcast_to(layout, current.shape))
        motion.append(_median_deg(np.max(_angle_deg(fitted, current), axis=1)))
    return {"layout_rest_deg": max(rest, default=0.0), "layout_motion_deg": max(motion, default=0.0)}


def bone_figures(trace: RetargetTrace, common: CommonSkeleton, settings: CheckSettings) -> dict:
    """Bone-direction agreement (worst bone's median angle between the result's bone and the transferred
    source bone) and the source bone lengths after scaling over the common ones (bones of at least
    ``settings.min_bone_m``)."""
    sk = common.skeleton
    angles, ratios = {}, {}
    scale = trace.report["scale"]
    for c in range(1, sk.num_joints):
        p = sk.parents[c]
        if len(sk.children(p)) == 1:  # below the hips and chest, bones keep the common layout (by design)
            angles[sk.names[c]] = _median_deg(_angle_deg(trace.final[:, c] - trace.final[:, p], trace.bones[:, c]))
        length = float(np.linalg.norm(sk.offsets[c]))
        if length >= settings.min_bone_m:
            source = np.median(np.linalg.norm(trace.points[:, c] - trace.points[:, p], axis=-1))
            ratios[f"{sk.names[p]}->{sk.names[c]}"] = float(source * scale / length)
    worst = max(angles, key=lambda k: angles[k])
    low, high = min(ratios, key=lambda k: ratios[k]), max(ratios, key=lambda k: ratios[k])
    return {
        "bone_direction_deg": angles[worst], "bone_direction_joint": worst,
        "bone_length_ratio_min": ratios[low], "bone_length_ratio_min_bone": low,
        "bone_length_ratio_max": ratios[high], "bone_length_ratio_max_bone": high,
    }  # fmt: skip


def ground_figures(trace: RetargetTrace, common: CommonSkeleton, settings: CheckSettings) -> dict:
    """Feet on the ground: the report's contact toe height and the share of frames with a foot joint
    (ankle or ball) more than ``settings.below_ground_m`` under the ground."""
    idx = common.skeleton.index
    feet = [idx(leg[k]) for leg in LEGS for k in (2, 3)]
    below = np.min(trace.final[:, feet, 1], axis=1) < -settings.below_ground_m
    return {
        "contact_toe_height_m": float(trace.report["contact_toe_height_mean_m"]),
        "below_ground_fraction": float(np.mean(below)),
    }


def scale_figures(trace: RetargetTrace, common: CommonSkeleton) -> dict:
    """The retarget's scale and the source's hip → ankle length (metres, as the file's unit_scale gives)."""
    idx = common.skeleton.index
    legs = [
        np.median(np.linalg.norm(trace.points[:, idx(k)] - trace.points[:, idx(h)], axis=-1)
                  + np.linalg.norm(trace.points[:, idx(a)] - trace.points[:, idx(k)], axis=-1))
        for h, k, a, _ in LEGS
    ]  # fmt: skip
    return {"scale": float(trace.report["scale"]), "source_leg_m": float(np.mean(legs))}


def bind_figures(trace: RetargetTrace, common: CommonSkeleton) -> dict:
    """The clip's up axis as retargeted and the file's, the bind legs' angle from down, and what the map declares."""
    sk = common.skeleton
    up = detect_up(trace.points, sk)
    fig = {"up_axis": axis_name(up), "file_up_axis": trace.report.get("file_up_axis", axis_name(up)),
           "bind_legs_deg": float("nan"), "map_up_axis": "y", "map_bind_pose": "rest",
           "map_hips_layout": False}  # fmt: skip
    if trace.rig is not None:
        fig["map_up_axis"], fig["map_bind_pose"] = trace.rig.up_axis, trace.rig.bind_pose
        hips_children = [sk.names[c] for c in sk.children(0)]
        fig["map_hips_layout"] = all(c in trace.rig.rest_directions for c in hips_children)
    if trace.bind is not None:
        legs = sum(trace.bind[sk.index(a)] - trace.bind[sk.index(h)] for h, _, a, _ in LEGS)
        fig["bind_legs_deg"] = float(_angle_deg(legs, -up))
    return fig


def clip_figures(trace: RetargetTrace, common: CommonSkeleton, settings: CheckSettings) -> dict:
    """Every check's figure for one retargeted clip."""
    names = common.skeleton.names
    return {
        **orientation_figures(trace, names),
        **layout_figures(trace, common),
        **bone_figures(trace, common, settings),
        **ground_figures(trace, common, settings),
        **scale_figures(trace, common),
        **bind_figures(trace, common),
    }


def warnings(fig: dict, settings: CheckSettings) -> list[str]:
    """One line per implausible figure of :func:`clip_figures`, naming the likely mistake in the map."""
    s = settings
    out = []
    if fig.get("up_axis", "+y") != "+y":
        out.append(
            f"up axis: the head is above the feet along {fig['file_up_axis']} in this file, but the rig map's "
            f"up_axis is {fig.get('map_up_axis', 'y')}: declare up_axis: {fig['file_up_axis'][1]} (every file "
            "of the rig) or auto (files that differ)"
        )
    declared = fig.get("map_bind_pose", "rest") == "none" or fig.get("map_hips_layout", False)
    if not declared and fig.get("bind_legs_deg", 0.0) > s.bind_legs_max_deg:
        out.append(
            f"bind pose: the bind pose's legs point {fig['bind_legs_deg']:.0f}° from straight down, so the bind "
            "(all rotations zero) is no pose (bones along their joints' local axes?): declare bind_pose: none "
            "in the rig map, which takes nothing from the bind"
        )
    hips_off, shoulders_off = fig["hips_facing_deg"] > s.facing_max_deg, fig["shoulders_facing_deg"] > s.facing_max_deg
    if hips_off and shoulders_off and fig["hips_shoulders_deg"] <= s.facing_max_deg:
        out.append(
            f"feet: they point {fig['hips_facing_deg']:.0f}° away from where the hips and shoulders face: "
            "a foot or toe joint mapped to the heel or the wrong joint (joints.*Foot / *ToeBase)?"
        )
    else:
        if hips_off:
            out.append(
                f"left/right: the hip line faces {fig['hips_facing_deg']:.0f}° from where the feet point: "
                "left and right legs swapped (joints.LeftUpLeg / RightUpLeg ...)?"
            )
        if shoulders_off:
            out.append(
                f"left/right: the shoulder line faces {fig['shoulders_facing_deg']:.0f}° from where the feet point: "
                "left and right arms swapped (joints.LeftArm / RightArm ...)?"
            )
    if fig["legs_lateral_m"] < s.legs_lateral_min_m:
        out.append(
            f"left/right: the left leg is {-100 * fig['legs_lateral_m']:.1f} cm on the body's right of the right "
            "leg on average: left and right legs swapped (joints.LeftUpLeg / LeftLeg / LeftFoot ...)?"
        )
    if abs(fig["pelvis_pitch_deg"]) > s.pelvis_pitch_max_deg and not hips_off:
        way = "forward" if fig["pelvis_pitch_deg"] > 0 else "back"
        out.append(
            f"pelvis pitch: the pelvis tilts {abs(fig['pelvis_pitch_deg']):.1f}° {way} of where the feet point "
            "(hips layout fitted to a bind pose that is no T-pose? declare bind_pose: none, or give the hips' "
            "children rest_directions)"
        )
    if abs(fig["pelvis_yaw_deg"]) > s.pelvis_yaw_max_deg and not hips_off:
        out.append(f"pelvis yaw: the pelvis faces {fig['pelvis_yaw_deg']:.0f}° off where the feet point")
    if fig["layout_motion_deg"] > s.layout_max_deg:
        out.append(
            f"layout fit: a hips or chest child is {fig['layout_motion_deg']:.1f}° off the best-fit rotation of "
            "its rest layout (median over frames): a child joint mapped to the wrong joint, or the rest layout "
            "needs rest_directions (or bind_pose: none)"
        )
    if fig["bone_direction_deg"] > s.bone_direction_max_deg:
        out.append(
            f"bone direction: the bone to {fig['bone_direction_joint']} is {fig['bone_direction_deg']:.1f}° off "
            f"the source's (median): joints.{fig['bone_direction_joint']} or its parent mapped to the wrong joint?"
        )
    low, high = s.contact_toe_height_m
    if np.isfinite(fig["contact_toe_height_m"]) and not low <= fig["contact_toe_height_m"] <= high:
        where = "under" if fig["contact_toe_height_m"] < low else "above"
        out.append(
            f"ground: the balls of the feet are {100 * fig['contact_toe_height_m']:.1f} cm {where} the ground "
            f"during contact (plausible {100 * low:.0f} to {100 * high:.0f} cm): toe joints mapped wrongly?"
        )
    if fig["below_ground_fraction"] > s.below_ground_max_fraction:
        out.append(
            f"ground: a foot is more than {100 * s.below_ground_m:.0f} cm under the ground in "
            f"{100 * fig['below_ground_fraction']:.0f}% of the frames"
        )
    low, high = s.scale_range
    if not low <= fig["scale"] <= high:
        out.append(
            f"scale: {fig['scale']:.4g} (source legs {fig['source_leg_m']:.3g} m long, a person's about 0.8 m): "
            f"wrong unit scale? data.sources.<source>.unit_scale × {fig['scale']:.3g} would fit"
        )
    low, high = s.bone_length_ratio_range
    for key, bad in (("min", fig["bone_length_ratio_min"] < low), ("max", fig["bone_length_ratio_max"] > high)):
        if bad:
            out.append(
                f"bone length: {fig[f'bone_length_ratio_{key}_bone']} is {fig[f'bone_length_ratio_{key}']:.3g}× "
                f"the common bone's length after scaling (plausible {low:g} to {high:g}): a joint mapped to "
                "its parent or child, or an offset_m in file units instead of metres?"
            )
    return out


def format_figures(fig: dict) -> str:
    """The figures of one clip as one line."""
    return (
        f"scale {fig['scale']:.4g} (source legs {fig['source_leg_m']:.3g} m); "
        f"pelvis pitch {fig['pelvis_pitch_deg']:+.1f}° yaw {fig['pelvis_yaw_deg']:+.1f}°; "
        f"hip / shoulder line vs feet {fig['hips_facing_deg']:.0f}° / {fig['shoulders_facing_deg']:.0f}°; "
        f"left leg {100 * fig['legs_lateral_m']:+.1f} cm to the left; "
        f"layout fit rest {fig['layout_rest_deg']:.1f}° motion {fig['layout_motion_deg']:.1f}°; "
        f"bone direction worst {fig['bone_direction_deg']:.1f}° ({fig['bone_direction_joint']}); "
        f"bone lengths ×{fig['bone_length_ratio_min']:.2f} ({fig['bone_length_ratio_min_bone']}) to "
        f"×{fig['bone_length_ratio_max']:.2f} ({fig['bone_length_ratio_max_bone']}); "
        f"contact toe height {100 * fig['contact_toe_height_m']:.1f} cm, "
        f"below ground {100 * fig['below_ground_fraction']:.0f}% of frames; "
        f"up {fig['up_axis']} (file {fig['file_up_axis']}), bind legs {fig['bind_legs_deg']:.0f}° from down"
    )


@dataclass(frozen=True)
class ClipCheck:
    """One clip's checks: its figures (``None`` when it could not be read or retargeted) and warnings."""

    clip: str
    frames: int
    figures: dict | None
    warnings: list[str]


def check_trace(trace: RetargetTrace, common: CommonSkeleton, settings: CheckSettings) -> ClipCheck:
    """The figures and warnings of one retargeted clip."""
    fig = clip_figures(trace, common, settings)
    return ClipCheck(trace.motion.source, trace.motion.num_frames, fig, warnings(fig, settings))
