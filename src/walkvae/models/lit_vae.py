"""LightningModule around :class:`~walkvae.models.conv_vae.ConvVAE`: the β-VAE loss and its logging.

Loss per batch: ``total = α·recon_w + β·kl + λ·tc + γ·l1`` with
- ``recon`` = mean squared error per element of the normalised clip (1.0 ≈ predicting the mean pose), of
  the decoder's raw output (``ConvVAE.decode_raw``: before the output low-pass, which only inference applies);
  ``recon_w`` is the same with the root-velocity channels (the last three: vx, vz, yaw rate) weighted by
  ``root_weight`` (channel weights normalised to mean 1, so ``recon_w = recon`` when the weight is 1),
- ``kl`` = KL(N(μ, σ²) ‖ N(0, I)) per clip (summed over latent dims, averaged over the batch),
- ``tc`` = the total correlation of the aggregate posterior, minibatch-weighted estimate (β-TCVAE): an
  extra penalty ``λ`` (``train.loss.tc``) on the part of the KL that couples latent dimensions, computed
  and logged only when λ > 0,
- ``l1`` = ‖θ‖₁ of the conv/linear weights,
- ``foot`` = the feet's ground-velocity error over the real clips' stance steps (m²/s²,
  :func:`walkvae.models.foot_skate.foot_skate_error`, on the clips mapped back to metres by the
  normaliser's ``feature_stats``), weighted by ``foot_skate["weight"]``, computed and logged only when
  that weight is > 0,
- ``prior_foot`` = the same feet's ‖v‖² over their own stance steps in clips decoded from latents no
  window was encoded to (:func:`walkvae.models.foot_skate.own_stance_slide`; ``foot_skate["prior_samples"]``:
  N(0, I), or the batch's posterior samples with each coordinate permuted across the batch), weighted by
  ``foot_skate["prior_weight"]``; ``prior_contact``, the fraction of those feet's steps in stance, is
  logged beside it; ``stance_gap``, weighted by ``foot_skate["prior_stance_weight"]``, is the guard against
  that term being met by standing still: |soft stance share of those clips − that of the real batch|
  (:func:`walkvae.models.foot_skate.soft_stance_fraction`).
The raw terms, β and the total are logged as ``train/recon``, ``train/kl``, ``train/tc``, ``train/l1``,
``train/beta``, ``train/total`` (and ``val/…``), averaged over the epoch (``tc``, ``foot`` only when weighted). With a
unit-variance Gaussian likelihood the ELBO-weighted β of a textbook β-VAE is ``β_here · T·D / 2``
(T·D = 4026), so β = 1e-3 here ≈ 2 there.
β itself is a buffer (saved in checkpoints) set by :class:`~walkvae.models.beta_schedule.BetaSigmoid`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import lightning as L
import torch
from torch import nn

from walkvae.errors import WalkvaeError
from walkvae.models.conv_vae import kl_divergence, total_correlation
from walkvae.models.foot_skate import foot_skate_error, own_stance_slide, soft_stance_fraction

ROOT_CHANNELS = 3  # the last channels of a clip: root vx, vz and yaw rate (walkvae.features.local_frame)


def build_net(net: Mapping[str, Any] | nn.Module) -> nn.Module:
    """The network: an existing module, or the one a config mapping names (``walkvae.models.directory.build_model``:
    its ``_target_`` instantiated, a ConvVAE without one)."""
    from walkvae.models.directory import build_model

    return net if isinstance(net, nn.Module) else build_model(dict(net))


def channel_weights(n_channels: int, root_weight: float) -> torch.Tensor:
    """Per-channel weights [D] of the reconstruction term: ``root_weight`` on the root-velocity channels,
    1 elsewhere, scaled to mean 1 (so only the balance between body and root changes, not the loss scale)."""
    w = torch.ones(n_channels)
    w[-ROOT_CHANNELS:] = float(root_weight)
    return w / w.mean()


LR_DECAYS = ("none", "cosine")


def lr_factor(step: int, warmup_steps: int, total_steps: int, decay: str) -> float:
    """The learning-rate factor of optimiser step ``step`` (from 0) of ``total_steps``: a linear warm-up,
    (step + 1) / warmup_steps, over the first ``warmup_steps``; then 1 (``decay`` "none"), or a half cosine
    from 1 down to 0 at the last step ("cosine"). Adam's first steps move every weight by about lr whatever
    its gradient; the warm-up keeps them from throwing the posterior log-variance far out before the
    second-moment estimates settle. The decay ends training on a settled model rather than on whichever
    noisy iterate the last step left (README, Training)."""
    if step < warmup_steps:
        return (step + 1) / warmup_steps
    if decay == "none":
        return 1.0
    span = max(1, total_steps - 1 - warmup_steps)
    return 0.5 * (1.0 + math.cos(math.pi * min(1.0, (step - warmup_steps) / span)))


class NonFiniteLossError(WalkvaeError, RuntimeError):
    """A loss term became NaN or infinite: training stops instead of writing a model of NaN weights."""


class LitVAE(L.LightningModule):
    """Trains a ConvVAE. ``net``: the model config (``conf/model``); ``optimizer``: a ``_partial_`` config
    or a callable ``params -> Optimizer``; ``alpha``/``gamma``/``tc``: loss weights (β comes from the
    callback); ``root_weight``: weight of the root-velocity channels in the reconstruction term;
    ``dataset_size``: number of training clips (the total-correlation estimate needs it);
    ``warmup_steps``, ``lr_decay``: the learning-rate schedule of :func:`lr_factor`, stepped per optimiser
    step (0 and "none": a constant lr); ``foot_skate``: ``{weight, joints, heights, fps}``
    (:func:`walkvae.models.foot_skate.foot_skate_setting`), with the normaliser's per-channel
    ``feature_stats`` = (mean, std) when its weight is > 0."""

    def __init__(
        self,
        net: Mapping[str, Any],
        optimizer: Mapping[str, Any] | Callable | None = None,
        alpha: float = 1.0,
        gamma: float = 0.0,
        tc: float = 0.0,
        root_weight: float = 1.0,
        dataset_size: int = 1,
        warmup_steps: int = 0,
        lr_decay: str = "none",
        foot_skate: Mapping[str, Any] | None = None,
        feature_stats: tuple[Any, Any] | None = None,
    ) -> None:
        super().__init__()
        if lr_decay not in LR_DECAYS:
            raise ValueError(f"lr_decay = {lr_decay!r} must be one of {LR_DECAYS}")
        self.save_hyperparameters(ignore=["feature_stats"])
        feet = foot_skate or {}  # a checkpoint from before the prior-sample term lacks its keys: off
        self.foot_weight = float(feet.get("weight", 0.0))
        self.prior_foot_weight = float(feet.get("prior_weight", 0.0))
        self.prior_stance_weight = float(feet.get("prior_stance_weight", 0.0))
        self.prior_batch = int(feet.get("prior_batch", 0))
        self.in_metres = self.foot_weight > 0 or self.prior_foot_weight > 0  # a foot term reads clips in metres
        if self.in_metres and feature_stats is None:
            raise ValueError("foot_skate has a weight > 0 but no feature_stats (mean, std) to map clips to metres")
        self.net = build_net(net)
        if self.in_metres:
            mean, std = (torch.as_tensor(a, dtype=torch.float32).reshape(-1) for a in feature_stats)
            self.register_buffer("feature_mean", mean, persistent=False)
            self.register_buffer("feature_std", std, persistent=False)
        self.register_buffer("beta", torch.tensor(0.0))
        self.register_buffer("channel_weight", channel_weights(self.net.n_channels, root_weight), persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)

    def losses(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """x [B, T, D] → the loss terms (scalars): recon, kl, l1, beta, (tc,) total."""
        mu, logvar = self.net.encode(x)
        z = self.net.sample_latent(mu, logvar)
        x_hat = self.net.decode_raw(z) if hasattr(self.net, "decode_raw") else self.net.decode(z)
        squared = (x_hat - x).pow(2)
        recon = squared.mean()
        recon_w = (squared * self.channel_weight).mean() if self.hparams.root_weight != 1.0 else recon
        kl = kl_divergence(mu, logvar).mean()
        l1 = self.net.weight_l1()
        variational = self.net.variational
        beta = self.beta if variational else torch.zeros_like(self.beta)
        terms = {"recon": recon, "kl": kl, "l1": l1, "beta": beta}
        total = self.hparams.alpha * recon_w + beta * kl + self.hparams.gamma * l1
        if variational and self.hparams.tc > 0:
            terms["tc"] = total_correlation(z, mu, logvar, self.hparams.dataset_size)
            total = total + self.hparams.tc * terms["tc"]
        feet = self.hparams.foot_skate
        real = self.to_metres(x) if self.in_metres else None
        if self.foot_weight > 0:
            terms["foot"] = foot_skate_error(self.to_metres(x_hat), real, feet["fps"], feet["joints"], feet["heights"])
            total = total + self.foot_weight * terms["foot"]
        if self.prior_foot_weight > 0:
            latents = self.unseen_latents(mu, z, feet["prior_samples"], self.prior_batch)
            decoded = self.to_metres(self.net.decode_raw(latents))
            terms["prior_foot"], terms["prior_contact"] = own_stance_slide(decoded, feet["fps"], feet["joints"],
                                                                           feet["heights"])
            total = total + self.prior_foot_weight * terms["prior_foot"]
            if self.prior_stance_weight > 0:
                prior_share, real_share = (soft_stance_fraction(c, feet["joints"], feet["heights"])
                                           for c in (decoded, real))  # fmt: skip
                terms["stance_gap"] = (prior_share - real_share).abs()
                total = total + self.prior_stance_weight * terms["stance_gap"]
        return {**terms, "total": total}

    @staticmethod
    def unseen_latents(mu: torch.Tensor, z: torch.Tensor, samples: str, n: int = 0) -> torch.Tensor:
        """``n`` latents ``[n, C]`` (0 or more than the batch: ``B``) for the prior-sample foot term: N(0, I)
        (``samples`` "normal"), or the posterior samples ``z`` with each coordinate permuted across the batch
        on its own ("shuffled"), the first ``n`` of them. Fewer than ``B`` make the extra decode cheaper."""
        n = z.shape[0] if n <= 0 else min(n, z.shape[0])
        if samples == "normal":
            return torch.randn_like(mu[:n])
        order = torch.argsort(torch.rand(z.shape, device=z.device), dim=0)
        return torch.gather(z, 0, order)[:n]

    def to_metres(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised clips ``[B, T, D]`` back in the features' units (the normaliser's inverse)."""
        return x * self.feature_std + self.feature_mean

    def _shared_step(self, batch: torch.Tensor | tuple, stage: str) -> torch.Tensor:
        x = batch[0] if isinstance(batch, tuple | list) else batch
        terms = self.losses(x)
        if not torch.isfinite(terms["total"]):
            values = ", ".join(f"{k} {float(v.detach()):g}" for k, v in terms.items())
            raise NonFiniteLossError(f"{stage} loss is not finite at epoch {self.current_epoch} ({values}); "
                                     "check train.loss, train.beta and train.optimizer")
        self.log_dict(
            {f"{stage}/{k}": v.detach() for k, v in terms.items()},
            on_step=False,
            on_epoch=True,
            batch_size=x.shape[0],
            sync_dist=True,  # under DDP the epoch mean over every rank's share, not rank 0's
        )
        return terms["total"]

    def training_step(self, batch, batch_idx: int) -> torch.Tensor:
        return self._shared_step(batch, "train")

    def validation_step(self, batch, batch_idx: int) -> torch.Tensor:
        return self._shared_step(batch, "val")

    def test_step(self, batch, batch_idx: int) -> torch.Tensor:
        return self._shared_step(batch, "test")

    def configure_optimizers(self):
        opt = self.hparams.optimizer
        if opt is None:
            return torch.optim.Adam(self.parameters(), lr=1e-3)
        if not callable(opt):
            from hydra.utils import instantiate

            opt = instantiate(opt)  # `_partial_: true` → functools.partial(Optimizer, lr=…)
        optimizer = opt(params=self.parameters())
        warmup, decay = self.hparams.warmup_steps, self.hparams.lr_decay
        if not warmup and decay == "none":
            return optimizer
        total = int(self.trainer.estimated_stepping_batches) if decay != "none" else 0
        schedule = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda step: lr_factor(step, warmup, total, decay))
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": schedule, "interval": "step"}}
