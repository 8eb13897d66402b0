"""Gait factors, style and the footstep plan of the procedural walker (pure functions, no skeleton).

Timing: steps alternate left / right every ``T = 1 / cadence`` seconds; each foot is planted for
``stance_fraction`` of its stride ``2T`` (so both feet are down for a while after every contact) and swings
for the rest; it stays flat for ``heel_off`` of its stance, then rolls onto its toes. The body heads
along ``heading(t) = heading0 + turning * t``.

Footprints: the ankle of foot ``k`` lands at ``p_k = c_k + side_k * step_width / 2 * left(heading_k)``, the
centre points ``c_k`` lying on the walking path (a circle arc, or a line without turning) one chord apart,
the chord chosen so that the **planar distance between the two ankles at the contact onset of foot k is
exactly that foot's step length** (the definition ``walkvae.features.factors`` measures). The pelvis passes
over ``c_k`` in the middle of foot k's stance.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from walkvae.sections import field_names, strict_section

LEFT, RIGHT = 1, -1


@dataclass(frozen=True)
class GaitFactors:
    """The ground-truth factors of a clip.

    step_left / step_right  planar ankle-to-ankle distance at the contact onset of that foot (m)
    turning_deg_s           heading change rate (degrees per second, + = left)
    cadence                 steps per second (both feet counted)
    """

    step_left: float
    step_right: float
    turning_deg_s: float
    cadence: float

    @property
    def step_period(self) -> float:
        return 1.0 / self.cadence

    def step_length(self, side: int) -> float:
        return self.step_left if side == LEFT else self.step_right


@dataclass(frozen=True)
class GaitStyle:
    """How the walker moves, apart from its factors (``synthetic.style`` in conf; lengths in metres at body
    scale 1, scaled with the body; angles in degrees)."""

    stance_fraction: float
    step_width: float
    ankle_height: float
    swing_clearance: float
    toe_lift_deg: float
    heel_rise_deg: float
    heel_off: float
    bob: float
    sway: float
    pelvis_yaw_deg: float
    pelvis_roll_deg: float
    lean_deg: float
    head_pitch_deg: float
    arm_drop_deg: float
    arm_swing_deg_per_m: float
    elbow_deg: float
    elbow_swing: float
    midstance_extension: float
    max_extension: float

    @classmethod
    def from_config(cls, cfg: Mapping, where: str = "synthetic.style") -> GaitStyle:
        cfg = strict_section(cfg, field_names(cls), where)
        style = cls(**{k: float(v) for k, v in cfg.items()})
        if not 0.5 < style.stance_fraction < 0.9:
            raise ValueError(f"{where}.stance_fraction must be in (0.5, 0.9), got {style.stance_fraction}")
        if not 0.5 < style.midstance_extension <= style.max_extension < 1.0:
            raise ValueError(f"{where}: need 0.5 < midstance_extension <= max_extension < 1")
        return style

    def jittered(self, rng: np.random.Generator, amount: float) -> GaitStyle:
        """A per-clip variant: the amplitudes scaled by ``1 + U(-amount, amount)`` each (nuisance variation)."""
        names = ("swing_clearance", "bob", "sway", "pelvis_yaw_deg", "pelvis_roll_deg", "lean_deg",
                 "arm_swing_deg_per_m", "elbow_deg", "toe_lift_deg", "heel_rise_deg")  # fmt: skip
        scales = 1.0 + rng.uniform(-amount, amount, size=len(names))
        return GaitStyle(**{**self.__dict__, **{n: getattr(self, n) * s for n, s in zip(names, scales, strict=True)}})


def forward(yaw: np.ndarray) -> np.ndarray:
    """Planar forward unit vectors ``[..., 3]`` of headings ``[...]`` (yaw 0 = +Z, + = left)."""
    yaw = np.asarray(yaw, dtype=np.float64)
    return np.stack([np.sin(yaw), np.zeros_like(yaw), np.cos(yaw)], axis=-1)


def leftward(yaw: np.ndarray) -> np.ndarray:
    """Planar unit vectors ``[..., 3]`` to the left of headings ``[...]``."""
    yaw = np.asarray(yaw, dtype=np.float64)
    return np.stack([np.cos(yaw), np.zeros_like(yaw), -np.sin(yaw)], axis=-1)


@dataclass(frozen=True)
class Footsteps:
    """The footstep plan, ``S`` contacts in time order.

    times         ``[S]`` contact onset times (s)
    sides         ``[S]`` ``+1`` left foot, ``-1`` right foot
    positions     ``[S, 3]`` ankle positions on the ground plane (``y = 0``)
    yaws          ``[S]`` foot headings (rad)
    centers       ``[S, 3]`` path points the pelvis passes over in mid single support
    center_times  ``[S]`` when it passes them (s)
    """

    times: np.ndarray
    sides: np.ndarray
    positions: np.ndarray
    yaws: np.ndarray
    centers: np.ndarray
    center_times: np.ndarray


def heading(t: np.ndarray, heading0: float, factors: GaitFactors) -> np.ndarray:
    """Heading ``[...]`` (rad) at times ``t``."""
    return heading0 + np.deg2rad(factors.turning_deg_s) * np.asarray(t, dtype=np.float64)


def plan_footsteps(
    factors: GaitFactors,
    style: GaitStyle,
    heading0: float,
    first_time: float,
    first_side: int,
    last_time: float,
    toe: np.ndarray,
) -> Footsteps:
    """Contacts every step period from ``first_time`` (foot ``first_side``) until past ``last_time``.

    Each chord ``d`` between centres solves ``|d * f + b| = s`` (``s`` the landing foot's step length,
    ``f`` the chord direction, ``b`` the landing footprint's offset from the other ankle, whose heel has
    begun to rise about its toes), so the ankle distance at the onset is exact. ``toe [3]`` is the left toe
    joint's offset from the ankle (mirrored for the right foot).
    """
    period = factors.step_period
    count = int(np.ceil((last_time - first_time) / period)) + 1
    times = first_time + period * np.arange(count)
    sides = np.where(np.arange(count) % 2 == 0, first_side, -first_side)
    center_times = times + style.stance_fraction * period  # the middle of that foot's stance
    center_yaw = heading(center_times, heading0, factors)
    chord_yaw = heading(times, heading0, factors)  # between two centres: the arc's mid heading
    half_width = 0.5 * style.step_width
    lateral = sides[:, None] * half_width * leftward(center_yaw)
    toe = np.asarray(toe, dtype=np.float64)
    centers = np.zeros((count, 3))
    for k in range(1, count):
        f = forward(chord_yaw[k])
        trailing = heel_displacement(
            toe_of(toe, int(sides[k - 1])), center_yaw[k - 1], heel_rise(period, period, style)
        )
        b = lateral[k] - (lateral[k - 1] + trailing[0])
        s = factors.step_length(int(sides[k]))
        fb = float(f @ b)
        disc = fb * fb - float(b @ b) + s * s
        if disc < 0 or s <= 0:
            raise ValueError(f"step length {s:.3f} m is too short for step width {style.step_width:.3f} m")
        centers[k] = centers[k - 1] + (-fb + np.sqrt(disc)) * f
    return Footsteps(
        times=times,
        sides=sides,
        positions=centers + lateral,
        yaws=center_yaw,
        centers=centers,
        center_times=center_times,
    )


def travel_speed(steps: Footsteps, factors: GaitFactors) -> float:
    """Mean speed of travel (m/s): path length between centres per second."""
    chords = np.linalg.norm(np.diff(steps.centers, axis=0), axis=-1)
    return float(chords.mean() * factors.cadence)


def min_jerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk blend ``0 -> 1`` over ``tau`` in ``[0, 1]`` (zero velocity and acceleration at the ends)."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


@dataclass(frozen=True)
class FootTrack:
    """One foot over the clip's frames.

    ankle      ``[F, 3]`` ankle position (``y`` above the flat-foot ankle height)
    yaw        ``[F]`` foot heading (rad)
    pitch      ``[F]`` foot pitch (rad) about its lateral axis: + = heel up / toes down, - = toes up
    toe_bend   ``[F]`` toe joint bend (rad) that keeps the toes flat while the heel is up
    stance     ``[F]`` bool, the toes planted
    flat       ``[F]`` bool, the whole foot planted (stance before the heel rises)
    swing      ``[F]`` swing progress in ``[0, 1]``, ``nan`` while planted
    """

    ankle: np.ndarray
    yaw: np.ndarray
    pitch: np.ndarray
    toe_bend: np.ndarray
    stance: np.ndarray
    flat: np.ndarray
    swing: np.ndarray


def toe_of(toe: np.ndarray, side: int) -> np.ndarray:
    """The toe offset ``[3]`` of foot ``side`` from the left one's (mirrored in x for the right)."""
    return np.asarray(toe, dtype=np.float64) * np.array([1.0 if side == LEFT else -1.0, 1.0, 1.0])


