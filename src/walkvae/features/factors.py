"""Gait proxy factors measured from the motion: foot contacts, step lengths, turning, speed, cadence, phase.

Per clip, :func:`clip_gait` finds each foot's ground contacts (a foot joint is in contact when it is
below its height threshold above its local ground (its own lowest height within about a second, see
:class:`ContactParams`) *and* slower than the speed threshold; a foot is in
contact when any of its joints is; contacts shorter than ``min_contact_s`` are dropped and gaps
shorter than ``min_gap_s`` filled). A **step** is a contact onset (a rising edge; a contact already
present at the clip's first frame is not one); its **length** is the planar distance between the two
feet's first joints (the ankles) at that frame. Per window, :func:`window_factors` gives:

``step_left`` / ``step_right``  mean length (m) of that foot's steps inside the window; when the foot does
                                not step inside the window, the clip's step lengths linearly interpolated
                                at the window's centre (held constant past the first/last step); 0 when
                                the foot never steps in the clip (standing)
``turning_deg``                 facing change from the window's first to its last frame (degrees, + = left)
``speed``                       mean planar root speed over the window (m/s)
``cadence``                     steps per second: ``(n - 1) / (t_last - t_first)`` over both feet's steps
                                inside the window plus the nearest step before and after it; 0 when
                                fewer than two such steps
``phase``                       which foot leads: ``+1`` when the window's first step is the left foot's,
                                ``-1`` the right's, ``0`` when no step falls inside the window
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import minimum_filter1d

from walkvae.features.local_frame import VEL_X, VEL_Z, BodyFrame, JointRoles
from walkvae.motion.conventions import GROUND_AXES, UP_AXIS
from walkvae.sections import field_names, strict_section

FACTOR_KEYS = ("step_left", "step_right", "turning_deg", "speed", "cadence", "phase")


#: measured factor -> the index column (``INDEX.tsv``, carried in a clip's metadata) of its true value:
#: the synthetic set's generator writes them; CMU's ``true_fps`` is a frame rate, no factor.
TRUE_OF_PROXY = {
    "step_left": "true_step_left",
    "step_right": "true_step_right",
    "turning": "true_turning_deg_s",
    "speed": "true_speed",
    "cadence": "true_cadence",
}


def true_factors(meta: Mapping, where: str) -> dict[str, float]:
    """The true factor columns (:data:`TRUE_OF_PROXY`) of a clip's metadata as numbers (none for a clip
    whose index has none); a value that is no finite number is a ValueError naming ``where`` and the column."""
    out = {}
    for column in TRUE_OF_PROXY.values():
        if column in meta:
            try:
                value = float(meta[column])
            except (TypeError, ValueError):
                value = float("nan")
            if not np.isfinite(value):
                raise ValueError(f"{where}: {column} is {meta[column]!r}, not a finite number")
            out[column] = value
    return out


@dataclass(frozen=True)
class ContactParams:
    """Contact thresholds (``features.contacts`` in conf).

    heights        per foot joint (in the order of the foot roles: ankle, toe), metres above its ground
    local_ground_s a joint's ground is its own lowest height within a centred window of this many
                   seconds (so uneven terrain, stairs and ramps still give contacts); ``None`` = the
                   clip's ground height
    speed          joint speed below which it may be in contact (m/s)
    min_contact_s  contacts shorter than this are dropped (s)
    min_gap_s      gaps between contacts shorter than this are filled (s)
    """

    heights: tuple[float, ...]
    speed: float
    min_contact_s: float
    min_gap_s: float
    local_ground_s: float | None

    @classmethod
    def from_config(cls, cfg: Mapping) -> ContactParams:
        values = strict_section(cfg, field_names(cls), "features.contacts")
        return cls(**{**values, "heights": tuple(float(h) for h in values["heights"])})


@dataclass(frozen=True)
class ClipGait:
    """Per-clip gait signals.

    contacts_left/right  ``[F]`` bool foot contact
    onsets_left/right    ``[S]`` frames of contact onsets (steps)
    steps_left/right     ``[S]`` step lengths at those onsets (m)
    yaw                  ``[F]`` facing angle (rad, unwrapped)
    root_speed           ``[F]`` planar root speed (m/s)
    fps                  frame rate
    """

    contacts_left: np.ndarray
    contacts_right: np.ndarray
    onsets_left: np.ndarray
    onsets_right: np.ndarray
    steps_left: np.ndarray
    steps_right: np.ndarray
    yaw: np.ndarray
    root_speed: np.ndarray
    fps: float


def joint_speed(trajectory: np.ndarray, fps: float) -> np.ndarray:
    """Speed ``[F]`` (m/s) of a trajectory ``[F, 3]`` by central differences."""
    if len(trajectory) < 2:
        return np.zeros(len(trajectory))
    return np.linalg.norm(np.gradient(trajectory, axis=0), axis=-1) * fps


def _runs(mask: np.ndarray, value: bool) -> list[tuple[int, int]]:
    """``[start, stop)`` runs of ``value`` in a bool mask ``[F]``."""
    padded = np.concatenate([[0], (mask == value).astype(np.int8), [0]])
    edges = np.flatnonzero(np.diff(padded))
    return list(zip(edges[::2], edges[1::2], strict=True))


def clean_contacts(mask: np.ndarray, min_contact: int, min_gap: int) -> np.ndarray:
    """Fill interior gaps shorter than ``min_gap`` frames, then drop contacts shorter than ``min_contact``."""
    out = mask.copy()
    for a, b in _runs(out, False):
        if 0 < a and b < len(out) and b - a < min_gap:
            out[a:b] = True
    for a, b in _runs(out, True):
        if b - a < min_contact:
            out[a:b] = False
    return out


def foot_contacts(
    positions: np.ndarray, fps: float, ground: float, joints: Sequence[int], params: ContactParams
) -> np.ndarray:
    """Contact ``[F]`` bool of one foot (``joints``: its ankle, toe ... in ``positions [F, J, 3]``)."""
    if len(params.heights) != len(joints):
        raise ValueError(f"features.contacts.heights has {len(params.heights)} value(s) for {len(joints)} foot joints")
    mask = np.zeros(len(positions), dtype=bool)
    for joint, height in zip(joints, params.heights, strict=True):
        y = positions[:, joint, UP_AXIS]
        if params.local_ground_s:
            size = max(1, round(params.local_ground_s * fps))
            floor = minimum_filter1d(y, size, mode="nearest")
        else:
            floor = ground
        low = y - floor < height
        mask |= low & (joint_speed(positions[:, joint], fps) < params.speed)
    return clean_contacts(mask, round(params.min_contact_s * fps), round(params.min_gap_s * fps))


def onsets(mask: np.ndarray) -> np.ndarray:
    """Frames where a contact begins (rising edges after frame 0) ``[S]``."""
    return np.flatnonzero(mask[1:] & ~mask[:-1]) + 1


def planar_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance on the ground plane between points ``[..., 3]``."""
    axes = list(GROUND_AXES)
    return np.linalg.norm(a[..., axes] - b[..., axes], axis=-1)


