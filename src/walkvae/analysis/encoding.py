"""Batched encode / decode of numpy clips through a trained model (its directory: ``walkvae.models.directory``).

The model is any ``nn.Module`` with ``encode(x [B, T, D]) -> (mu [B, c], logvar [B, c])`` and
``decode(z [B, c]) -> x [B, T, D]`` in normalised space (``walkvae.models``).
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from functools import partial

import numpy as np
import torch

from walkvae.models.conv_vae import ConvVAE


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
    if model.training:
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
    """Normalised clips ``[N, T, D]`` (float64) decoded from latents ``z [N, c]``: the one decode of the
    evaluation, the app's synthesizer and the benchmarks. A :class:`ConvVAE` decodes through
    :func:`direct_decode` (equal outputs, less overhead a call: what an app request is made of)."""
    z = np.atleast_2d(np.asarray(z))
    if model.training:
        model.eval()
    run = model.decode
    if isinstance(model, ConvVAE):
        run = partial(direct_decode, model, _steps_of(model))
    dtype = _dtype(model)
    out = []
    with torch.inference_mode():
        for i in range(0, len(z), batch_size):
            out.append(run(torch.as_tensor(z[i : i + batch_size], dtype=dtype)).double().numpy())
    return out[0] if len(out) == 1 else np.concatenate(out)


_STEPS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _steps_of(model: ConvVAE) -> list:
    """:func:`decoder_steps` of ``model``, built once per model object (they hold its weight tensors,
    which training updates in place)."""
    steps = _STEPS.get(model)
    if steps is None:
        steps = _STEPS[model] = decoder_steps(model)
    return steps


def decoder_steps(model: ConvVAE) -> list[Callable[[torch.Tensor], torch.Tensor]]:
    """``model.decoder``'s layers as the torch functions they call in eval mode (a convolution with its
    weights, ``relu``, the nearest upsampling by 2 as a repeat, no dropout); any other layer as itself."""
    steps = []
    for layer in model.decoder:
        if isinstance(layer, torch.nn.Dropout):
            continue
        if isinstance(layer, torch.nn.Conv1d) and layer.padding_mode == "zeros":
            steps.append(partial(torch.conv1d, weight=layer.weight, bias=layer.bias, stride=layer.stride,
                                 padding=layer.padding, dilation=layer.dilation, groups=layer.groups))
        elif isinstance(layer, torch.nn.ReLU) and not layer.inplace:
            steps.append(torch.relu)
        elif (isinstance(layer, torch.nn.Upsample) and layer.mode == "nearest" and layer.size is None
              and layer.scale_factor in (2, 2.0)):
            steps.append(partial(torch.repeat_interleave, repeats=2, dim=2))
        else:
            steps.append(layer)
    return steps


def direct_decode(model: ConvVAE, steps: list, z: torch.Tensor) -> torch.Tensor:
    """``model.decode(z)`` in eval mode through :func:`decoder_steps`: the same kernels on the same
    tensors (equal outputs), without a module call per layer (a tenth of decoding two clips)."""
    h = torch.relu(torch.nn.functional.linear(z, model.fc_dec.weight, model.fc_dec.bias))
    h = h.view(z.shape[0], model.channels[-1], model.bottom_len)
    for step in steps:
        h = step(h)
    start, end = model.pad
    return model.low_pass(h[:, :, start : h.shape[2] - end].transpose(1, 2))