def heel_rise(since: np.ndarray, period: float, style: GaitStyle) -> np.ndarray:
    """Heel-up angle (rad) ``since`` seconds after a contact: 0 until ``heel_off`` of the stance, then rising
    quadratically to ``heel_rise_deg`` at toe-off."""
    stance_time = 2.0 * period * style.stance_fraction
    start = style.heel_off * stance_time
    ramp = np.clip((np.asarray(since, dtype=np.float64) - start) / (stance_time - start), 0.0, 1.0)
    return np.deg2rad(style.heel_rise_deg) * ramp**2


def heel_displacement(toe: np.ndarray, yaw: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """Ankle displacement ``[F, 3]`` from its flat-foot position when the foot pitches by ``pitch`` about the
    toe joint (``toe [3]`` the toe joint's offset from the ankle in the foot's frame)."""
    pitch = np.atleast_1d(np.asarray(pitch, dtype=np.float64))
    yaw = np.broadcast_to(np.asarray(yaw, dtype=np.float64), pitch.shape)
    c, s = np.cos(pitch), np.sin(pitch)
    # Rx(pitch) @ toe, in the foot frame; the toe stays put, so the ankle moves by toe - Rx(pitch) toe.
    rotated = np.stack([np.full_like(pitch, toe[0]), c * toe[1] - s * toe[2], s * toe[1] + c * toe[2]], axis=-1)
    local = toe - rotated
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.stack([cy * local[:, 0] + sy * local[:, 2], local[:, 1], -sy * local[:, 0] + cy * local[:, 2]], axis=-1)


def foot_track(
    steps: Footsteps, side: int, t: np.ndarray, style: GaitStyle, period: float, toe: np.ndarray
) -> FootTrack:
    """The trajectory of foot ``side`` at times ``t [F]``.

    Flat from each contact for ``heel_off`` of the stance; then the heel rises about the toe joint
    (``toe [3]``, this foot's toe offset from the ankle) up to ``heel_rise_deg`` at toe-off; then a
    minimum-jerk swing to the next footprint, lifted by ``swing_clearance``, the foot levelling out and
    the toes rising a little in mid swing.
    """
    own = np.flatnonzero(steps.sides == side)
    if len(own) < 2:
        raise ValueError("footstep plan has fewer than two contacts of a foot")
    times, pos, yaws = steps.times[own], steps.positions[own], steps.yaws[own]
    if t[0] < times[0] or t[-1] > times[-1]:
        raise ValueError(
            f"footstep plan [{times[0]:.3f}, {times[-1]:.3f}] s does not cover [{t[0]:.3f}, {t[-1]:.3f}] s"
        )
    stance_time = 2.0 * period * style.stance_fraction
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    since = t - times[k]
    stance = since <= stance_time
    flat = since <= style.heel_off * stance_time
    heel = np.deg2rad(style.heel_rise_deg)
    rise = heel_rise(since, period, style)
    tau = np.clip((since - stance_time) / (times[k + 1] - times[k] - stance_time), 0.0, 1.0)
    blend = np.where(stance, 0.0, min_jerk(tau))
    level = np.where(stance, 1.0, 1.0 - min_jerk(tau / 0.4))  # heel-up pitch left at toe-off, fading out
    pitch = np.where(stance, rise, heel * level - np.deg2rad(style.toe_lift_deg) * np.sin(np.pi * tau) ** 2)
    toe_bend = np.maximum(pitch, 0.0)
    yaw = yaws[k] + blend * (yaws[k + 1] - yaws[k])
    lifted = heel_displacement(np.asarray(toe, dtype=np.float64), yaws[k], np.where(stance, rise, heel))
    start = pos[k] + lifted  # the ankle at toe-off (or the heel-up stance ankle)
    ankle = np.where(stance[:, None], start, start + blend[:, None] * (pos[k + 1] - start))
    ankle[:, 1] += np.where(stance, 0.0, style.swing_clearance * 16.0 * tau**2 * (1.0 - tau) ** 2)
    return FootTrack(
        ankle=ankle, yaw=yaw, pitch=pitch, toe_bend=toe_bend, stance=stance, flat=flat,
        swing=np.where(stance, np.nan, tau),
    )  # fmt: skip
