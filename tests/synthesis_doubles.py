"""Test doubles for the synthesis tests: a procedural walker on the common skeleton, a VAE-shaped module
whose ``decode`` returns that walker's (normalised) features, a mean/std normaliser and slider basis.

The walker's gait phase is ``atan2(z1, z0)``, so negating latents 0 and 1 (the paper's leading-leg swap
for this basis) shifts it by half a cycle; a clip spans 1.5 cycles, so the swap makes a clip start where
the previous one ended.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from conf_sections import conf_section
from walkvae.common_skeleton import common_skeleton
from walkvae.features import local_frame
from walkvae.motion import quat
from walkvae.motion.fk import fk
from walkvae.synthesis.decode import SliderBasis, Synthesizer
from walkvae.synthesis.export import ExportOptions, skeleton_conf_parts

FPS = 60.0
FRAMES = 61
LATENT = 20
PERIOD = 1.0 / 1.5  # seconds per gait cycle
PARENTS = skeleton_conf_parts(None)[1]
OFFSETS = np.array([
    [0, 0.95, 0], [0.09, -0.05, 0], [0, -0.42, 0], [0, -0.41, 0], [0, -0.06, 0.13],
    [-0.09, -0.05, 0], [0, -0.42, 0], [0, -0.41, 0], [0, -0.06, 0.13],
    [0, 0.12, 0], [0, 0.25, 0], [0, 0.2, 0], [0, 0.1, 0.02],
    [0.18, 0.15, 0], [0.28, 0, 0], [0.25, 0, 0], [0.08, 0, 0],
    [-0.18, 0.15, 0], [-0.28, 0, 0], [-0.25, 0, 0], [-0.08, 0, 0],
])


def walker_positions(phase: float, stride: float = 0.5, turn_rate: float = 0.0, frames: int = FRAMES) -> np.ndarray:
    """Global positions ``[frames, 21, 3]`` of a rigid procedural walker facing +Z at frame 0."""
    t = np.arange(frames) / FPS
    w = 2 * np.pi / PERIOD * t + phase
    yaw = turn_rate * t
    rot = np.tile(quat.identity(), (frames, 21, 1))
    x_axis, z_axis = np.array([1.0, 0, 0]), np.array([0, 0, 1.0])
    rot[:, 0] = quat.from_yaw(yaw)
    swing = stride * np.sin(w)
    rot[:, 1] = quat.from_axis_angle(x_axis, -swing)
    rot[:, 5] = quat.from_axis_angle(x_axis, swing)
    rot[:, 2] = quat.from_axis_angle(x_axis, 0.3 + 0.3 * np.sin(w + 1.0))
    rot[:, 6] = quat.from_axis_angle(x_axis, 0.3 + 0.3 * np.sin(w + np.pi + 1.0))
    rot[:, 13] = quat.from_axis_angle(z_axis, -1.2 + 0.1 * np.sin(w))
    rot[:, 17] = quat.from_axis_angle(z_axis, 1.2 + 0.1 * np.sin(w))
    rot[:, 14] = quat.from_axis_angle(np.array([0, 1.0, 0]), 0.4 + 0.2 * np.sin(w))
    rot[:, 18] = quat.from_axis_angle(np.array([0, 1.0, 0]), -0.4 - 0.2 * np.sin(w))
    rot[:, 12] = quat.from_axis_angle(x_axis, 0.1 * np.sin(2 * w))
    speed = 1.6 * stride / 0.5
    forward = np.stack([np.sin(yaw), np.zeros_like(t), np.cos(yaw)], axis=-1)
    root = np.cumsum(forward * speed / FPS, axis=0) - forward[:1] * speed / FPS
    local = np.broadcast_to(OFFSETS, (frames, 21, 3)).copy()
    local[:, 0] = root
    local[:, 0, 1] = 0.95 + 0.02 * np.cos(2 * w)
    return fk(rot, local, PARENTS)[1]


ROLES = local_frame.JointRoles.from_names(common_skeleton().names, conf_section("features.joints"))
EXPORT = ExportOptions.from_params(conf_section("synthesis.export"))  # the BVH export options of conf/


def encode_features(positions: np.ndarray) -> np.ndarray:
    """The 66-dof features ``[F, 66]`` of global positions (the features stage's own function)."""
    return local_frame.features(positions, FPS, ROLES)[0]


class Normalizer:
    def __init__(self, mean: np.ndarray, std: np.ndarray):
        self.mean, self.std = mean, std

    def apply(self, x):
        return (x - self.mean) / self.std

    def invert(self, x):
        return x * self.std + self.mean


class WalkerVAE(torch.nn.Module):
    """``decode(z [B, 20]) -> [B, 61, 66]`` normalised features of the procedural walker."""

    def __init__(self, normalizer: Normalizer):
        super().__init__()
        self.normalizer = normalizer
        self.dummy = torch.nn.Parameter(torch.zeros(1))

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        out = []
        for row in z.detach().double().numpy():
            phase = float(np.arctan2(row[1], row[0]))
            stride = 0.3 + 0.1 * float(np.tanh(np.hypot(row[0], row[1])))
            out.append(self.normalizer.apply(encode_features(walker_positions(phase, stride, 0.4 * float(row[2])))))
        return torch.as_tensor(np.stack(out), dtype=torch.float32)


DIAL_FACTORS = ("step_left", "step_right", "turning", "cos_phase", "sin_phase")


def make_synthesizer(phase_radius: float | None = None, calibrated: bool = False) -> Synthesizer:
    """The procedural walker's synthesizer: 3 PCA-like sliders, or with ``phase_radius`` 5 fitted ones
    whose last two (the stride phase) are a dial of that radius; ``calibrated``: the three factor sliders
    read 60 cm + 8 cm, 60 cm + 8 cm and 0 + 20 deg/s per unit."""
    feats = encode_features(walker_positions(0.0))
    normalizer = Normalizer(feats.mean(axis=0), feats.std(axis=0) + 0.1)
    if phase_radius is None:
        sliders = SliderBasis(np.eye(3, LATENT), np.zeros(LATENT), np.ones(3))
    else:
        sliders = SliderBasis(np.eye(5, LATENT), np.zeros(LATENT), np.ones(5), method="regression+decoupled",
                              factors=DIAL_FACTORS, factor_sd=np.array([0.08, 0.08, 20.0, 0.7, 0.7]),
                              phase_radius=phase_radius)  # fmt: skip
        if calibrated:
            per_unit, offset = np.array([0.08, 0.08, 20.0]), np.array([0.6, 0.6, 0.0])
            sliders = replace(sliders, unit_offset=offset, effect_per_unit=per_unit)
    return Synthesizer(WalkerVAE(normalizer), normalizer, sliders, fps=FPS)
