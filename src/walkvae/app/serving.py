"""How a serving process runs the decoder: the same network, fewer multiplications.

The decoder's layers are (nearest-neighbour upsample ×2 → dropout → Conv1d), and a convolution of an
upsampled signal reads every input frame twice in a row. Output frame ``2s + r`` (``r`` = 0 or 1) of a
``w``-tap convolution is therefore a convolution of the input *before* upsampling whose taps are the
original taps summed in pairs (``⌈w/2⌉`` of them for odd ``w``), so each layer costs half the
multiplications and never builds the upsampled tensor. Both output phases come from one ``Conv1d`` with
twice the output channels and are interleaved again. Zero padding maps exactly: an upsampled frame index
is inside ``[0, 2n)`` exactly when the input frame it copies is inside ``[0, n)``.

The sums of taps round differently from the original's products, so outputs agree to float32 precision
(about 1e-7 of the output scale), not bit for bit. Only the app serves with it: the pipeline's stages
decode with the trained module unchanged, number for number.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from walkvae.synthesis.decode import Synthesizer


def phase_taps(weight: torch.Tensor, left_pad: int) -> tuple[torch.Tensor, int, int]:
    """The taps of both output phases of ``Conv1d(weight [out, in, w])`` after a ×2 upsample, on the input
    before upsampling: ``(taps [2·out, in, k], left, right)``, output channels ``[phase 0 | phase 1]``,
    to be used with ``left`` / ``right`` frames of zero padding (``left_pad``: the convolution's own left
    padding, in upsampled frames)."""
    out_ch, in_ch, width = weight.shape
    # input frame read by tap k for output phase r, relative to s: floor((r + k - left_pad) / 2)
    reads = [[(r + k - left_pad) // 2 for k in range(width)] for r in (0, 1)]
    first, last = min(min(r) for r in reads), max(max(r) for r in reads)
    taps = weight.new_zeros(2, out_ch, in_ch, last - first + 1)
    for r in (0, 1):
        for k, frame in enumerate(reads[r]):
            taps[r, :, :, frame - first] += weight[:, :, k]
    return taps.reshape(2 * out_ch, in_ch, -1), -first, last


class UpsampledConv1d(nn.Module):
    """``conv(upsample×2(x))`` for a stride-1, undilated, zero-padded ``conv`` whose output is as long as
    its input (``padding="same"``, or ``(w - 1) / 2`` frames each side), computed from ``x [B, C, n]``
    without upsampling: ``[B, out, 2n]``."""

    def __init__(self, conv: nn.Conv1d):
        super().__init__()
        width = conv.kernel_size[0]
        same = conv.padding == "same" or 2 * conv.padding[0] == width - 1
        if conv.stride != (1,) or conv.dilation != (1,) or conv.groups != 1 or conv.padding_mode != "zeros" \
                or not same:
            raise ValueError(f"UpsampledConv1d: needs a zero-padded 'same' Conv1d, got {conv}")
        self.out_channels = conv.out_channels
        with torch.no_grad():  # torch's 'same' pads (w - 1) // 2 frames on the left
            taps, self.left, self.right = phase_taps(conv.weight.detach(), (width - 1) // 2)
            bias = conv.bias.detach() if conv.bias is not None else conv.weight.new_zeros(conv.out_channels)
        self.weight = nn.Parameter(taps, requires_grad=False)
        self.bias = nn.Parameter(torch.cat([bias, bias]), requires_grad=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        batch, _, frames = x.shape
        y = nn.functional.conv1d(nn.functional.pad(x, (self.left, self.right)), self.weight, self.bias)
        # y [B, 2·out, n] holds phase 0 then phase 1 of each output pair: interleave them into [B, out, 2n]
        return y.view(batch, 2, self.out_channels, frames).permute(0, 2, 3, 1).reshape(batch, self.out_channels,
                                                                                      2 * frames)


def fold_upsampling(decoder: nn.Sequential) -> nn.Sequential:
    """``decoder`` with each (``Upsample(×2, nearest)`` → ``Dropout`` in eval → ``Conv1d``) run as one
    :class:`UpsampledConv1d`; any other layer kept as it is."""
    layers, out, i = list(decoder), [], 0
    while i < len(layers):
        up = layers[i]
        rest = layers[i + 1 : i + 3]
        if (isinstance(up, nn.Upsample) and up.mode == "nearest" and up.scale_factor in (2, 2.0)
                and len(rest) == 2 and isinstance(rest[0], nn.Dropout) and isinstance(rest[1], nn.Conv1d)):
            out.append(UpsampledConv1d(rest[1]))
            i += 3
        else:
            out.append(up)
            i += 1
    return nn.Sequential(*out)


def serving_model(model: nn.Module) -> nn.Module:
    """A copy of a trained model, in eval mode, whose ``decoder`` (if it has one) has its upsampling folded
    into its convolutions (:func:`fold_upsampling`); the model itself is left as it was."""
    fast = copy.deepcopy(model).eval()
    if isinstance(getattr(fast, "decoder", None), nn.Sequential):
        fast.decoder = fold_upsampling(fast.decoder)
    return fast


def prepare_for_serving(synth: Synthesizer) -> Synthesizer:
    """``synth`` decoding with the folded decoder (:func:`serving_model`), and torch's oneDNN
    convolutions on for it (``bench/app_cpu.py``): the app decodes the clips of concurrent requests in
    batches, and from a batch of four clips up oneDNN runs the folded layers about twice as fast as the
    original ones on torch's plain path; on the plain path the folded layers' ``⌈w/2⌉``-tap kernels are
    slow. For one or two clips (a request with nothing else waiting) the folded layers cost about the same.
    """
    torch.backends.mkldnn.enabled = True
    synth.model = serving_model(synth.model)
    return synth
