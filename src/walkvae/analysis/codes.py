"""The codes the claims are tested on: a few slider values per clip, each with its encoder and decoder.

A :class:`Code` maps normalised windows ``[N, T, D]`` to slider values ``[N, K]`` (``encode``) and slider
values back to de-normalised features ``[N, T, 66]`` (``decode``), in units of one standard deviation
of each slider over the training windows, so "a slider at ±2" means the same for every code:

``vae_sliders``  the pca stage's sliders of the VAE (the product: the app shows these)
``latents``      the VAE's raw latent means, each standardised over the training windows
``ae_sliders``   a plain autoencoder's means, then the same PCA (the paper's AE baseline, when given)
``pca5``         PCA straight on the clips, 5 components (the paper's baseline, decoded through its inverse
                 with the training set's mean per-clip offset)

``reading`` says which reading of the step claims a code makes (``../shared/EVALUATION.md``): ``paper``
(|slider| sets a leg's step length, its sign the phase) or ``monotone`` (the slider sets the step length
from −2 to +2).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from walkvae.analysis import baseline as bl
from walkvae.analysis.encoding import decode, encode
from walkvae.analysis.pca import Sliders, fit_sliders, latent_steps, latent_to_sliders, projection, sliders_to_latent

READINGS = ("paper", "monotone")


@dataclass(frozen=True)
class Code:
    """Slider values ↔ clips (see the module docstring)."""

    name: str
    n_sliders: int
    reading: str
    encode: Callable[[np.ndarray], np.ndarray]
    decode: Callable[[np.ndarray], np.ndarray]
    phase: tuple[int, int] | None = None  # the columns of a stride-phase dial (cos φ, sin φ), if the code has one
    phase_radius: float | None = None  # its radius: random settings put the phase on that circle

    def __post_init__(self) -> None:
        if self.reading not in READINGS:
            raise ValueError(f"code {self.name}: reading must be one of {READINGS}, not {self.reading!r}")


def affine_latent_code(name, model, normalizer, mean, steps, readout, reading="paper", batch_size=512,
                       phase=None, phase_radius=None) -> Code:  # fmt: skip
    """A code ``z = mean + values @ steps`` in a model's latent space (``steps [K, C]``: one unit of each
    value), read back as ``(μ − mean) @ readout`` (``readout [C, K]``), with the phase dial ``phase`` /
    ``phase_radius`` of :class:`Code`."""
    mean, steps, readout = (np.asarray(v, dtype=np.float64) for v in (mean, steps, readout))

    def enc(x):
        return (encode(model, x, batch_size)[0] - mean) @ readout

    def dec(values):
        z = mean + np.atleast_2d(values) @ steps
        return normalizer.invert(decode(model, z, batch_size))

    return Code(name, int(steps.shape[0]), reading, enc, dec, phase, phase_radius)


def slider_code(name: str, model, normalizer, sliders: Sliders, batch_size: int = 512) -> Code:
    """The code of a sliders file (``z = mean + s @ (scale · basis)``, read by its readout,
    :func:`pca.latent_to_sliders`; its phase dial where it has one)."""
    dial = sliders.phase_columns if sliders.phase_radius is not None else None
    code = affine_latent_code(name, model, normalizer, sliders.mean, latent_steps(sliders), projection(sliders),
                              sliders.reading, batch_size, dial, sliders.phase_radius)  # fmt: skip
    if sliders.readout_quadratic is not None:
        code = replace(code, encode=lambda x: latent_to_sliders(sliders, encode(model, x, batch_size)[0]))
    # every slider feature (curvature, phase coupling) lives in sliders_to_latent, the one path to a latent
    return replace(code, decode=lambda values: normalizer.invert(
        decode(model, sliders_to_latent(sliders, np.atleast_2d(values)), batch_size)))


def latent_axes_code(name: str, model, normalizer, x_train: np.ndarray, batch_size: int = 512) -> Code:
    """Every latent mean as a slider, standardised over the training windows ``x_train``."""
    mu = encode(model, x_train, batch_size)[0]
    sd = np.maximum(mu.std(axis=0), 1e-12)
    return affine_latent_code(name, model, normalizer, mu.mean(axis=0), np.diag(sd), np.diag(1.0 / sd), "paper",
                              batch_size)  # fmt: skip


def pca_sliders_code(
    name: str, model, normalizer, x_train: np.ndarray, k: int = 3, seed: int = 0, batch_size: int = 512
) -> Code:
    """PCA of a model's latent means over the training windows to ``k`` sliders (as the pca stage does)."""
    sliders = fit_sliders(encode(model, x_train, batch_size)[0], k, seed)
    return slider_code(name, model, normalizer, sliders, batch_size)


def clip_pca_code(name: str, fitted: bl.FullPCA, normalizer, x_train: np.ndarray) -> Code:
    """PCA straight on the clips: its coefficients in training-set standard deviations."""
    coeffs, offsets = bl.encode_full(fitted, x_train)
    scale = np.maximum(coeffs.std(axis=0), 1e-12)
    mean_offset = offsets.mean(axis=0, keepdims=True)

    def enc(x):
        return bl.encode_full(fitted, x)[0] / scale

    def dec(values):
        values = np.atleast_2d(values)
        offsets = np.repeat(mean_offset, len(values), axis=0)
        return normalizer.invert(bl.decode_full(fitted, values * scale, offsets))

    return Code(name, int(fitted.components.shape[0]), "paper", enc, dec)
