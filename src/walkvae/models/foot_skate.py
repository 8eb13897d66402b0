"""The foot-skate term of the training loss: how fast a reconstructed foot slides over the ground where the
real foot stands.

A clip's features (``walkvae.features.local_frame``) hold each joint in the body frame of its own frame
and the root's planar velocity and yaw rate, so a foot's motion over the ground is not one channel: it is
the root's step plus the foot's change in the body frame plus the turn of that frame. In the body frame
of frame ``f`` the world displacement of joint ``l`` from ``f`` to ``f + 1`` is

    d_f + R_y(Δθ_f) · l(f + 1) − l(f),   d_f = (v_x, 0, v_z)(f) / fps,  Δθ_f = ω(f) / fps,

the rotation being :func:`walkvae.features.local_frame.rotate_y`'s. :func:`ground_velocity` evaluates
it for a batch in torch (differentiable, float32), :func:`stance_mask` marks the frame steps where the
real foot joint is below its contact height at both ends, and :func:`foot_skate_error` is the mean
squared difference (m²/s²) between the reconstructed and the real foot's ground velocity over those
steps. The mean-squared reconstruction of normalised channels leaves this velocity free to be wrong by
a few centimetres per frame, which is what Q measures as foot skating (README, Training).

That term sees only posterior samples, while generated clips decode latents no window was encoded to.
:func:`own_stance_slide` is the second term for those: the mean squared ground velocity of a decoded
clip's feet over its own stance steps, with no real clip to copy, and the fraction of steps in stance,
which shows the term being met by standing still; :func:`soft_stance_fraction` is what the guard
against that compares with the real clips' (README, Training: prior-sample foot term).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch

from walkvae.features.local_frame import VEL_X, VEL_Z, YAW_RATE
from walkvae.sections import strict_section


def ground_velocity(feats: torch.Tensor, fps: float, joints: Sequence[int]) -> torch.Tensor:
    """Planar world velocity ``[B, T-1, len(joints), 2]`` (x, z in m/s, in the body frame of the first frame
    of each step) of the given joints of features ``feats [B, T, 3J + 3]`` (metres, m/s, rad/s)."""
    index = torch.as_tensor(list(joints), device=feats.device)
    n_joints = (feats.shape[-1] - 3) // 3
    local = feats[..., : 3 * n_joints].unflatten(-1, (n_joints, 3)).index_select(2, index)
    x0, z0 = local[:, :-1, :, 0], local[:, :-1, :, 2]
    x1, z1 = local[:, 1:, :, 0], local[:, 1:, :, 2]
    turn = (feats[:, :-1, YAW_RATE] / fps)[..., None]
    c, s = torch.cos(turn), torch.sin(turn)
    vx = feats[:, :-1, VEL_X, None] + (c * x1 + s * z1 - x0) * fps
    vz = feats[:, :-1, VEL_Z, None] + (-s * x1 + c * z1 - z0) * fps
    return torch.stack([vx, vz], dim=-1)


def contact_margin(feats: torch.Tensor, joints: Sequence[int], heights_m: Sequence[float]) -> torch.Tensor:
    """``[B, T, len(joints)]``: how far (m) joint ``joints[k]`` of ``feats [B, T, 3J + 3]`` is below
    ``heights_m[k]`` above the ground (its body-frame height); positive where it is in contact."""
    if len(joints) != len(heights_m):
        raise ValueError(f"{len(joints)} foot joints but {len(heights_m)} contact heights")
    height = feats[..., [3 * j + 1 for j in joints]]
    return torch.as_tensor(list(heights_m), dtype=feats.dtype, device=feats.device) - height


def stance_mask(feats: torch.Tensor, joints: Sequence[int], heights_m: Sequence[float]) -> torch.Tensor:
    """``[B, T-1, len(joints)]``: joint ``joints[k]`` of ``feats [B, T, 3J + 3]`` is below ``heights_m[k]``
    above the ground (its body-frame height) at both ends of the frame step."""
    low = contact_margin(feats, joints, heights_m) > 0
    return low[:, 1:] & low[:, :-1]


def foot_skate_error(
    rec: torch.Tensor, real: torch.Tensor, fps: float, joints: Sequence[int], heights_m: Sequence[float]
) -> torch.Tensor:
    """Mean over the real clips' stance steps of ‖v_rec − v_real‖² (m²/s²), ``v`` the feet's
    :func:`ground_velocity`; ``rec`` and ``real`` are features ``[B, T, 3J + 3]``. 0 without a stance step."""
    mask = stance_mask(real, joints, heights_m)
    diff = (ground_velocity(rec, fps, joints) - ground_velocity(real, fps, joints)).pow(2).sum(-1)
    return (diff * mask).sum() / mask.sum().clamp(min=1)


def own_stance_slide(
    feats: torch.Tensor, fps: float, joints: Sequence[int], heights_m: Sequence[float]
) -> tuple[torch.Tensor, torch.Tensor]:
    """For clips ``feats [B, T, 3J + 3]`` with no real counterpart: the mean over their own stance steps
    (:func:`stance_mask` of the clips themselves, not differentiated) of the feet's ‖v‖² (m²/s²,
    :func:`ground_velocity`), 0 without a stance step, and the fraction of foot steps in stance."""
    mask = stance_mask(feats.detach(), joints, heights_m)
    slide = ground_velocity(feats, fps, joints).pow(2).sum(-1)
    return (slide * mask).sum() / mask.sum().clamp(min=1), mask.float().mean()


STANCE_SOFTNESS_M = 0.01  # soft_stance_fraction: how far from a contact height a joint counts half in stance


def soft_stance_fraction(feats: torch.Tensor, joints: Sequence[int], heights_m: Sequence[float]) -> torch.Tensor:
    """The share of the feet's frames in stance, differentiable: the mean over clips ``feats [B, T, 3J + 3]``,
    frames and the given joints of sigmoid((contact height − joint height) / :data:`STANCE_SOFTNESS_M`)."""
    return torch.sigmoid(contact_margin(feats, joints, heights_m) / STANCE_SOFTNESS_M).mean()


PRIOR_SAMPLES = ("normal", "shuffled")  # latents of the prior-sample term: N(0, I), or the batch's posterior
# samples with each latent coordinate permuted across the batch (the product of the batch's marginals)


def foot_skate_setting(cfg: Mapping, joint_names: Sequence[str], where: str = "train.loss.foot_skate") -> dict:
    """The terms' settings from their config section (``weight``; ``prior_weight``, ``prior_samples``,
    ``prior_batch`` and ``prior_stance_weight`` of the prior-sample term and its guard; ``left_foot``,
    ``right_foot``, ``contact_heights`` per foot joint, ``fps``) as ``{weight, prior_weight, prior_samples,
    prior_batch, prior_stance_weight, joints, heights, fps}``: joint indices into ``joint_names`` and one
    height per joint. A bad key raises ``ValueError`` naming it."""
    keys = ("weight", "prior_weight", "prior_samples", "prior_batch", "prior_stance_weight", "left_foot",
            "right_foot", "contact_heights", "fps")
    cfg = strict_section(cfg, keys, where)
    for key in ("weight", "prior_weight", "prior_stance_weight"):
        weight = cfg[key]
        if isinstance(weight, bool) or not isinstance(weight, int | float) or not weight >= 0:
            raise ValueError(f"{where}.{key} = {weight!r} must be a number >= 0")
    if cfg["prior_samples"] not in PRIOR_SAMPLES:
        raise ValueError(f"{where}.prior_samples = {cfg['prior_samples']!r} must be one of {', '.join(PRIOR_SAMPLES)}")
    prior_batch = cfg["prior_batch"]
    if isinstance(prior_batch, bool) or not isinstance(prior_batch, int) or prior_batch < 0:
        raise ValueError(f"{where}.prior_batch = {prior_batch!r} must be a whole number >= 0 (0: the batch's size)")
    fps = cfg["fps"]
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not fps > 0:
        raise ValueError(f"{where}.fps = {fps!r} must be a positive number")
    names, joints = list(joint_names), []
    for side in ("left_foot", "right_foot"):
        for name in cfg[side]:
            if name not in names:
                raise ValueError(f"{where}.{side}: {name!r} is no joint of the skeleton ({', '.join(names)})")
            joints.append(names.index(name))
    heights = [h for h in cfg["contact_heights"]]
    longest = max(len(cfg["left_foot"]), len(cfg["right_foot"]))
    if len(heights) < longest or any(isinstance(h, bool) or not isinstance(h, int | float) for h in heights):
        raise ValueError(f"{where}.contact_heights = {heights!r} needs a height (m) for each of a foot's "
                         f"{longest} joints")
    per_joint = [float(h) for h in heights[: len(cfg["left_foot"])] + heights[: len(cfg["right_foot"])]]
    return {"weight": float(cfg["weight"]), "prior_weight": float(cfg["prior_weight"]),
            "prior_samples": cfg["prior_samples"], "prior_batch": prior_batch,
            "prior_stance_weight": float(cfg["prior_stance_weight"]),
            "joints": joints, "heights": per_joint, "fps": float(fps)}
