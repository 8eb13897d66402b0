"""The conventions of walkvae, written once.

Every module converts to these at the file boundary (``walkvae.motion.bvh``) and nowhere else.

Quaternions
    Unit quaternions stored **w-first**: ``[..., 4] = (w, x, y, z)``. Note that scipy's
    ``Rotation.as_quat`` is scalar-*last*; convert with :func:`walkvae.motion.quat.from_xyzw`.
    A quaternion ``q`` rotates a column vector ``v`` as ``q v q*``; composition ``a * b`` applies ``b``
    first, then ``a`` (the same as the matrix product ``A @ B``).

Euler angles
    BVH rotation channels are **intrinsic** rotations applied in the order the channels are listed:
    ``CHANNELS 3 Zrotation Yrotation Xrotation`` means ``R = Rz @ Ry @ Rx`` (scipy: ``"ZYX"`` upper case).
    Each joint carries its own order, so rigs that mix orders are represented exactly.

Angles
    Degrees only in files (BVH) and in human-facing reports (turning in degrees); radians everywhere
    inside the pipeline.

Lengths
    **Metres** inside the pipeline. Each data source declares ``unit_scale`` = metres per file unit
    (CMU units: 0.056444 m; Bandai: centimetres, 0.01 m).

Axes
    Right-handed, **Y up**. A character facing ``+Z`` has its left side on ``+X``.
    The body's *forward* direction is ``across x up`` where ``across`` is the sum of the
    right-to-left vectors of the shoulders and the hips (``left - right``), projected onto the ground.
    Yaw is the rotation about ``+Y``; positive yaw turns the character to its **left** (from +Z towards +X).

Time
    Frame rates in frames per second; the pipeline's working rate is ``TARGET_FPS``.
"""

from __future__ import annotations

import numpy as np

QUAT_ORDER = "wxyz"
UP = np.array([0.0, 1.0, 0.0])
FORWARD = np.array([0.0, 0.0, 1.0])
LEFT = np.array([1.0, 0.0, 0.0])
UP_AXIS = 1
GROUND_AXES = (0, 2)

CMU_UNIT_M = 0.056444
CM_M = 0.01

TARGET_FPS = 60.0

AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}


def deg_to_rad(angle_deg):
    return np.deg2rad(angle_deg)


def rad_to_deg(angle_rad):
    return np.rad2deg(angle_rad)
