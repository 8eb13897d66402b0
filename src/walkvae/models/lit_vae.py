"""LightningModule around :class:`~walkvae.models.conv_vae.ConvVAE`: the β-VAE loss and its logging.

Loss per batch: ``total = α·recon + β·kl + γ·l1`` with
- ``recon`` = mean squared error per element of the normalised clip (1.0 ≈ predicting the mean pose),
- ``kl`` = KL(N(μ, σ²) ‖ N(0, I)) per clip (summed over latent dims, averaged over the batch),
- ``l1`` = ‖θ‖₁ of the conv/linear weights.
The raw terms, β and the total are logged as ``train/recon``, ``train/kl``, ``train/l1``, ``train/beta``,
``train/total`` (and ``val/…``), averaged over the epoch. With a unit-variance Gaussian likelihood the
ELBO-weighted β of a textbook β-VAE is ``β_here · T·D / 2`` (T·D = 4026), so β = 1e-3 here ≈ 2 there.
β itself is a buffer (saved in checkpoints) set by :class:`~walkvae.models.beta_schedule.BetaSigmoid`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import lightning as L
import torch
from torch import nn

from walkvae.errors import WalkvaeError
from walkvae.models.conv_vae import ConvVAE, kl_divergence


def build_net(net: Mapping[str, Any] | nn.Module) -> ConvVAE:
    """A ConvVAE from a config mapping (with or without ``_target_``) or an existing module."""
    if isinstance(net, nn.Module):
        return net
    kwargs = {k: v for k, v in dict(net).items() if not k.startswith("_")}
    return ConvVAE(**kwargs)


class NonFiniteLossError(WalkvaeError, RuntimeError):
    """A loss term became NaN or infinite: training stops instead of writing a model of NaN weights."""


class LitVAE(L.LightningModule):
    """Trains a ConvVAE. ``net``: the model config (``conf/model``); ``optimizer``: a ``_partial_`` config
    or a callable ``params -> Optimizer``; ``alpha``/``gamma``: loss weights (β comes from the callback)."""

    def __init__(
        self,
        net: Mapping[str, Any],
        optimizer: Mapping[str, Any] | Callable | None = None,
        alpha: float = 1.0,
        gamma: float = 0.0,
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.net = build_net(net)
        self.register_buffer("beta", torch.tensor(0.0))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)

    def losses(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """x [B, T, D] → the loss terms (scalars): recon, kl, l1, beta, total."""
        mu, logvar = self.net.encode(x)
        x_hat = self.net.decode(self.net.sample_latent(mu, logvar))
        recon = nn.functional.mse_loss(x_hat, x)
        kl = kl_divergence(mu, logvar).mean()
        l1 = self.net.weight_l1()
        beta = self.beta if self.net.variational else torch.zeros_like(self.beta)
        total = self.hparams.alpha * recon + beta * kl + self.hparams.gamma * l1
        return {"recon": recon, "kl": kl, "l1": l1, "beta": beta, "total": total}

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
        return opt(params=self.parameters())
