"""Disentanglement against **true** factors, where a source has them (the synthetic gait set).

A source's index (``INDEX.tsv``) may carry ``true_*`` columns (``walkvae.synthetic``: ``true_step_left``,
``true_step_right``, ``true_turning_deg_s``, ``true_cadence``, ``true_speed``), one value per clip. Ingest
keeps them in the clip's metadata and the features stage gives every window its clip's values, as arrays of
the windows file (``walkvae.features.windows``), so the evaluation reads nothing DVC does not track.
Then MIG and SAP with the clip as the sample (:func:`walkvae.analysis.disentanglement.clustered_scores_with_null`:
a true factor is constant over a clip's windows, so the bins follow the number of clips and the null shuffles
the factors among the clips), and DCI on a split grouped by clip:

``disentanglement_true.<code>.{factors, mig, mig_null95, mig_excess, sap, ..., dci.*}``
    for each code (``latents`` over every true factor, the slider codes over the three they claim), over
    the windows that have true factors
``disentanglement_true.measured_vs_true.<factor>.{pearson, spearman, mae, bias, n}``
    how well each factor measured on a window alone (:mod:`walkvae.analysis.gait`) agrees with its true
    factor: correlation over windows, and the mean absolute and mean signed error in the factor's unit

which validates the factor measurement used on real data, where no true factors exist.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import scipy.stats

from walkvae.analysis import disentanglement as dis
from walkvae.features import factors as fac

TRUE_OF_PROXY = fac.TRUE_OF_PROXY  # measured factor -> the column of its true value


def window_truths(windows: Mapping[str, np.ndarray], rows: np.ndarray, names: Sequence[str]) -> dict[str, np.ndarray]:
    """``name -> [len(rows)]``: the true factors ``names`` of the windows ``rows`` (NaN where the windows
    file has none)."""
    return {n: (np.asarray(windows[n], dtype=np.float64)[rows] if n in windows else np.full(len(rows), np.nan))
            for n in names}  # fmt: skip


def has_truths(windows: Mapping[str, np.ndarray]) -> bool:
    """Whether the windows file carries true factors (the synthetic set)."""
    return any(n in windows for n in TRUE_OF_PROXY.values())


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


def proxy_vs_true(proxies: Mapping[str, np.ndarray], truths: Mapping[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """:func:`proxy_agreement` of each measured factor ``[N]`` whose true factor (:data:`TRUE_OF_PROXY`) is in
    ``truths`` (true column -> ``[N]``)."""
    out = {}
    for proxy, values in proxies.items():
        column = TRUE_OF_PROXY.get(proxy)
        if column in truths:
            out[proxy] = proxy_agreement(values, np.asarray(truths[column], dtype=np.float64))
    return out


def ground_truth_block(
    codes: Mapping[str, np.ndarray],
    code_factors: Mapping[str, Sequence[str]],
    truths: Mapping[str, np.ndarray],
    groups: np.ndarray,
    dci_config: dis.DCIConfig,
    scoring: dis.NullScoring,
    measured: Mapping[str, np.ndarray] | None = None,
) -> dict:
    """The ``disentanglement_true`` block (see the module docstring).

    codes         ``name -> [N, C]`` codes of the windows
    code_factors  ``name -> true factor columns`` each code is scored against
    truths        ``true column -> [N]`` (:func:`window_truths`); windows with a NaN are left out
    groups        ``[N]`` clip of each window (the samples of MIG and SAP; DCI's split keeps a clip on one side)
    dci_config    how DCI's predictors are fitted (``analysis.evaluate.disentanglement.dci``)
    scoring       MIG's bins and the null (``analysis.evaluate.disentanglement``)
    measured      ``factor -> [N]`` measured factors, for ``measured_vs_true``
    """
    out: dict = {}
    for name, c in codes.items():
        names = list(code_factors[name])
        true = np.stack([np.asarray(truths[n], dtype=np.float64) for n in names], axis=1)
        rows = np.flatnonzero(np.all(np.isfinite(true), axis=1))
        if len(rows) == 0:
            raise ValueError("no window has true factors")
        c = np.asarray(c, dtype=np.float64)
        if len(c) != len(true):
            raise ValueError(f"code {name!r} has {len(c)} rows for {len(true)} windows")
        clips = np.asarray(groups)[rows]
        entry = {"factors": names, **dis.clustered_scores_with_null(c[rows], true[rows], clips, scoring)}
        tr, te = dis.grouped_split(clips, 0.8, scoring.seed)
        scores = dis.dci_train_test(
            c[rows][tr], true[rows][tr], c[rows][te], true[rows][te], dci_config
        )
        entry["dci"] = {k: v for k, v in scores.items() if k != "importance"}
        out[name] = entry
    if measured:
        out["measured_vs_true"] = proxy_vs_true(measured, truths)
    return out
