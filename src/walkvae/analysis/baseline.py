"""The paper's baseline: PCA straight on the normalised clips (61 × 66 = 4026 dims), per-clip mean removed.

Before the PCA each clip's own mean is subtracted (``clip_mean="scalar"``: the mean of its 4026 values,
the literal reading of the paper; ``"pose"``: its mean over frames per channel, ``[66]``; ``"none"``).
The PCA itself also centres on the mean over clips. Reconstruction adds the clip's own mean back, so
that mean is side information the baseline keeps besides its K coefficients.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CLIP_MEANS = ("scalar", "pose", "none")


@dataclass(frozen=True)
class FullPCA:
    """components ``[K, F*D]`` (orthonormal rows), mean ``[F*D]``, clip shape ``(F, D)``, clip-mean mode."""

    components: np.ndarray
    mean: np.ndarray
    clip_shape: tuple[int, int]
    clip_mean: str
    explained_variance_ratio: np.ndarray


def _clip_offsets(x: np.ndarray, clip_mean: str) -> np.ndarray:
    """Per-clip offsets broadcastable to ``x [N, F, D]``."""
    if clip_mean == "scalar":
        return x.mean(axis=(1, 2), keepdims=True)
    if clip_mean == "pose":
        return x.mean(axis=1, keepdims=True)
    if clip_mean == "none":
        return np.zeros((len(x), 1, 1))
    raise ValueError(f"clip_mean must be one of {CLIP_MEANS}, got {clip_mean!r}")


def _check_clips(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 3:
        raise ValueError(f"clips must be [N, F, D], got shape {x.shape}")
    return x


def fit_full_pca(x: np.ndarray, n_components: int, clip_mean: str = "scalar", seed: int = 0) -> FullPCA:
    """Fit the baseline PCA on normalised clips ``x [N, F, D]``."""
    from sklearn.decomposition import PCA

    x = _check_clips(x)
    flat = (x - _clip_offsets(x, clip_mean)).reshape(len(x), -1)
    if not 1 <= n_components <= min(flat.shape):
        raise ValueError(f"n_components must be in 1..{min(flat.shape)} for {len(x)} clips, got {n_components}")
    solver = "randomized" if n_components < 0.5 * min(flat.shape) else "full"
    pca = PCA(n_components=n_components, svd_solver=solver, random_state=seed).fit(flat)
    return FullPCA(pca.components_.copy(), pca.mean_.copy(), x.shape[1:], clip_mean, pca.explained_variance_ratio_)


def encode_full(pca: FullPCA, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients ``[N, K]`` and per-clip offsets (``[N, 1, 1]`` or ``[N, 1, D]``) of clips ``x [N, F, D]``."""
    x = _check_clips(x)
    if x.shape[1:] != tuple(pca.clip_shape):
        raise ValueError(f"clips are {x.shape[1:]}, the baseline was fitted on {tuple(pca.clip_shape)}")
    offsets = _clip_offsets(x, pca.clip_mean)
    coeffs = ((x - offsets).reshape(len(x), -1) - pca.mean) @ pca.components.T
    return coeffs, offsets


def decode_full(pca: FullPCA, coeffs: np.ndarray, offsets: np.ndarray | None = None) -> np.ndarray:
    """Clips ``[N, F, D]`` from coefficients ``[N, K]`` (plus the per-clip offsets, zero if not given)."""
    coeffs = np.atleast_2d(np.asarray(coeffs, dtype=np.float64))
    flat = coeffs @ pca.components + pca.mean
    x = flat.reshape(len(coeffs), *pca.clip_shape)
    return x if offsets is None else x + offsets


def reconstruct_full(pca: FullPCA, x: np.ndarray) -> np.ndarray:
    """Project clips ``x [N, F, D]`` onto the baseline's components and back."""
    coeffs, offsets = encode_full(pca, x)
    return decode_full(pca, coeffs, offsets)
