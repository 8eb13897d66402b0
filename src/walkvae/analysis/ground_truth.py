"""Disentanglement against **true** factors, where a source has them (the synthetic gait set).

A source's index (``INDEX.tsv``) may carry ``true_*`` columns (``walkvae.synthetic``: ``true_step_left``,
``true_step_right``, ``true_turning_deg_s``, ``true_cadence``, ``true_speed``), one value per clip. Every
window of a clip gets its clip's values. Then, with the same scores as the proxy metrics
(:func:`walkvae.analysis.disentanglement.all_scores`):

``disentanglement_true.factors``
    the true factor names, in the order of the proxy factors they stand for
``disentanglement_true.<code>.{mig, sap, dci.{disentanglement, completeness, informativeness, ...}}``
    for each code (``latents``, ``sliders``, ``pca5``, ``ae`` ...), over the windows that have true factors
``disentanglement_true.proxy_vs_true.<proxy>.{pearson, spearman, mae, bias, n}``
    how well each measured proxy (``walkvae.features.factors``) agrees with its true factor: correlation
    over windows, and the mean absolute error and mean signed error in the proxy's unit (a true turning rate
    in deg/s is compared as degrees over the window)

which validates the proxy extraction used on real data, where no true factors exist.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import scipy.stats

from walkvae.analysis import disentanglement as dis

#: proxy window factor (``walkvae.features``) -> the true factor column it measures
TRUE_OF_PROXY = {
    "step_left": "true_step_left",
    "step_right": "true_step_right",
    "turning_deg": "true_turning_deg_s",
    "speed": "true_speed",
    "cadence": "true_cadence",
}
#: true factors given per second whose proxy is per window: multiply by the window's duration
PER_SECOND = {"true_turning_deg_s"}


def read_true_factors(index: str | Path) -> dict[str, dict[str, float]]:
    """``clip -> {true factor column: value}`` from an index TSV (``clip`` column, else the file name's
    stem), for the columns of :data:`TRUE_OF_PROXY`. Empty when the index has none of them."""
    index = Path(index)
    with open(index, newline="") as fh:
        reader = csv.DictReader(fh, delimiter="\t")
        # only the generator's factor columns: CMU's INDEX.tsv has a `true_fps` column, which is no factor
        columns = [c for c in reader.fieldnames or [] if c in TRUE_OF_PROXY.values()]
        if not columns:
            return {}
        out = {}
        for line, row in enumerate(reader, start=2):
            clip = row.get("clip") or Path(row.get("file", "")).stem
            if not clip:
                raise ValueError(f"{index}:{line}: row has neither a clip nor a file name")
            try:
                out[clip] = {c: float(row[c]) for c in columns}
            except (TypeError, ValueError):
                raise ValueError(f"{index}:{line}: a true_* value is not a number: {row}") from None
    return out


def source_true_factors(sources: Mapping[str, Mapping]) -> dict[str, dict[str, dict[str, float]]]:
    """``source -> clip -> true factors`` for every source in ``data.sources`` whose index has them."""
    out = {}
    for name, cfg in sources.items():
        index = cfg.get("index")
        if index and Path(index).is_file():
            table = read_true_factors(index)
            if table:
                out[name] = table
    return out


def window_true_factors(
    table: Mapping[str, Mapping[str, Mapping[str, float]]],
    sources: Sequence[str],
    clips: Sequence[str],
    names: Sequence[str],
) -> np.ndarray:
    """``[N, K]`` true factors ``names`` of windows from ``sources [N]`` / ``clips [N]``; rows of windows
    whose clip has none are NaN."""
    out = np.full((len(clips), len(names)), np.nan)
    for i, (source, clip) in enumerate(zip(sources, clips, strict=True)):
        row = table.get(str(source), {}).get(str(clip))
        if row is not None:
            out[i] = [row.get(n, np.nan) for n in names]
    return out


def true_names(proxy_names: Sequence[str]) -> list[str]:
    """The true factor standing for each proxy factor name (``KeyError`` naming an unknown one)."""
    unknown = [p for p in proxy_names if p not in TRUE_OF_PROXY]
    if unknown:
        raise KeyError(f"no true factor is known for proxy factor(s) {unknown} (known: {sorted(TRUE_OF_PROXY)})")
    return [TRUE_OF_PROXY[p] for p in proxy_names]


def proxy_agreement(proxy: np.ndarray, true: np.ndarray) -> dict[str, float]:
    """Pearson and Spearman correlation, mean absolute and mean signed error of ``proxy [N]`` vs ``true [N]``."""
    proxy, true = np.asarray(proxy, dtype=np.float64), np.asarray(true, dtype=np.float64)
    ok = np.isfinite(proxy) & np.isfinite(true)
    proxy, true = proxy[ok], true[ok]
    varied = len(proxy) > 2 and np.std(proxy) > 0 and np.std(true) > 0
    return {
        "pearson": float(np.corrcoef(proxy, true)[0, 1]) if varied else math.nan,
        "spearman": float(scipy.stats.spearmanr(proxy, true).statistic) if varied else math.nan,
        "mae": float(np.mean(np.abs(proxy - true))) if len(proxy) else math.nan,
        "bias": float(np.mean(proxy - true)) if len(proxy) else math.nan,
        "n": int(len(proxy)),
    }


def proxy_vs_true(
    proxies: Mapping[str, np.ndarray], truths: Mapping[str, np.ndarray], window_seconds: float = 1.0
) -> dict[str, dict[str, float]]:
    """:func:`proxy_agreement` of each proxy ``[N]`` whose true factor (:data:`TRUE_OF_PROXY`) is in
    ``truths`` (true column -> ``[N]``); per-second true factors scaled by ``window_seconds``."""
    out = {}
    for proxy, values in proxies.items():
        column = TRUE_OF_PROXY.get(proxy)
        if column in truths:
            scale = window_seconds if column in PER_SECOND else 1.0
            out[proxy] = proxy_agreement(values, np.asarray(truths[column], dtype=np.float64) * scale)
    return out


def ground_truth_block(
    codes: Mapping[str, np.ndarray],
    true: np.ndarray,
    factor_names: Sequence[str],
    proxies: Mapping[str, np.ndarray] | None = None,
    truths: Mapping[str, np.ndarray] | None = None,
    window_seconds: float = 1.0,
    num_bins: int = 20,
    train_fraction: float = 0.8,
    dci_config: dis.DCIConfig | None = None,
) -> dict:
    """The ``disentanglement_true`` block (see the module docstring).

    codes           ``name -> [N, C]`` codes of the windows (latent means, slider values, PCA coefficients ...)
    true            ``[N, K]`` true factors of the same windows (:func:`window_true_factors`); windows with a
                    NaN are left out
    factor_names    the ``K`` true factor names
    proxies         ``proxy name -> [N]`` measured proxies of the windows, for ``proxy_vs_true``
    truths          further true factors ``column -> [N]`` for ``proxy_vs_true`` (e.g. ``true_cadence``)
    window_seconds  a window's duration ``(length - 1) / fps``, to compare per-second true factors
    """
    true = np.asarray(true, dtype=np.float64)
    if true.ndim != 2 or true.shape[1] != len(factor_names):
        raise ValueError(f"true factors must be [N, {len(factor_names)}], got {true.shape}")
    rows = np.flatnonzero(np.all(np.isfinite(true), axis=1))
    if len(rows) == 0:
        raise ValueError("no window has true factors")
    out: dict = {"factors": list(factor_names), "n_windows": int(len(rows))}
    for name, c in codes.items():
        c = np.asarray(c, dtype=np.float64)
        if len(c) != len(true):
            raise ValueError(f"code {name!r} has {len(c)} rows for {len(true)} windows")
        out[name] = dis.all_scores(c[rows], true[rows], num_bins, train_fraction, dci_config or dis.DCIConfig())
    if proxies:
        columns = {n: true[:, j] for j, n in enumerate(factor_names)} | dict(truths or {})
        out["proxy_vs_true"] = proxy_vs_true(
            {k: np.asarray(v, dtype=np.float64)[rows] for k, v in proxies.items()},
            {k: np.asarray(v, dtype=np.float64)[rows] for k, v in columns.items()},
            window_seconds,
        )
    return out
