"""Pose the CMU Motionbuilder rig along a footstep plan: one synthetic walking clip.

Per frame (all batched over frames):

* pelvis: over the path (a cubic spline through the plan's centres), swaying towards the stance foot,
  bobbing up in single support (lowest at each contact), rolling down on the swing side, yawing with the
  forward leg; its height is the highest the legs reach at every frame (``style.max_extension``);
* chest: counter-rotates against the pelvis so that the body's facing (hips + shoulders left->right, the
  direction ``walkvae.features`` measures) follows the heading exactly; leans forward a little;
* arms: hang and swing in counter-phase to the legs, elbows bending as they swing forward;
* legs: analytic two-bone IK (``walkvae.motion.ik.two_bone``) from the hips to the planned ankles; feet
  flat and fixed while planted, lifted and toes raised in swing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from walkvae.motion import quat
from walkvae.motion.ik import two_bone
from walkvae.motion.skeleton import Motion, Skeleton
from walkvae.synthetic.gait import (
    LEFT,
    RIGHT,
    Footsteps,
    FootTrack,
    GaitFactors,
    GaitStyle,
    foot_track,
    forward,
    heading,
    leftward,
    plan_footsteps,
    toe_of,
    travel_speed,
)

_X, _Y, _Z = np.eye(3)
_LEG = {
    LEFT: ("LHipJoint", "LeftUpLeg", "LeftLeg", "LeftFoot"),
    RIGHT: ("RHipJoint", "RightUpLeg", "RightLeg", "RightFoot"),
}
_ARM = {LEFT: ("LeftShoulder", "LeftArm", "LeftForeArm"), RIGHT: ("RightShoulder", "RightArm", "RightForeArm")}


@dataclass(frozen=True)
class WalkClip:
    """A generated clip and what is true about it.

    motion        the clip on the CMU rig (metres)
    factors       its ground-truth factors
    speed         its true speed of travel (m/s)
    steps         the footstep plan (times relative to the clip's first frame)
    feet          ``{LEFT: FootTrack, RIGHT: FootTrack}`` per frame
    heading       ``[F]`` the body's facing (rad)
    """

    motion: Motion
    factors: GaitFactors
    speed: float
    steps: Footsteps
    feet: dict[int, FootTrack]
    heading: np.ndarray


def _rot(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    return quat.from_axis_angle(axis, np.asarray(angle, dtype=np.float64))


def _rest_length(skeleton: Skeleton, joint: str) -> float:
    return float(np.linalg.norm(skeleton.offsets[skeleton.index(joint)]))


def leg_length(skeleton: Skeleton) -> float:
    """Hip-to-ankle length of the rest leg (thigh + shin, metres)."""
    return _rest_length(skeleton, "LeftLeg") + _rest_length(skeleton, "LeftFoot")


def _pelvis_rotation(yaw: np.ndarray, roll: np.ndarray) -> np.ndarray:
    return quat.mul(quat.from_yaw(yaw), _rot(_Z, roll))


def _hip_offsets(skeleton: Skeleton, side: int) -> np.ndarray:
    """The hip joint's position in the pelvis frame ``[3]``."""
    hip_joint, up_leg = _LEG[side][:2]
    return skeleton.offsets[skeleton.index(hip_joint)] + skeleton.offsets[skeleton.index(up_leg)]


def _pelvis_height(
    skeleton: Skeleton,
    planar: np.ndarray,
    pelvis_rot: np.ndarray,
    ankles: dict[int, np.ndarray],
    bob: np.ndarray,
    style: GaitStyle,
) -> np.ndarray:
    """Root height ``[F]``: a constant plus ``bob``, as high as the legs allow at every frame and no
    higher than a slightly flexed leg in mid stance."""
    length = leg_length(skeleton)
    reach = style.max_extension * length
    limits = []
    for side, ankle in ankles.items():
        hip = planar + quat.rotate(pelvis_rot, _hip_offsets(skeleton, side))  # root at height 0
        flat = np.hypot(hip[:, 0] - ankle[:, 0], hip[:, 2] - ankle[:, 2])
        if np.any(flat >= reach):
            raise ValueError(f"a foot lands {flat.max():.3f} m from its hip, beyond the leg's reach {reach:.3f} m: "
                             "step length too long for this body")  # fmt: skip
        limits.append(ankle[:, 1] - hip[:, 1] + np.sqrt(reach**2 - flat**2))
    allowed = np.min(limits, axis=0) - bob
    lowest_ankle = min(float(a[:, 1].min()) for a in ankles.values())
    nominal = lowest_ankle - _hip_offsets(skeleton, LEFT)[1] + style.midstance_extension * length - float(bob.max())
    return min(float(allowed.min()), nominal) + bob


def _leg_pose(
    skeleton: Skeleton,
    side: int,
    global_rot: dict[str, np.ndarray],
    global_pos: dict[str, np.ndarray],
    track: FootTrack,
    ankle: np.ndarray,
) -> dict[str, np.ndarray]:
    """Local rotations ``[F, 4]`` of the upper leg, lower leg and foot reaching ``ankle [F, 3]``."""
    _, up_leg, leg, foot = _LEG[side]
    pelvis = global_rot["Hips"]
    hip = global_pos[up_leg]
    thigh_rest = skeleton.offsets[skeleton.index(leg)]
    shin_rest = skeleton.offsets[skeleton.index(foot)]
    # Initial pose: the leg straight towards the target, then the knee bent forward, so that the IK keeps a
    # forward-pointing knee.
    body_yaw = quat.from_yaw(track.yaw)
    aim = quat.between(np.broadcast_to(-_Y, ankle.shape), quat.rotate(quat.conjugate(body_yaw), ankle - hip))
    thigh0 = quat.mul(quat.mul(body_yaw, aim), quat.between(thigh_rest, -_Y))
    shin0 = quat.mul(
        quat.mul(quat.mul(body_yaw, aim), _rot(_X, np.full(len(ankle), 0.3))), quat.between(shin_rest, -_Y)
    )
    knee0 = hip + quat.rotate(thigh0, thigh_rest)
    end0 = knee0 + quat.rotate(shin0, shin_rest)
    thigh, shin, _ = two_bone(hip, knee0, end0, ankle, thigh0, shin0, forward(track.yaw))
    foot_rot = quat.mul(body_yaw, _rot(_X, track.pitch))
    hip_rot = pelvis  # the HipJoint's local rotation is the identity
    return {
        up_leg: quat.mul(quat.conjugate(hip_rot), thigh),
        leg: quat.mul(quat.conjugate(thigh), shin),
        foot: quat.mul(quat.conjugate(shin), foot_rot),
        foot.replace("Foot", "ToeBase"): _rot(_X, -track.toe_bend),
    }


def walk_clip(
    skeleton: Skeleton,
    factors: GaitFactors,
    style: GaitStyle,
    duration: float,
    fps: float,
    heading0: float = 0.0,
    phase: float = 0.0,
    first_side: int = LEFT,
    source: str = "",
) -> WalkClip:
    """One walking clip of ``round(duration * fps) + 1`` frames.

    ``phase`` in ``[0, 1)`` shifts the first contact by a fraction of the stride; ``first_side`` says which
    foot makes it. The clip starts with the pelvis above the origin, facing ``heading0``.
    """
    period = factors.step_period
    frames = int(round(duration * fps)) + 1
    t = np.arange(frames) / fps
    first = -(2.0 + phase) * 2.0 * period
    toe = skeleton.offsets[skeleton.index("LeftToeBase")]
    steps = plan_footsteps(factors, style, heading0, first, first_side, t[-1] + 4.0 * period, toe)
    yaw = heading(t, heading0, factors)
    left_contact = steps.times[steps.sides == LEFT][0]
    phi = np.pi * (t - left_contact) / period  # 0 at left contacts, pi at right ones
    spline = CubicSpline(steps.center_times, steps.centers, axis=0)
    planar = spline(t) + style.sway * np.sin(phi)[:, None] * leftward(yaw)
    planar[:, 1] = 0.0

    pelvis_yaw = yaw - np.deg2rad(style.pelvis_yaw_deg) * np.cos(phi)
    pelvis_roll = np.deg2rad(style.pelvis_roll_deg) * np.sin(phi)
    pelvis_rot = _pelvis_rotation(pelvis_yaw, pelvis_roll)
    feet = {side: foot_track(steps, side, t, style, period, toe_of(toe, side)) for side in (LEFT, RIGHT)}
    ankles = {}
    for side, track in feet.items():
        ankle = track.ankle.copy()
        ankle[:, 1] += style.ankle_height
        ankles[side] = ankle
    bob = style.bob * 0.5 * (1.0 - np.cos(2.0 * phi))
    root = planar.copy()
    root[:, 1] = _pelvis_height(skeleton, planar, pelvis_rot, ankles, bob, style)

    # Chest yaw that cancels the pelvis yaw in the summed left->right vectors (hips + shoulders).
    hips_across = 2.0 * abs(skeleton.offsets[skeleton.index("LeftUpLeg"), 0])
    shoulders_across = 2.0 * abs(skeleton.offsets[skeleton.index("LeftArm"), 0])
    sin_chest = -hips_across * np.cos(pelvis_roll) * np.sin(pelvis_yaw - yaw) / shoulders_across
    chest_yaw = yaw + np.arcsin(np.clip(sin_chest, -1.0, 1.0))
    lean = np.deg2rad(style.lean_deg)
    chest_rot = quat.mul(quat.from_yaw(chest_yaw), _rot(_X, np.full(frames, lean)))
    head_rot = quat.mul(quat.from_yaw(yaw), _rot(_X, np.full(frames, np.deg2rad(style.head_pitch_deg))))

    ident = quat.identity((frames,))
    local = {name: ident for name in skeleton.names}
    local["Hips"] = pelvis_rot
    spine = quat.slerp(ident, quat.mul(quat.conjugate(pelvis_rot), chest_rot), np.full(frames, 1.0 / 3.0))
    for name in ("LowerBack", "Spine", "Spine1"):
        local[name] = spine
    neck = quat.slerp(ident, quat.mul(quat.conjugate(chest_rot), head_rot), np.full(frames, 0.5))
    local["Neck1"] = neck
    local["Head"] = neck

    mean_step = 0.5 * (factors.step_left + factors.step_right)
    swing_amp = np.deg2rad(style.arm_swing_deg_per_m) * mean_step
    drop = np.deg2rad(style.arm_drop_deg)
    for side in (LEFT, RIGHT):
        _, arm, forearm = _ARM[side]
        swing = side * swing_amp * np.cos(phi)  # + = backwards; the left arm is back at a left contact
        local[arm] = quat.mul(_rot(_X, swing), _rot(_Z, np.full(frames, -side * drop)))
        elbow = np.deg2rad(style.elbow_deg) + style.elbow_swing * np.maximum(-swing, 0.0)
        local[forearm] = _rot(_Y, -side * elbow)

    global_rot = {"Hips": pelvis_rot}
    global_pos = {}
    for side in (LEFT, RIGHT):
        up_leg = _LEG[side][1]
        global_pos[up_leg] = root + quat.rotate(pelvis_rot, _hip_offsets(skeleton, side))
        local.update(_leg_pose(skeleton, side, global_rot, global_pos, feet[side], ankles[side]))

    rotations = np.stack([local[name] for name in skeleton.names], axis=1)
    positions = np.broadcast_to(skeleton.offsets, (frames, skeleton.num_joints, 3)).copy()
    positions[:, 0] = root
    motion = Motion(skeleton, rotations, positions, fps=float(fps), source=source)
    return WalkClip(
        motion=motion, factors=factors, speed=travel_speed(steps, factors), steps=steps, feet=feet, heading=yaw
    )
