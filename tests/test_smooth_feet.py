"""The decoder's output low-pass (``model.output_smoothing``) and the foot-skate loss term
(``train.loss.foot_skate``): the kinematics agree with the features' own integration, the term sees a
sliding stance foot and nothing else, and both enter training only where configured."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from walkvae.common_skeleton import common_skeleton
from walkvae.features.local_frame import integrate, rotate_y
from walkvae.models.conv_vae import ConvVAE, gaussian_kernel, low_pass, smooth_time
from walkvae.models.foot_skate import (
    foot_skate_error,
    foot_skate_setting,
    ground_velocity,
    own_stance_slide,
    soft_stance_fraction,
    stance_mask,
)
from walkvae.models.lit_vae import LitVAE

FPS = 60.0
FEET = [3, 4, 7, 8]  # LeftFoot, LeftToeBase, RightFoot, RightToeBase of the common skeleton
NET = {"channels": [8, 8, 8], "filter_width": 5, "latent_dim": 4, "dropout": 0.0}


def random_features(seed: int, frames: int = 61) -> np.ndarray:
    rng = np.random.default_rng(seed)
    feats = rng.normal(size=(frames, 66)) * 0.3
    feats[:, -1] *= 3.0  # turning fast enough that ignoring the turn would show
    return feats


def standing_walker(frames: int = 61) -> np.ndarray:
    """Features of a body walking forward at 1.2 m/s whose left foot stands still on the ground while the
    right foot swings 20 cm above it."""
    feats = np.zeros((frames, 66))
    t = np.arange(frames) / FPS
    feats[:, 3 * 3 + 0], feats[:, 3 * 3 + 2] = 0.1, 0.3 - 1.2 * t  # planted: moves back in the body frame
    feats[:, 3 * 4 + 0], feats[:, 3 * 4 + 2] = 0.1, 0.45 - 1.2 * t
    feats[:, 3 * 3 + 1], feats[:, 3 * 4 + 1] = 0.07, 0.03
    for j in (7, 8):
        feats[:, 3 * j + 0], feats[:, 3 * j + 1], feats[:, 3 * j + 2] = -0.1, 0.2, 1.2 * t
    feats[:, -3], feats[:, -2] = 0.0, 1.2
    return feats


# ---------------------------------------------------------------------------------------- kinematics


def test_ground_velocity_is_the_integrated_world_motion_in_the_body_frame():
    feats = random_features(0)
    world = integrate(feats, FPS)
    yaw = np.concatenate([[0.0], np.cumsum(feats[:-1, -1] / FPS)])
    expected = rotate_y(np.diff(world, axis=0) * FPS, -yaw[:-1, None])[:, FEET]
    got = ground_velocity(torch.tensor(feats[None]), FPS, FEET).numpy()[0]
    np.testing.assert_allclose(got[..., 0], expected[..., 0], atol=1e-10)
    np.testing.assert_allclose(got[..., 1], expected[..., 2], atol=1e-10)


def test_a_planted_foot_has_no_ground_velocity_and_only_it_is_in_stance():
    feats = torch.tensor(standing_walker()[None])
    velocity = ground_velocity(feats, FPS, FEET)[0]
    assert velocity[:, :2].abs().max() < 1e-9  # the left foot stands
    assert torch.allclose(velocity[:, 2:, 1], torch.full_like(velocity[:, 2:, 1], 2.4))  # the right swings
    mask = stance_mask(feats, FEET, [0.083, 0.049, 0.083, 0.049])[0]
    assert mask.shape == (60, 4) and bool(mask[:, :2].all()) and not bool(mask[:, 2:].any())


def test_foot_skate_error_is_the_stance_feet_slide_squared_and_differentiable():
    real = torch.tensor(standing_walker()[None])
    heights = [0.083, 0.049, 0.083, 0.049]
    assert float(foot_skate_error(real, real, FPS, FEET, heights)) == 0.0
    sliding = real.clone()
    sliding[..., 3 * 3 + 2] += torch.arange(61, dtype=real.dtype) * 0.5 / FPS  # the left ankle slides 0.5 m/s
    swinging = real.clone()
    swinging[..., 3 * 7 + 2] += torch.arange(61, dtype=real.dtype) * 0.5 / FPS  # the right ankle, in the air
    # one of the two stance joints slides at 0.5 m/s: the mean over stance steps is 0.25² · 2 / 2
    assert float(foot_skate_error(sliding, real, FPS, FEET, heights)) == pytest.approx(0.125, rel=1e-9)
    assert float(foot_skate_error(swinging, real, FPS, FEET, heights)) == 0.0
    rec = sliding.clone().requires_grad_(True)
    foot_skate_error(rec, real, FPS, FEET, heights).backward()
    assert rec.grad[..., 3 * 3 + 2].abs().sum() > 0 and rec.grad[..., 3 * 7 + 2].abs().sum() == 0


def test_own_stance_slide_sees_a_sliding_stance_foot_and_counts_the_stance_steps():
    heights = [0.083, 0.049] * 2
    walker = torch.tensor(standing_walker()[None])
    slide, contact = own_stance_slide(walker, FPS, FEET, heights)
    assert float(slide) < 1e-16 and float(contact) == pytest.approx(0.5)  # the left foot's two joints stand
    sliding = walker.clone()
    sliding[..., -2] += 0.5  # the whole body 0.5 m/s faster: the planted foot now slides at 0.5 m/s
    assert float(own_stance_slide(sliding, FPS, FEET, heights)[0]) == pytest.approx(0.25, rel=1e-9)
    airborne = walker.clone()
    airborne[..., [3 * j + 1 for j in FEET]] = 0.3
    assert own_stance_slide(airborne, FPS, FEET, heights) == (0.0, 0.0)


def test_soft_stance_fraction_is_the_stance_share_and_pulls_a_frozen_foot_up():
    heights = [0.083, 0.049] * 2
    walker = torch.tensor(standing_walker()[None])
    def sigmoid(v):
        return 1.0 / (1.0 + np.exp(-v))

    planted = (sigmoid((0.083 - 0.07) / 0.01) + sigmoid((0.049 - 0.03) / 0.01)) / 4  # the swinging foot: ~0
    assert float(soft_stance_fraction(walker, FEET, heights)) == pytest.approx(planted, abs=1e-4)
    frozen = walker.clone().requires_grad_(True)
    soft_stance_fraction(frozen, FEET, heights).backward()
    assert frozen.grad[..., 3 * 3 + 1].sum() < 0  # raising the planted ankle lowers the share


def test_foot_skate_setting_reads_the_joints_and_names_a_bad_key():
    names = common_skeleton().names
    cfg = {"weight": 0.5, "prior_weight": 0.2, "prior_samples": "shuffled", "prior_batch": 16,
           "prior_stance_weight": 0.1, "left_foot": ["LeftFoot", "LeftToeBase"],
           "right_foot": ["RightFoot", "RightToeBase"],
           "contact_heights": [0.083, 0.049], "fps": 60.0}
    assert foot_skate_setting(cfg, names) == {"weight": 0.5, "prior_weight": 0.2, "prior_samples": "shuffled",
                                              "prior_batch": 16, "prior_stance_weight": 0.1, "joints": FEET,
                                              "heights": [0.083, 0.049] * 2, "fps": 60.0}
    for bad, key in [({"weight": -1}, "weight"), ({"left_foot": ["LeftHoof"]}, "left_foot: 'LeftHoof'"),
                     ({"contact_heights": [0.08]}, "contact_heights"), ({"fps": 0}, "fps"),
                     ({"prior_weight": True}, "prior_weight"), ({"prior_samples": "uniform"}, "prior_samples"),
                     ({"prior_stance_weight": -0.1}, "prior_stance_weight"), ({"prior_batch": 1.5}, "prior_batch"),
                     ({"prior_batch": -1}, "prior_batch")]:
        with pytest.raises(ValueError, match=f"train.loss.foot_skate.{key}"):
            foot_skate_setting({**cfg, **bad}, names)


@pytest.mark.parametrize("experiment, on", [([], True), (["experiment=paper"], False),
                                            (["experiment=cmu_bandai"], False), (["experiment=ae"], False),
                                            (["experiment=[cmu_bandai,ae]"], False)])
def test_the_prior_foot_term_is_on_with_its_guard_only_in_the_synthetic_default(experiment, on):
    """The default chosen by three seeds of claims; off where it was never tested or no prior exists."""
    from walkvae.config import compose

    train = compose(experiment)["train"]
    feet = train["loss"]["foot_skate"]
    assert (feet["prior_weight"] > 0) is on
    if on:
        assert feet["prior_stance_weight"] > 0 and 0 < feet["prior_batch"] < train["data"]["batch_size"]


# ----------------------------------------------------------------------------------- output low-pass


def test_low_pass_keeps_a_constant_and_a_slow_wave_and_removes_frame_to_frame_noise():
    kernel = gaussian_kernel(1.0)
    assert kernel.numel() == 7 and torch.isclose(kernel.sum(), torch.tensor(1.0))
    t = torch.arange(61, dtype=torch.float32)
    slow = torch.sin(2 * torch.pi * t / 61.0)  # one stride a second
    zigzag = (-1.0) ** t  # the highest frequency 60 fps carries
    x = torch.stack([torch.full_like(t, 3.0), slow, zigzag])[None]
    y = smooth_time(x, kernel)[0]
    assert y.shape == (3, 61) and torch.allclose(y[0], x[0, 0])
    assert (y[1] - slow).abs().max() < 0.01  # the edges too: a stride's curve is not bent at the clip's ends
    assert y[2, 3:-3].abs().max() < 0.02  # 1.4 % of the frame-to-frame zigzag is left inside the clip
    assert torch.allclose(y[:, [0, -1]], x[0][:, [0, -1]])  # the point reflection keeps the end frames
    line = smooth_time((0.1 * t - 2.0).view(1, 1, -1), kernel)[0, 0]
    assert torch.allclose(line, 0.1 * t - 2.0, atol=1e-5)
    clips = np.stack([x[0].numpy().T, x[0].numpy().T])  # [N, T, D] as the evaluation holds them
    np.testing.assert_allclose(low_pass(clips, 1.0)[1], y.numpy().T, atol=1e-6)


def test_output_smoothing_low_passes_the_decoder_and_loads_older_weights():
    torch.manual_seed(0)
    plain = ConvVAE(**NET).eval()
    smooth = ConvVAE(**NET, output_smoothing=1.0).eval()
    smooth.load_state_dict(plain.state_dict())  # the kernel is derived, not saved: same keys
    z = torch.randn(5, 4)
    expected = smooth_time(plain.decode(z).transpose(1, 2), gaussian_kernel(1.0)).transpose(1, 2)
    assert torch.allclose(smooth.decode(z), expected, atol=1e-6)
    assert not torch.allclose(smooth.decode(z), plain.decode(z), atol=1e-3)
    assert torch.equal(smooth.decode_raw(z), plain.decode(z))


def test_training_fits_the_unfiltered_output():
    """Fitted through the low-pass, a decoder may grow the frame-to-frame content the filter removes."""
    torch.manual_seed(0)
    lit = LitVAE(net={**NET, "output_smoothing": 1.5}).eval()
    x = torch.randn(4, 61, 66)
    raw = lit.net.decode_raw(lit.net.encode(x)[0])
    assert torch.isclose(lit.losses(x)["recon"], (raw - x).pow(2).mean())
    assert not torch.isclose(lit.losses(x)["recon"], (lit.net.decode(lit.net.encode(x)[0]) - x).pow(2).mean())
    with pytest.raises(ValueError, match="output_smoothing"):
        ConvVAE(**NET, output_smoothing=-1.0)


# -------------------------------------------------------------------------------------- in the loss


def test_foot_term_enters_the_total_only_when_weighted():
    torch.manual_seed(0)
    mean, std = np.zeros(66), np.full(66, 0.5)
    feet = {"weight": 2.0, "joints": FEET, "heights": [0.083, 0.049] * 2, "fps": FPS}
    x = torch.tensor(standing_walker()[None] / 0.5, dtype=torch.float32).repeat(4, 1, 1)
    plain = LitVAE(net=NET).eval()
    assert "foot" not in plain.losses(x)
    lit = LitVAE(net=NET, foot_skate=feet, feature_stats=(mean, std)).eval()
    lit.load_state_dict(plain.state_dict())
    t, p = lit.losses(x), plain.losses(x)
    x_hat = lit.net.decode(lit.net.encode(x)[0])
    assert torch.isclose(t["foot"], foot_skate_error(x_hat * 0.5, x * 0.5, FPS, FEET, feet["heights"]))
    assert torch.isclose(t["total"], p["total"] + 2.0 * t["foot"])
    with pytest.raises(ValueError, match="feature_stats"):
        LitVAE(net=NET, foot_skate=feet)


@pytest.mark.parametrize("samples", ["normal", "shuffled"])
def test_prior_foot_term_decodes_unseen_latents_and_enters_the_total_only_when_weighted(samples):
    mean, std = np.zeros(66), np.full(66, 0.5)
    feet = {"weight": 0.0, "prior_weight": 3.0, "prior_samples": samples, "prior_stance_weight": 0.0,
            "joints": FEET, "heights": [0.083, 0.049] * 2, "fps": FPS}
    x = torch.tensor(standing_walker()[None] / 0.5, dtype=torch.float32).repeat(4, 1, 1)
    plain = LitVAE(net=NET).eval()
    assert "prior_foot" not in plain.losses(x)
    lit = LitVAE(net=NET, foot_skate=feet, feature_stats=(mean, std)).eval()
    lit.load_state_dict(plain.state_dict())
    torch.manual_seed(1)
    t = lit.losses(x)
    torch.manual_seed(1)
    mu, logvar = lit.net.encode(x)
    z = lit.net.sample_latent(mu, logvar)
    latents = LitVAE.unseen_latents(mu, z, samples)
    slide, contact = own_stance_slide(lit.net.decode_raw(latents) * 0.5, FPS, FEET, feet["heights"])
    assert torch.isclose(t["prior_foot"], slide) and torch.isclose(t["prior_contact"], contact)
    assert torch.isclose(t["total"], plain.losses(x)["total"] + 3.0 * t["prior_foot"])
    assert "foot" not in t and "stance_gap" not in t  # the posterior term and the guard have weight 0
    guarded = LitVAE(net=NET, foot_skate={**feet, "prior_stance_weight": 0.5}, feature_stats=(mean, std)).eval()
    guarded.load_state_dict(plain.state_dict())
    torch.manual_seed(1)
    g = guarded.losses(x)
    gap = abs(soft_stance_fraction(lit.net.decode_raw(latents) * 0.5, FEET, feet["heights"])
              - soft_stance_fraction(x * 0.5, FEET, feet["heights"]))  # fmt: skip
    assert torch.isclose(g["stance_gap"], gap) and torch.isclose(g["total"], t["total"] + 0.5 * gap)


def test_shuffled_latents_keep_each_coordinates_values_and_mix_the_windows():
    torch.manual_seed(0)
    z = torch.arange(64, dtype=torch.float32).reshape(16, 4)
    shuffled = LitVAE.unseen_latents(torch.zeros_like(z), z, "shuffled")
    assert torch.equal(shuffled.sort(dim=0).values, z)  # each coordinate is a permutation of its column
    rows = {tuple((r % 4).tolist()) for r in shuffled.long()}
    assert len(rows) == 1 and not torch.equal(shuffled, z)  # columns moved on their own
    assert not all(len({int(v) // 4 for v in r}) == 1 for r in shuffled.long())  # rows mix windows


@pytest.mark.parametrize("samples", ["normal", "shuffled"])
def test_prior_batch_decodes_that_many_latents_and_all_of_them_by_default(samples):
    torch.manual_seed(0)
    mu, z = torch.zeros(8, 4), torch.randn(8, 4)
    assert LitVAE.unseen_latents(mu, z, samples, 3).shape == (3, 4)
    assert LitVAE.unseen_latents(mu, z, samples, 0).shape == (8, 4)
    assert LitVAE.unseen_latents(mu, z, samples, 50).shape == (8, 4)  # never more than the batch
    torch.manual_seed(5)
    whole = LitVAE.unseen_latents(mu, z, samples)
    torch.manual_seed(5)
    assert torch.equal(LitVAE.unseen_latents(mu, z, samples, 8), whole)  # 0 and B draw the same latents
    mean, std = np.zeros(66), np.full(66, 0.5)
    feet = {"weight": 0.0, "prior_weight": 1.0, "prior_samples": samples, "prior_batch": 2, "prior_stance_weight": 0.0,
            "joints": FEET, "heights": [0.083, 0.049] * 2, "fps": FPS}
    x = torch.tensor(standing_walker()[None] / 0.5, dtype=torch.float32).repeat(4, 1, 1)
    lit = LitVAE(net=NET, foot_skate=feet, feature_stats=(mean, std)).eval()
    torch.manual_seed(1)
    t = lit.losses(x)
    torch.manual_seed(1)
    mu, logvar = lit.net.encode(x)
    latents = LitVAE.unseen_latents(mu, lit.net.sample_latent(mu, logvar), samples, 2)
    slide, _ = own_stance_slide(lit.net.decode_raw(latents) * 0.5, FPS, FEET, feet["heights"])
    assert latents.shape[0] == 2 and torch.isclose(t["prior_foot"], slide)


def test_loss_figure_adds_the_foot_panel_only_for_a_history_with_foot_terms(tmp_path):
    from PIL import Image

    from walkvae.models.plots import plot_loss_curves

    plain = [{"epoch": e, "train/recon": 1.0 / (e + 1), "val/recon": 1.1 / (e + 1), "train/kl": 5.0 + e,
              "val/kl": 5.0 + e, "train/beta": 1e-4 * e} for e in range(5)]
    feet = [{**r, "train/foot": 0.1, "val/foot": 0.2, "train/prior_foot": 0.05, "val/prior_foot": 0.06,
             "train/prior_contact": 0.7} for r in plain]
    sizes = {name: Image.open(plot_loss_curves(h, tmp_path / f"{name}.png")).size for name, h in
             (("plain", plain), ("feet", feet))}
    assert sizes["feet"][0] == sizes["plain"][0] and sizes["feet"][1] > sizes["plain"][1] * 1.3
