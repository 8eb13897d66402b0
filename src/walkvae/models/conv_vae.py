"""The paper's temporal convolutional (β-)VAE over normalised one-second clips, as a plain ``nn.Module``.

Shapes: a clip batch is ``x [B, T, D]`` (T = 61 frames, D = 66 channels, normalised space); the latent is
``z [B, c]`` (c = ``latent_dim``, 20 by default).

Encoder: 3 × (dropout → Conv1d along time, ``same`` padding → ReLU → max-pool ×2), then two fully
connected heads for μ and log σ² (``logvar`` = 2 log σ). Decoder: fully connected → ReLU → reshape →
3 × (nearest-neighbour upsample ×2, i.e. inverse pooling that copies the nearest unit in time → dropout →
Conv1d), ReLU after the first two convolutions, the last one linear.

Odd lengths: three ×2 poolings need a length divisible by 8, so the encoder pads the 61 frames to 64 by
repeating edge frames (1 at the start, 2 at the end), the pools go 64 → 32 → 16 → 8, the decoder upsamples
8 → 16 → 32 → 64 and crops the same frames off again, so the output has exactly ``n_frames`` frames.

Output smoothing: ``output_smoothing`` = σ > 0 (frames) ends the decoder with a fixed, unlearned Gaussian
low-pass along time, the same for every channel (edges padded by point reflection). A decoder that
fits poses closely still leaves sub-millimetre frame-to-frame noise, and at 60 fps that noise alone nearly
doubles the clips' acceleration and multiplies their jerk (README, Training); σ = 1 frame removes it while
barely touching a real clip (body-local error 0.08 cm on the synthetic test clips). The training loss is
computed on the unfiltered output (:meth:`ConvVAE.decode_raw`), so the filter is an inference step that
the decoder never learns to lean on. 0 = off (the paper's).

Filter width: one width for all six convolutions (``filter_width``, default 25 as in Holden et al. 2016).
The receptive field of a deepest encoder unit is 7·w + 1 frames (176 for w = 25, 64 for w = 9), so every
width of the sweep (9, 15, 25) lets each deepest unit see the whole 61-frame clip, as the paper asks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

N_POOL = 3


def padded_length(n_frames: int) -> int:
    """Smallest multiple of 2**N_POOL ≥ n_frames (61 → 64)."""
    step = 2**N_POOL
    return -(-n_frames // step) * step


def time_padding(n_frames: int) -> tuple[int, int]:
    """(start, end) frames the encoder adds and the decoder removes again (61 → (1, 2))."""
    extra = padded_length(n_frames) - n_frames
    return extra // 2, extra - extra // 2


def receptive_field(filter_width: int) -> int:
    """Frames seen by one unit after the last encoder pooling: 7·w + 1 for three conv + pool ×2 layers."""
    field, jump = 1, 1
    for _ in range(N_POOL):
        field += (filter_width - 1) * jump  # conv
        field += jump  # max-pool of 2
        jump *= 2
    return field


def gaussian_kernel(sigma: float) -> torch.Tensor:
    """The normalised Gaussian taps ``[2r + 1]`` of standard deviation ``sigma`` frames, r = ⌈3σ⌉."""
    radius = max(1, math.ceil(3.0 * sigma))
    t = torch.arange(-radius, radius + 1, dtype=torch.float32)
    taps = torch.exp(-0.5 * (t / sigma) ** 2)
    return taps / taps.sum()


def smooth_time(x: torch.Tensor, kernel: torch.Tensor) -> torch.Tensor:
    """``x [B, D, T]`` low-passed along time by ``kernel [K]`` (K odd, T > K // 2), each channel alone; same
    shape out. The ends are padded by point reflection through the edge frames (2·x₀ − x_k): a straight
    line passes unchanged, and the first and last frames keep their values instead of being pulled towards
    the clip's inside (a stride's curve is not flattened where clips are appended)."""
    radius = (kernel.numel() - 1) // 2
    channels = x.shape[1]
    start, end = x[..., :1], x[..., -1:]
    before = 2 * start - x[..., 1 : radius + 1].flip(-1)
    after = 2 * end - x[..., -radius - 1 : -1].flip(-1)
    padded = torch.cat([before, x, after], dim=-1)
    weight = kernel.to(x.dtype).view(1, 1, -1).expand(channels, 1, -1)
    return nn.functional.conv1d(padded, weight, groups=channels)


def low_pass(clips: np.ndarray, sigma: float) -> np.ndarray:
    """Clips ``[N, T, D]`` (any units) through the decoder's output low-pass of σ = ``sigma`` frames."""
    x = torch.as_tensor(np.asarray(clips, dtype=np.float64)).transpose(1, 2)
    return smooth_time(x, gaussian_kernel(sigma)).transpose(1, 2).numpy()