def footprints(contacts: np.ndarray, ankle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start frames ``[S]`` of a foot's contacts ``[T]`` and its ankle's median position over each ``[S, 3]``
    (the median, not the mean: the landing slide and the heel rise at either end of a contact move it less)."""
    runs = _runs(np.asarray(contacts, dtype=bool), True)
    starts = np.array([a for a, _ in runs], dtype=np.int64)
    points = np.array([np.median(ankle[a:b], axis=0) for a, b in runs]).reshape(-1, 3)
    return starts, points


def footprint_steps(contacts: np.ndarray, ankle: np.ndarray, other_contacts: np.ndarray,
                    other_ankle: np.ndarray) -> np.ndarray:  # fmt: skip
    """Step lengths ``[S]`` of a foot at its contact onsets (contacts begun after frame 0): the planar
    distance from its footprint to the other foot's latest footprint begun before the onset (onsets with
    none are left out). ``contacts`` / ``other_contacts`` ``[T]`` bool, ankles ``[T, 3]``."""
    starts, points = footprints(contacts, ankle)
    other_starts, other_points = footprints(other_contacts, other_ankle)
    onset = starts > 0
    previous = np.searchsorted(other_starts, starts[onset], side="left") - 1
    seen = previous >= 0
    return planar_distance(points[onset][seen], other_points[previous[seen]])


def clip_gait(
    positions: np.ndarray, feats: np.ndarray, frame: BodyFrame, roles: JointRoles, params: ContactParams, fps: float
) -> ClipGait:
    """Gait signals of a clip from its global positions ``[F, 21, 3]``, features ``[F, 66]`` and body frame."""
    left = foot_contacts(positions, fps, frame.ground, roles.left_foot, params)
    right = foot_contacts(positions, fps, frame.ground, roles.right_foot, params)
    on_l, on_r = onsets(left), onsets(right)
    ankle_l, ankle_r = positions[:, roles.left_foot[0]], positions[:, roles.right_foot[0]]
    return ClipGait(
        contacts_left=left,
        contacts_right=right,
        onsets_left=on_l,
        onsets_right=on_r,
        steps_left=planar_distance(ankle_l[on_l], ankle_r[on_l]),
        steps_right=planar_distance(ankle_r[on_r], ankle_l[on_r]),
        yaw=frame.yaw,
        root_speed=np.hypot(feats[:, VEL_X], feats[:, VEL_Z]),
        fps=fps,
    )


def _step_length(onset_frames: np.ndarray, lengths: np.ndarray, start: int, stop: int) -> float:
    inside = (onset_frames >= start) & (onset_frames < stop)
    if inside.any():
        return float(lengths[inside].mean())
    if len(onset_frames) == 0:
        return 0.0
    return float(np.interp(0.5 * (start + stop - 1), onset_frames, lengths))


def _cadence(all_onsets: np.ndarray, start: int, stop: int, fps: float) -> float:
    inside = np.flatnonzero((all_onsets >= start) & (all_onsets < stop))
    before = np.flatnonzero(all_onsets < start)
    after = np.flatnonzero(all_onsets >= stop)
    chosen = list(inside)
    if len(before):
        chosen.insert(0, before[-1])
    if len(after):
        chosen.append(after[0])
    if len(chosen) < 2:
        return 0.0
    frames = all_onsets[chosen]
    return float((len(frames) - 1) / ((frames[-1] - frames[0]) / fps))


def window_factors(gait: ClipGait, start: int, length: int) -> dict[str, float | int]:
    """The proxy factors (:data:`FACTOR_KEYS`) of the window ``[start, start + length)`` of a clip."""
    stop = start + length
    if start < 0 or stop > len(gait.yaw):
        raise ValueError(f"window [{start}, {stop}) outside a clip of {len(gait.yaw)} frames")
    merged = np.sort(np.concatenate([gait.onsets_left, gait.onsets_right]))
    first_l = gait.onsets_left[(gait.onsets_left >= start) & (gait.onsets_left < stop)]
    first_r = gait.onsets_right[(gait.onsets_right >= start) & (gait.onsets_right < stop)]
    if len(first_l) and (not len(first_r) or first_l[0] < first_r[0]):
        phase = 1
    elif len(first_r):
        phase = -1
    else:
        phase = 0
    return {
        "step_left": _step_length(gait.onsets_left, gait.steps_left, start, stop),
        "step_right": _step_length(gait.onsets_right, gait.steps_right, start, stop),
        "turning_deg": float(np.degrees(gait.yaw[stop - 1] - gait.yaw[start])),
        "speed": float(gait.root_speed[start : stop - 1].mean()) if length > 1 else 0.0,
        "cadence": _cadence(merged, start, stop, gait.fps),
        "phase": phase,
    }
