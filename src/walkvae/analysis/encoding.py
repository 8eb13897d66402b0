"""Batched encode / decode of numpy clips through a trained model (its directory: ``walkvae.models.directory``).

The model is any ``nn.Module`` with ``encode(x [B, T, D]) -> (mu [B, c], logvar [B, c])`` and
``decode(z [B, c]) -> x [B, T, D]`` in normalised space (``walkvae.models``).
"""

from __future__ import annotations

import numpy as np
import torch


def _dtype(model: torch.nn.Module) -> torch.dtype:
    try:
        return next(model.parameters()).dtype
    except StopIteration:
        return torch.float32


def encode(model: torch.nn.Module, x: np.ndarray, batch_size: int = 512) -> tuple[np.ndarray, np.ndarray]:
    """Posterior means and log-variances ``[N, c]`` (float64) of normalised clips ``x [N, T, D]``."""
    x = np.asarray(x)
    if x.ndim != 3:
        raise ValueError(f"clips must be [N, T, D], got shape {x.shape}")
    model.eval()
    mus, logvars = [], []
    with torch.inference_mode():
        for i in range(0, len(x), batch_size):
            mu, logvar = model.encode(torch.as_tensor(x[i : i + batch_size], dtype=_dtype(model)))
            mus.append(mu.double().numpy())
            logvars.append(logvar.double().numpy())
    if not mus:
        raise ValueError("no clips to encode")
    return np.concatenate(mus), np.concatenate(logvars)


def decode(model: torch.nn.Module, z: np.ndarray, batch_size: int = 512) -> np.ndarray:
    """Normalised clips ``[N, T, D]`` (float64) decoded from latents ``z [N, c]``."""
    z = np.atleast_2d(np.asarray(z))
    model.eval()
    out = []
    with torch.inference_mode():
        for i in range(0, len(z), batch_size):
            out.append(model.decode(torch.as_tensor(z[i : i + batch_size], dtype=_dtype(model))).double().numpy())
    return np.concatenate(out)