def kl_divergence(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(N(μ, σ²) ‖ N(0, I)) per clip: ½ Σ_c (μ² + σ² − 1 − log σ²). mu, logvar [B, c] → [B]."""
    return 0.5 * torch.sum(mu.pow(2) + logvar.exp() - 1.0 - logvar, dim=1)


def total_correlation(z: torch.Tensor, mu: torch.Tensor, logvar: torch.Tensor, dataset_size: int) -> torch.Tensor:
    """Minibatch-weighted estimate of the total correlation KL(q(z) ‖ Π_d q(z_d)) (β-TCVAE, Chen et al. 2018).

    ``z`` [B, c] are samples of q(z | x) for the batch whose posteriors are N(``mu``, exp ``logvar``);
    ``dataset_size`` is the number of training clips N. q(z) is estimated from the batch as
    ``1/(B·N) Σ_j q(z | x_j)``, per dimension likewise. Returns the batch mean (a scalar, nats).
    """
    batch, dims = z.shape
    log_norm = math.log(batch * max(int(dataset_size), batch))
    diff = z[:, None, :] - mu[None, :, :]  # [B (sample i), B (posterior j), c]
    log_q = -0.5 * (math.log(2 * math.pi) + logvar[None, :, :] + diff.pow(2) * torch.exp(-logvar[None, :, :]))
    log_qz = torch.logsumexp(log_q.sum(dim=2), dim=1) - log_norm
    log_prod_qz = (torch.logsumexp(log_q, dim=1) - log_norm).sum(dim=1)
    return (log_qz - log_prod_qz).mean()


class ConvVAE(nn.Module):
    """Temporal conv VAE. ``variational=False`` makes it the plain autoencoder baseline (no sampling).

    Args:
        n_frames: clip length T (61).
        n_channels: degrees of freedom per frame D (66).
        latent_dim: c, the latent size (20).
        filter_width: temporal kernel width of every convolution (frames).
        channels: output channels of the three encoder convolutions; the decoder mirrors them.
        dropout: dropout probability before every convolution (the paper's 0.2; conf/model: 0).
        variational: sample z = μ + σ·ε in training (True) or use z = μ always (False, plain AE).
        output_smoothing: σ (frames) of the fixed Gaussian low-pass that ends the decoder; 0 = none.
    """

    def __init__(
        self,
        n_frames: int = 61,
        n_channels: int = 66,
        latent_dim: int = 20,
        filter_width: int = 25,
        channels: Sequence[int] = (32, 64, 64),
        dropout: float = 0.2,
        variational: bool = True,
        output_smoothing: float = 0.0,
    ) -> None:
        super().__init__()
        if output_smoothing < 0:
            raise ValueError(f"model.output_smoothing must be >= 0 frames, got {output_smoothing}")
        channels = [int(c) for c in channels]
        if len(channels) != N_POOL:
            raise ValueError(f"model.channels needs {N_POOL} entries, got {channels}")
        self.n_frames, self.n_channels, self.latent_dim = int(n_frames), int(n_channels), int(latent_dim)
        self.filter_width, self.channels, self.variational = int(filter_width), channels, bool(variational)
        self.pad = time_padding(self.n_frames)
        self.bottom_len = padded_length(self.n_frames) // 2**N_POOL
        w = self.filter_width

        enc: list[nn.Module] = []
        c_in = self.n_channels
        for c_out in channels:
            enc += [nn.Dropout(dropout), nn.Conv1d(c_in, c_out, w, padding="same"), nn.ReLU(), nn.MaxPool1d(2)]
            c_in = c_out
        self.encoder = nn.Sequential(*enc)
        flat = channels[-1] * self.bottom_len
        self.fc_mu = nn.Linear(flat, self.latent_dim)
        self.fc_logvar = nn.Linear(flat, self.latent_dim) if self.variational else None

        self.fc_dec = nn.Linear(self.latent_dim, flat)
        dec: list[nn.Module] = []
        outs = [*channels[-2::-1], self.n_channels]  # 64 → 32 → 66 for the default (32, 64, 64)
        c_in = channels[-1]
        for i, c_out in enumerate(outs):
            dec += [nn.Upsample(scale_factor=2, mode="nearest"), nn.Dropout(dropout),
                    nn.Conv1d(c_in, c_out, w, padding="same")]
            if i < len(outs) - 1:
                dec.append(nn.ReLU())
            c_in = c_out
        self.decoder = nn.Sequential(*dec)
        self.output_smoothing = float(output_smoothing)
        # derived from the config, so not saved: models trained before it load unchanged
        taps = gaussian_kernel(self.output_smoothing) if self.output_smoothing > 0 else torch.ones(1)
        self.register_buffer("smoothing_kernel", taps, persistent=False)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Glorot-uniform ("fan-in/fan-out") weights, zero biases."""
        for m in self.modules():
            if isinstance(m, nn.Conv1d | nn.Linear):
                nn.init.xavier_uniform_(m.weight)
                nn.init.zeros_(m.bias)

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """x [B, T, D] → (mu [B, c], logvar [B, c]); logvar is zeros for the plain autoencoder."""
        h = x.transpose(1, 2)  # [B, D, T]
        h = nn.functional.pad(h, self.pad, mode="replicate")
        h = self.encoder(h).flatten(1)
        mu = self.fc_mu(h)
        logvar = self.fc_logvar(h) if self.fc_logvar is not None else torch.zeros_like(mu)
        return mu, logvar

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        """z [B, c] → x [B, T, D] (normalised space): the convolutional output, low-passed along time when
        ``output_smoothing`` > 0."""
        return self.low_pass(self.decode_raw(z))

    def low_pass(self, x: torch.Tensor) -> torch.Tensor:
        """Decoded clips ``x [B, T, D]`` through the output low-pass (unchanged when ``output_smoothing`` is 0)."""
        if self.output_smoothing <= 0:
            return x
        return smooth_time(x.transpose(1, 2), self.smoothing_kernel).transpose(1, 2)

    def decode_raw(self, z: torch.Tensor) -> torch.Tensor:
        """z [B, c] → x [B, T, D]: the last convolution's output, before the output low-pass. Training fits
        this one: trained through the low-pass, the decoder is free to grow the frame-to-frame content the
        filter all but removes, and the 1–2 % it lets through made CMU + Bandai reconstructions accelerate
        6.6 × as much as real clips."""
        h = torch.relu(self.fc_dec(z)).view(z.shape[0], self.channels[-1], self.bottom_len)
        h = self.decoder(h)
        start, end = self.pad
        return h[:, :, start : h.shape[2] - end].transpose(1, 2)

    def sample_latent(self, mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
        """Reparameterisation: μ + σ·ε in training mode for the VAE, μ otherwise. [B, c] → [B, c]."""
        if self.training and self.variational:
            return mu + torch.randn_like(mu) * torch.exp(0.5 * logvar)
        return mu

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Reconstruction x [B, T, D] → x̂ [B, T, D]: sampled z in training, z = μ in eval mode."""
        mu, logvar = self.encode(x)
        return self.decode(self.sample_latent(mu, logvar))

    def weight_l1(self) -> torch.Tensor:
        """‖θ‖₁ over the weights of every conv and linear layer (biases excluded); a scalar."""
        return sum(m.weight.abs().sum() for m in self.modules() if isinstance(m, nn.Conv1d | nn.Linear))
