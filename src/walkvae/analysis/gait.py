"""The gait factors of a one-second clip, measured from the clip alone: one definition for real and decoded.

The claims (``../shared/EVALUATION.md``) compare what a slider does to decoded clips with what real
windows look like, so both are measured by the same function, :func:`measure`, on nothing but the clip's
66-dof features ``[T, 66]``: the clip is integrated from the origin (ground at 0, facing +Z), its foot
contacts found by :func:`walkvae.features.factors.clip_gait` (low *and* slow), and per clip:

``step_left`` / ``step_right``
    mean step length (m) at that foot's contact onsets inside the clip: the planar distance between the
    foot's *footprint* (its ankle's median position over the contact that begins there) and the other
    foot's latest footprint before it (over its latest contact begun earlier, clipped to the clip). A
    footprint is used rather than the ankles at the onset frame because a decoded landing foot still
    slides: moving the detected onset by one frame moves the ankle by up to ``speed / fps`` (8 mm), a
    jump as large as a slider's step between two sweep values. **A clip in which a foot makes no such
    step gets NaN** for that foot (its step is not observed), whether it is a real window or a decoded
    clip; every statistic of that factor leaves such clips out and reports how many it kept. (The
    windows file's own step proxies look at the clips around a window instead; nothing in the claims
    uses them.)
``turning``
    facing change over the clip divided by its duration (deg/s, + = left).
``cadence``
    steps per second between the first and last onset of either foot (NaN with fewer than two onsets).
``speed``
    mean planar root speed (m/s).
``phase``
    the stride phase φ ∈ [0, 2π) at the clip's first frame: left contact onsets are φ = 0, right ones π,
    φ advancing linearly between successive onsets (a repeated foot adds 2π) and extrapolated back to
    frame 0 with the clip's mean rate (NaN with fewer than two onsets).
``lead``
    which foot steps first: +1 left, −1 right, 0 when no foot steps (the coarse view of φ).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from walkvae.features import factors as fac
from walkvae.features import local_frame as lf

FACTORS = ("step_left", "step_right", "turning", "cadence", "speed", "phase", "lead")
#: The factors the disentanglement scores use: speed is a function of the others, φ enters as cos / sin.
SCORED_FACTORS = ("step_left", "step_right", "turning", "cadence", "cos_phase", "sin_phase")
#: The factors the sliders claim (C1, C2, C3).
CLAIMED_FACTORS = ("step_left", "step_right", "turning")


def claimed_first(factors: Sequence[str]) -> bool:
    """Whether ``factors`` (a slider method's, in slider order) begin with :data:`CLAIMED_FACTORS`: the
    sliders were fitted to the gait factors, one claimed factor per slider."""
    return tuple(factors[: len(CLAIMED_FACTORS)]) == CLAIMED_FACTORS


@dataclass(frozen=True)
class Body:
    """What the measurements need to know of the skeleton and the motion features."""

    fps: float
    parents: Sequence[int]
    roles: lf.JointRoles
    contacts: fac.ContactParams

    @property
    def feet(self) -> list[int]:
        return list(self.roles.feet)

    @property
    def contact_heights(self) -> list[float]:
        per_foot = list(self.contacts.heights)
        return per_foot[: len(self.roles.left_foot)] + per_foot[: len(self.roles.right_foot)]


def integrated_gait(feats: np.ndarray, body: Body) -> tuple[np.ndarray, fac.ClipGait]:
    """Global positions ``[T, 21, 3]`` of one clip ``[T, 66]`` integrated from the origin, and its gait."""
    feats = np.asarray(feats, dtype=np.float64)
    positions = lf.integrate(feats, body.fps)
    yaw = np.concatenate([[0.0], np.cumsum(feats[:-1, lf.YAW_RATE] / body.fps)])
    origin = positions[:, body.roles.root].copy()
    origin[:, 1] = 0.0
    frame = lf.BodyFrame(origin=origin, yaw=yaw, ground=0.0)
    return positions, fac.clip_gait(positions, feats, frame, body.roles, body.contacts, body.fps)


def stride_phase(onsets_left: np.ndarray, onsets_right: np.ndarray) -> float:
    """φ ∈ [0, 2π) at frame 0 from contact onset frames (left = 0, right = π), NaN with < 2 onsets."""
    frames = np.concatenate([onsets_left, onsets_right]).astype(np.float64)
    sides = np.concatenate([np.zeros(len(onsets_left)), np.ones(len(onsets_right))])
    if len(frames) < 2:
        return float("nan")
    order = np.argsort(frames, kind="stable")
    frames, sides = frames[order], sides[order]
    advance = np.where(sides[1:] != sides[:-1], np.pi, 2 * np.pi)
    phases = np.pi * sides[0] + np.concatenate([[0.0], np.cumsum(advance)])
    if frames[-1] == frames[0]:
        return float("nan")
    rate = (phases[-1] - phases[0]) / (frames[-1] - frames[0])
    return float(np.mod(phases[0] - rate * frames[0], 2 * np.pi))


def clip_factors(feats: np.ndarray, body: Body) -> dict[str, float]:
    """The factors (:data:`FACTORS`) of one clip ``[T, 66]`` (see the module docstring)."""
    feats = np.asarray(feats, dtype=np.float64)
    positions, gait = integrated_gait(feats, body)
    ankle_left, ankle_right = positions[:, body.roles.left_foot[0]], positions[:, body.roles.right_foot[0]]
    steps_left = fac.footprint_steps(gait.contacts_left, ankle_left, gait.contacts_right, ankle_right)
    steps_right = fac.footprint_steps(gait.contacts_right, ankle_right, gait.contacts_left, ankle_left)
    duration = (len(feats) - 1) / body.fps
    merged = np.sort(np.concatenate([gait.onsets_left, gait.onsets_right]))
    first_l = gait.onsets_left[0] if len(gait.onsets_left) else np.inf
    first_r = gait.onsets_right[0] if len(gait.onsets_right) else np.inf
    return {
        "step_left": float(steps_left.mean()) if len(steps_left) else float("nan"),
        "step_right": float(steps_right.mean()) if len(steps_right) else float("nan"),
        "turning": float(np.degrees(gait.yaw[-1] - gait.yaw[0]) / duration),
        "cadence": float((len(merged) - 1) / ((merged[-1] - merged[0]) / body.fps))
        if len(merged) >= 2 and merged[-1] > merged[0]
        else float("nan"),
        "speed": float(gait.root_speed[:-1].mean()),
        "phase": stride_phase(gait.onsets_left, gait.onsets_right),
        "lead": 0.0 if first_l == first_r == np.inf else (1.0 if first_l < first_r else -1.0),
    }


def measure(feats: np.ndarray, body: Body) -> dict[str, np.ndarray]:
    """:func:`clip_factors` of clips ``[N, T, 66]`` (de-normalised features) as ``{factor: [N]}``."""
    feats = np.asarray(feats, dtype=np.float64)
    if feats.ndim != 3 or feats.shape[-1] != lf.num_channels():
        raise ValueError(f"clips must be [N, T, {lf.num_channels()}] features, got shape {feats.shape}")
    rows = [clip_factors(f, body) for f in feats]
    return {k: np.array([r[k] for r in rows], dtype=np.float64) for k in FACTORS}


def with_phase_components(factors: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The factors plus ``cos_phase`` / ``sin_phase`` (NaN where φ is)."""
    phase = np.asarray(factors["phase"], dtype=np.float64)
    return {**factors, "cos_phase": np.cos(phase), "sin_phase": np.sin(phase)}


def factor_matrix(factors: Mapping[str, np.ndarray], names: Sequence[str]) -> np.ndarray:
    """``[N, len(names)]`` of the named factors (``cos_phase`` / ``sin_phase`` derived from φ)."""
    full = with_phase_components(factors) if {"cos_phase", "sin_phase"} & set(names) else factors
    missing = [n for n in names if n not in full]
    if missing:
        raise KeyError(f"no factor(s) {missing}; measured: {sorted(full)}")
    return np.stack([np.asarray(full[n], dtype=np.float64) for n in names], axis=1)
