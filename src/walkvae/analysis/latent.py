"""Factor-free statistics of a Gaussian encoder's latent space.

All functions take the encoder's posterior means ``mu [N, C]`` (and log-variances ``logvar [N, C]``)
over a data set.
"""

from __future__ import annotations

import numpy as np


def kl_per_dim(mu: np.ndarray, logvar: np.ndarray) -> np.ndarray:
    """Mean over samples of KL(N(μ, σ²) ‖ N(0, 1)) per latent dimension ``[C]`` (nats).

    KL = ½ (μ² + σ² − 1 − log σ²), the paper's ½ Σ (μ² + σ² − 1 − 2 log σ).
    """
    mu, logvar = np.asarray(mu, dtype=float), np.asarray(logvar, dtype=float)
    if mu.shape != logvar.shape or mu.ndim != 2:
        raise ValueError(f"mu and logvar must both be [N, C], got {mu.shape} and {logvar.shape}")
    return 0.5 * np.mean(mu**2 + np.exp(logvar) - 1.0 - logvar, axis=0)


def active_units(mu: np.ndarray, threshold: float = 0.01) -> tuple[int, np.ndarray]:
    """Number of active units and their mask ``[C]``: dims whose Cov_x E[z|x] = Var(μ) exceeds ``threshold``.

    (Burda et al. 2016, "Importance Weighted Autoencoders".)
    """
    var = np.var(np.asarray(mu, dtype=float), axis=0, ddof=1)
    mask = var > threshold
    return int(mask.sum()), mask


def gaussian_total_correlation(mu: np.ndarray) -> float:
    """Total correlation (nats) of a Gaussian fitted to ``mu [N, C]``: ½ (Σ log diag Σ − log det Σ).

    Zero for independent dims; dims with zero variance are left out (their TC contribution is undefined).
    """
    mu = np.asarray(mu, dtype=float)
    cov = np.atleast_2d(np.cov(mu, rowvar=False))
    keep = np.diag(cov) > 1e-12
    cov = cov[np.ix_(keep, keep)]
    if cov.size == 0:
        return 0.0
    sign, logdet = np.linalg.slogdet(cov)
    if sign <= 0:
        return float("inf")
    return float(0.5 * (np.sum(np.log(np.diag(cov))) - logdet))


def correlation_matrix(mu: np.ndarray) -> np.ndarray:
    """Pearson correlation ``[C, C]`` of the latent means; 0 off the diagonal for constant dims."""
    mu = np.asarray(mu, dtype=float)
    centred = mu - mu.mean(axis=0)
    sd = np.sqrt((centred**2).mean(axis=0))
    safe = np.where(sd > 0, sd, 1.0)
    corr = (centred / safe).T @ (centred / safe) / len(mu)
    corr[sd == 0, :] = 0.0
    corr[:, sd == 0] = 0.0
    np.fill_diagonal(corr, 1.0)
    return corr


def mean_abs_offdiag_corr(mu: np.ndarray) -> float:
    """Mean |Pearson correlation| over the off-diagonal pairs of latent dims."""
    corr = correlation_matrix(mu)
    c = corr.shape[0]
    if c < 2:
        return 0.0
    return float(np.abs(corr[~np.eye(c, dtype=bool)]).mean())


def latent_summary(mu: np.ndarray, logvar: np.ndarray, active_threshold: float = 0.01) -> dict:
    """``kl_per_dim``, ``active_units``, ``total_correlation``, ``mean_abs_offdiag_corr`` in one dict."""
    n_active, _ = active_units(mu, active_threshold)
    return {
        "kl_per_dim": kl_per_dim(mu, logvar).tolist(),
        "kl_total": float(kl_per_dim(mu, logvar).sum()),
        "active_units": n_active,
        "total_correlation": gaussian_total_correlation(mu),
        "mean_abs_offdiag_corr": mean_abs_offdiag_corr(mu),
    }
