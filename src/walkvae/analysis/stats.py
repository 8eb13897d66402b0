"""Small statistics the claims need: rank correlations (plain and partial), grouped bootstrap, principal angles.

Every function drops the rows where any of its inputs is NaN and returns NaN when fewer than
:data:`MIN_POINTS` rows remain, so a factor that is not observed in some clips (a foot that takes no
step) never silently becomes a number.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
import scipy.stats

MIN_POINTS = 5


def finite_rows(*columns: np.ndarray) -> np.ndarray:
    """Bool mask ``[N]`` of the rows where every column is finite."""
    mask = np.ones(len(columns[0]), dtype=bool)
    for c in columns:
        mask &= np.isfinite(np.asarray(c, dtype=np.float64))
    return mask


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson r over the rows where both are finite (NaN if < MIN_POINTS or constant)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    keep = finite_rows(a, b)
    a, b = a[keep], b[keep]
    if len(a) < MIN_POINTS or a.std() == 0 or b.std() == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman ρ over the rows where both are finite (NaN if < MIN_POINTS or constant)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    keep = finite_rows(a, b)
    return pearson(scipy.stats.rankdata(a[keep]), scipy.stats.rankdata(b[keep])) if keep.sum() else float("nan")


def partial_spearman(a: np.ndarray, b: np.ndarray, control: np.ndarray) -> float:
    """Spearman ρ of ``a`` and ``b`` controlling for ``control``: Pearson r of the ranks' residuals after a
    linear fit on the control's ranks (rows where all three are finite)."""
    a, b, c = (np.asarray(v, dtype=np.float64) for v in (a, b, control))
    keep = finite_rows(a, b, c)
    if keep.sum() < MIN_POINTS:
        return float("nan")
    ra, rb, rc = (scipy.stats.rankdata(v[keep]) for v in (a, b, c))
    design = np.stack([np.ones_like(rc), rc], axis=1)

    def residual(y):
        return y - design @ np.linalg.lstsq(design, y, rcond=None)[0]

    res_a, res_b = residual(ra), residual(rb)
    if min(res_a.std(), res_b.std()) <= 1e-9 * len(ra):
        return 0.0  # one of them is a monotone function of the control: nothing is left to correlate
    return pearson(res_a, res_b)


def group_bootstrap_indices(groups: np.ndarray, n_boot: int, seed: int) -> list[np.ndarray]:
    """Row indices of ``n_boot`` bootstrap samples that resample whole groups (clips) with replacement."""
    groups = np.asarray(groups)
    names, inverse = np.unique(groups, return_inverse=True)
    members = [np.flatnonzero(inverse == g) for g in range(len(names))]
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_boot):
        picked = rng.integers(0, len(names), size=len(names))
        out.append(np.concatenate([members[g] for g in picked]))
    return out


def bootstrap_ci(
    statistic: Callable[[np.ndarray], Mapping[str, float]],
    samples: list[np.ndarray],
    level: float = 0.95,
) -> dict[str, list[float]]:
    """Percentile interval ``{key: [lo, hi]}`` of each value of ``statistic(rows)`` over the bootstrap samples:
    ``[nan, nan]`` where no sample gives a finite value, so that the interval is reported as a failed
    metric like any other non-finite number (``failed_metrics``) rather than written as nulls."""
    draws: dict[str, list[float]] = {}
    for rows in samples:
        for key, value in statistic(rows).items():
            draws.setdefault(key, []).append(float(value))
    tail = 100 * (1 - level) / 2
    out = {}
    for key, values in draws.items():
        v = np.asarray(values, dtype=np.float64)
        v = v[np.isfinite(v)]
        out[key] = [float(np.percentile(v, tail)), float(np.percentile(v, 100 - tail))] if len(v) else [np.nan] * 2
    return out


def principal_angles_deg(a: np.ndarray, b: np.ndarray) -> list[float]:
    """Principal angles (degrees, ascending) between the row spaces of ``a [K, C]`` and ``b [K', C]``."""
    qa = np.linalg.qr(np.asarray(a, dtype=np.float64).T)[0]
    qb = np.linalg.qr(np.asarray(b, dtype=np.float64).T)[0]
    cosines = np.clip(np.linalg.svd(qa.T @ qb, compute_uv=False), -1.0, 1.0)
    return np.degrees(np.arccos(cosines)).tolist()
