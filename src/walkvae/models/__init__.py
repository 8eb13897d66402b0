"""The conv β-VAE (plain nn.Module), its LightningModule and β schedule; the model directory the train
stage writes is :mod:`walkvae.models.directory` (its files, and the one reader and writer of them).
"""

from __future__ import annotations

from walkvae.models.conv_vae import ConvVAE, kl_divergence

__all__ = ["ConvVAE", "kl_divergence"]
