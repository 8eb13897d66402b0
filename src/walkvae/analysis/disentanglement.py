"""Disentanglement scores against (proxy) factors: MIG, SAP and DCI.

The definitions follow google-research/disentanglement_lib (``evaluation/metrics/mig.py``,
``sap_score.py``, ``dci.py`` and ``utils.py``), re-implemented here in numpy + scikit-learn.
Unlike disentanglement_lib, arrays here are **samples first**: codes ``[N, C]`` and factors ``[N, K]``.

Our factors are continuous gait proxies (step lengths, turning, speed), not the discrete ground-truth
factors of the synthetic data sets disentanglement_lib was written for. Where disentanglement_lib
needs discrete factors (the entropy in MIG, the classifier in DCI) they are discretised with the same
20-bin equal-width histogram discretiser disentanglement_lib applies to the codes
(``utils._histogram_discretize``); SAP uses its ``continuous_factors=True`` branch (squared
correlation). DCI can also use a regressor per factor (Eastwood & Williams' original formulation for
continuous factors), informativeness then being the held-out R² rather than the accuracy.

References
    Chen et al. 2018, "Isolating Sources of Disentanglement in VAEs" (MIG).
    Kumar et al. 2018, "Variational Inference of Disentangled Latent Concepts from Unlabeled
    Observations" (SAP).
    Eastwood & Williams 2018, "A Framework for the Quantitative Evaluation of Disentangled
    Representations" (DCI).
    Locatello et al. 2019, "Challenging Common Assumptions in the Unsupervised Learning of Disentangled
    Representations" (disentanglement_lib).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.stats
from sklearn.metrics import mutual_info_score

from walkvae.sections import ParamsError, strict_section

#: The keys of ``analysis.evaluate.disentanglement.dci`` (:class:`DCIConfig`, whose ``seed`` is the analysis's).
DCI_KEYS = ("model", "n_estimators", "max_depth", "num_bins", "lasso_alpha")
DCI_MODELS = ("gbt_classifier", "gbt_regressor", "lasso")


@dataclass(frozen=True)
class NullScoring:
    """How MIG and SAP are scored against a null (``analysis.evaluate.disentanglement``): at most ``num_bins``
    bins of ``binning`` (quantile | histogram), ``permutations`` shuffles from ``seed`` for the null, and
    against factors constant per clip at least ``groups_per_cell`` clips per cell of a code × factor table."""

    num_bins: int
    binning: str
    permutations: int
    seed: int
    groups_per_cell: int

    @classmethod
    def from_config(cls, cfg, seed: int) -> NullScoring:
        """From the keys of ``analysis.evaluate.disentanglement`` (checked by its reader) and the analysis seed."""
        return cls(int(cfg["num_bins"]), str(cfg["binning"]), int(cfg["null_permutations"]), int(seed),
                   int(cfg["groups_per_cell"]))  # fmt: skip


def histogram_discretize(values: np.ndarray, num_bins: int = 20) -> np.ndarray:
    """Equal-width histogram discretisation per column, as disentanglement_lib's ``_histogram_discretize``.

    ``values [N, C]`` float → ``[N, C]`` int bin labels in ``1..num_bins`` (each column's own range,
    split into ``num_bins`` equal bins; ``np.digitize`` on the left edges).
    """
    values = _as_2d(values, "values")
    out = np.zeros(values.shape, dtype=np.int64)
    for c in range(values.shape[1]):
        column = values[:, c]
        edges = np.histogram(column, bins=num_bins)[1][:-1]
        out[:, c] = np.digitize(column, edges)
    return out


def quantile_discretize(values: np.ndarray, num_bins: int = 20) -> np.ndarray:
    """Equal-count (quantile) discretisation per column: ``[N, C]`` → int bin labels in ``0..num_bins-1``.

    Ties share a bin, so a column with fewer distinct values than bins gets fewer bins. Unlike equal-width
    bins, a few outliers cannot squeeze the bulk of a column into one or two bins.
    """
    values = _as_2d(values, "values")
    out = np.zeros(values.shape, dtype=np.int64)
    for c in range(values.shape[1]):
        ranks = scipy.stats.rankdata(values[:, c], method="min") - 1
        out[:, c] = np.minimum((ranks * num_bins) // len(values), num_bins - 1)
    return out


def discretize(values: np.ndarray, num_bins: int = 20, binning: str = "histogram") -> np.ndarray:
    """:func:`histogram_discretize` (``binning="histogram"``) or :func:`quantile_discretize` (``"quantile"``)."""
    if binning == "histogram":
        return histogram_discretize(values, num_bins)
    if binning == "quantile":
        return quantile_discretize(values, num_bins)
    raise ValueError(f"binning must be histogram or quantile, not {binning!r}")


def discrete_mutual_info(codes: np.ndarray, factors: np.ndarray) -> np.ndarray:
    """Mutual information (nats) ``[C, K]`` between discrete codes ``[N, C]`` and discrete factors ``[N, K]``."""
    codes, factors = _as_2d(codes, "codes"), _as_2d(factors, "factors")
    _same_length(codes, factors)
    mi = np.zeros((codes.shape[1], factors.shape[1]))
    for i in range(codes.shape[1]):
        for j in range(factors.shape[1]):
            mi[i, j] = mutual_info_score(factors[:, j], codes[:, i])
    return mi


def discrete_entropy(factors: np.ndarray) -> np.ndarray:
    """Entropy (nats) ``[K]`` of each discrete factor column of ``[N, K]`` (= its MI with itself)."""
    factors = _as_2d(factors, "factors")
    return np.array([mutual_info_score(factors[:, j], factors[:, j]) for j in range(factors.shape[1])])


def mig(
    codes: np.ndarray,
    factors: np.ndarray,
    num_bins: int = 20,
    discretize_factors: bool = True,
    binning: str = "histogram",
) -> dict:
    """Mutual Information Gap (disentanglement_lib ``mig._compute_mig``).

    Codes ``[N, C]`` are histogram-discretised into ``num_bins``; continuous factors ``[N, K]`` too when
    ``discretize_factors``. Per factor: (largest − second largest MI over codes) / H(factor); MIG is the
    mean over factors. Returns ``{"mig": float, "per_factor": [K], "mi": [C, K]}``. A factor with zero
    entropy (constant) has no defined gap and gives NaN.
    """
    codes, factors = _as_2d(codes, "codes"), _as_2d(factors, "factors")
    _same_length(codes, factors)
    if codes.shape[1] < 2:
        raise ValueError(f"MIG needs at least 2 codes, got {codes.shape[1]}")
    ys = discretize(factors, num_bins, binning) if discretize_factors else factors.astype(np.int64)
    mi = discrete_mutual_info(discretize(codes, num_bins, binning), ys)
    gap = mutual_info_gap(mi, discrete_entropy(ys))
    return {"mig": float(np.mean(gap)), "per_factor": gap.tolist(), "mi": mi.tolist()}


def sap_matrix(codes: np.ndarray, factors: np.ndarray) -> np.ndarray:
    """SAP score matrix ``[C, K]`` for continuous factors: squared Pearson correlation of code i and factor j.

    disentanglement_lib ``sap_score.compute_score_matrix(..., continuous_factors=True)``:
    cov(c_i, y_j)² / (var c_i · var y_j), 0 where a code (or factor) has zero variance.
    """
    codes, factors = _as_2d(codes, "codes"), _as_2d(factors, "factors")
    _same_length(codes, factors)
    cc = codes - codes.mean(axis=0)
    ff = factors - factors.mean(axis=0)
    n = max(len(codes) - 1, 1)
    cov = cc.T @ ff / n
    var_c = (cc**2).sum(axis=0) / n
    var_f = (ff**2).sum(axis=0) / n
    denom = var_c[:, None] * var_f[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(denom > 0, cov**2 / denom, 0.0)


def sap(codes: np.ndarray, factors: np.ndarray) -> dict:
    """Separated Attribute Predictability (disentanglement_lib ``sap_score``, continuous factors).

    Per factor: the gap between the two highest entries of its column of :func:`sap_matrix`; SAP is
    the mean over factors. Returns ``{"sap": float, "per_factor": [K], "matrix": [C, K]}``.
    """
    matrix = sap_matrix(codes, factors)
    if matrix.shape[0] < 2:
        raise ValueError(f"SAP needs at least 2 codes, got {matrix.shape[0]}")
    top = np.sort(matrix, axis=0)
    gap = top[-1] - top[-2]
    return {"sap": float(np.mean(gap)), "per_factor": gap.tolist(), "matrix": matrix.tolist()}


@dataclass(frozen=True)
class DCIConfig:
    """How DCI's per-factor predictors are fitted.

    ``model``: ``"gbt_classifier"`` (disentanglement_lib: gradient-boosted trees on factors
    discretised into ``num_bins``; informativeness = accuracy), ``"gbt_regressor"`` (one
    gradient-boosted regressor per continuous factor; informativeness = R²) or ``"lasso"``
    (|coefficients| as importances on standardised codes; informativeness = R²).
    """

    model: str
    n_estimators: int
    max_depth: int
    num_bins: int
    lasso_alpha: float
    seed: int

    @classmethod
    def from_config(cls, cfg, seed: int, where: str = "analysis.evaluate.disentanglement.dci") -> DCIConfig:
        """From ``analysis.evaluate.disentanglement.dci`` (every key, none other); ``seed`` is ``analysis.seed``."""
        d = strict_section(cfg, DCI_KEYS, where)
        if d["model"] not in DCI_MODELS:
            raise ParamsError(f"{where}.model: {d['model']!r} is not one of {', '.join(DCI_MODELS)}")
        return cls(model=str(d["model"]), n_estimators=int(d["n_estimators"]), max_depth=int(d["max_depth"]),
                   num_bins=int(d["num_bins"]), lasso_alpha=float(d["lasso_alpha"]), seed=int(seed))


def dci_importance(
    codes_train: np.ndarray,
    factors_train: np.ndarray,
    codes_test: np.ndarray,
    factors_test: np.ndarray,
    config: DCIConfig,
) -> tuple[np.ndarray, float, float]:
    """Importance matrix ``[C, K]`` and mean train / test informativeness.

    disentanglement_lib ``dci.compute_importance_gbt``.

    One predictor per factor from all codes; the importance of code i for factor j is the predictor's
    |feature importance| (|coefficient| for lasso).
    """
    codes_train, factors_train = _as_2d(codes_train, "codes_train"), _as_2d(factors_train, "factors_train")
    codes_test, factors_test = _as_2d(codes_test, "codes_test"), _as_2d(factors_test, "factors_test")
    _same_length(codes_train, factors_train)
    _same_length(codes_test, factors_test)
    n_codes, n_factors = codes_train.shape[1], factors_train.shape[1]
    importance = np.zeros((n_codes, n_factors))
    train_scores, test_scores = [], []
    if config.model == "gbt_classifier":
        # One discretisation over train and test together so both share the bin edges.
        both = histogram_discretize(np.concatenate([factors_train, factors_test]), config.num_bins)
        y_train, y_test = both[: len(factors_train)], both[len(factors_train) :]
    else:
        y_train, y_test = factors_train, factors_test
    for j in range(n_factors):
        model = _dci_model(config)
        if config.model == "lasso":
            mu, sd = codes_train.mean(axis=0), codes_train.std(axis=0)
            sd = np.where(sd > 0, sd, 1.0)
            xtr, xte = (codes_train - mu) / sd, (codes_test - mu) / sd
            ymu, ysd = y_train[:, j].mean(), y_train[:, j].std() or 1.0
            model.fit(xtr, (y_train[:, j] - ymu) / ysd)
            importance[:, j] = np.abs(model.coef_)
            train_scores.append(model.score(xtr, (y_train[:, j] - ymu) / ysd))
            test_scores.append(model.score(xte, (y_test[:, j] - ymu) / ysd))
        else:
            model.fit(codes_train, y_train[:, j])
            importance[:, j] = np.abs(model.feature_importances_)
            train_scores.append(model.score(codes_train, y_train[:, j]))
            test_scores.append(model.score(codes_test, y_test[:, j]))
    return importance, float(np.mean(train_scores)), float(np.mean(test_scores))


def _dci_model(config: DCIConfig):
    from sklearn.ensemble import GradientBoostingClassifier, GradientBoostingRegressor
    from sklearn.linear_model import Lasso

    if config.model == "gbt_classifier":
        return GradientBoostingClassifier(
            n_estimators=config.n_estimators, max_depth=config.max_depth, random_state=config.seed
        )
    if config.model == "gbt_regressor":
        return GradientBoostingRegressor(
            n_estimators=config.n_estimators, max_depth=config.max_depth, random_state=config.seed
        )
    if config.model == "lasso":
        return Lasso(alpha=config.lasso_alpha)
    raise ValueError(f"DCI model must be gbt_classifier, gbt_regressor or lasso, got {config.model!r}")


def dci_disentanglement(importance: np.ndarray) -> float:
    """Importance-weighted mean over codes of 1 − H_K(code's normalised importances).

    disentanglement_lib ``dci.disentanglement``; ``importance [C, K]``.
    """
    importance = np.asarray(importance, dtype=float)
    per_code = 1.0 - scipy.stats.entropy(importance.T + 1e-11, base=importance.shape[1])
    total = importance.sum()
    weights = np.ones(importance.shape[0]) / importance.shape[0] if total == 0 else importance.sum(axis=1) / total
    return float(np.sum(per_code * weights))


def dci_completeness(importance: np.ndarray) -> float:
    """Importance-weighted mean over factors of 1 − H_C(factor's normalised importances).

    disentanglement_lib ``dci.completeness``; ``importance [C, K]``.
    """
    importance = np.asarray(importance, dtype=float)
    per_factor = 1.0 - scipy.stats.entropy(importance + 1e-11, base=importance.shape[0])
    total = importance.sum()
    weights = np.ones(importance.shape[1]) / importance.shape[1] if total == 0 else importance.sum(axis=0) / total
    return float(np.sum(per_factor * weights))


def dci(
    codes: np.ndarray,
    factors: np.ndarray,
    train_fraction: float = 0.8,
    *,
    config: DCIConfig,
) -> dict:
    """DCI disentanglement, completeness and informativeness (disentanglement_lib ``dci._compute_dci``).

    ``codes [N, C]`` and ``factors [N, K]`` are split (seeded shuffle) into a train part for fitting the
    predictors and a held-out part for informativeness. Returns ``{"disentanglement", "completeness",
    "informativeness" (held out), "informativeness_train", "importance" [C, K]}``.
    """
    codes, factors = _as_2d(codes, "codes"), _as_2d(factors, "factors")
    _same_length(codes, factors)
    if codes.shape[1] < 2:
        raise ValueError(f"DCI needs at least 2 codes, got {codes.shape[1]}")
    order = np.random.default_rng(config.seed).permutation(len(codes))
    n_train = int(round(train_fraction * len(codes)))
    if n_train < 2 or len(codes) - n_train < 2:
        raise ValueError(f"DCI needs at least 2 train and 2 test points, got {len(codes)} points")
    tr, te = order[:n_train], order[n_train:]
    return dci_train_test(codes[tr], factors[tr], codes[te], factors[te], config)


def dci_train_test(
    codes_train: np.ndarray,
    factors_train: np.ndarray,
    codes_test: np.ndarray,
    factors_test: np.ndarray,
    config: DCIConfig,
) -> dict:
    """DCI with the predictors fitted on one set and informativeness measured on another (same keys as :func:`dci`)."""
    importance, info_train, info_test = dci_importance(codes_train, factors_train, codes_test, factors_test, config)
    return {
        "disentanglement": dci_disentanglement(importance),
        "completeness": dci_completeness(importance),
        "informativeness": info_test,
        "informativeness_train": info_train,
        "importance": importance.tolist(),
    }


def all_scores(
    codes: np.ndarray,
    factors: np.ndarray,
    num_bins: int = 20,
    train_fraction: float = 0.8,
    *,
    dci_config: DCIConfig,
    dci_train: tuple[np.ndarray, np.ndarray] | None = None,
) -> dict:
    """MIG, SAP and DCI of ``codes [N, C]`` against ``factors [N, K]`` in one nested dict.

    ``dci_train`` = (codes, factors) of another set (e.g. the training split) to fit DCI's predictors on,
    ``codes`` / ``factors`` then being the held-out set; without it DCI splits ``codes`` by ``train_fraction``.
    """
    if dci_train is None:
        scores = dci(codes, factors, train_fraction, config=dci_config)
    else:
        scores = dci_train_test(dci_train[0], dci_train[1], codes, factors, dci_config)
    return {
        "mig": mig(codes, factors, num_bins)["mig"],
        "sap": sap(codes, factors)["sap"],
        "dci": {k: v for k, v in scores.items() if k != "importance"},
    }


def _as_2d(values, name: str) -> np.ndarray:
    values = np.asarray(values)
    if values.ndim == 1:
        values = values[:, None]
    if values.ndim != 2:
        raise ValueError(f"{name} must be [N, dims], got shape {values.shape}")
    if values.dtype.kind == "f" and not np.all(np.isfinite(values)):
        raise ValueError(f"{name} holds {int(np.sum(~np.isfinite(values)))} non-finite values")
    return values


def _same_length(a: np.ndarray, b: np.ndarray) -> None:
    if len(a) != len(b):
        raise ValueError(f"codes and factors differ in length: {len(a)} vs {len(b)}")


def bins_for(n: int, num_bins: int, per_bin: int = 25) -> int:
    """At most ``num_bins`` bins, and at least ``per_bin`` points per bin on average: with fewer points
    the plug-in mutual information saturates at the bins' entropy for every code and MIG's gap goes to 0."""
    return int(max(2, min(num_bins, n // per_bin)))


def scores_with_null(codes: np.ndarray, factors: np.ndarray, scoring: NullScoring) -> dict:
    """MIG and SAP of ``codes [N, C]`` against ``factors [N, K]`` with a permutation null.

    The null shuffles the code rows across windows (breaking any relation to the factors while keeping
    each code's distribution); ``scoring.num_bins`` is capped by :func:`bins_for`; ``<score>_null95`` is the
    95th percentile of the score over ``scoring.permutations`` shuffles and ``<score>_excess = score −
    null95``: a code carries no more than noise where the excess is ≤ 0.
    """
    codes, factors = _as_2d(codes, "codes"), _as_2d(factors, "factors")
    rng = np.random.default_rng(scoring.seed)
    num_bins = bins_for(len(codes), scoring.num_bins)

    def both(c):
        return mig(c, factors, num_bins, binning=scoring.binning)["mig"], sap(c, factors)["sap"]

    mig_value, sap_value = both(codes)
    null = np.array([both(codes[rng.permutation(len(codes))]) for _ in range(scoring.permutations)])
    out = {"mig": mig_value, "sap": sap_value, "n": int(len(codes)), "bins": int(num_bins)}
    for j, name in enumerate(("mig", "sap")):
        q = float(np.percentile(null[:, j], 95)) if scoring.permutations else float("nan")
        out[f"{name}_null95"] = q
        out[f"{name}_excess"] = out[name] - q
    return out


def bins_for_groups(n_groups: int, num_bins: int, groups_per_cell: int) -> int:
    """At most ``num_bins`` bins B, and at least ``groups_per_cell`` independent groups per cell of a B × B
    table on average (at least 2 bins)."""
    return int(max(2, min(num_bins, math.isqrt(n_groups // groups_per_cell))))


def mutual_info_gap(mi: np.ndarray, entropy: np.ndarray) -> np.ndarray:
    """Per factor ``[K]``: (largest − second largest of ``mi [C, K]`` over codes) / ``entropy [K]`` (NaN where
    the entropy is 0)."""
    top = np.sort(mi, axis=0)[::-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(entropy > 0, (top[0] - top[1]) / entropy, np.nan)


def group_representatives(groups: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(first_row [G], group_of_row [N])``: the first row of each group and each row's group index."""
    _, first_row, group_of_row = np.unique(np.asarray(groups), return_index=True, return_inverse=True)
    return first_row, group_of_row.reshape(-1)


def check_constant_per_group(factors: np.ndarray, groups: np.ndarray) -> None:
    """``ValueError`` naming the first group (clip) in which a factor column of ``[N, K]`` varies."""
    first_row, group_of_row = group_representatives(groups)
    varies = np.any(factors != factors[first_row[group_of_row]], axis=1)
    if varies.any():
        row = int(np.flatnonzero(varies)[0])
        raise ValueError(f"factors vary within group {np.asarray(groups)[row].item()!r}: clustered scores need "
                         "factors constant per group (a clip's true factors)")  # fmt: skip


def group_shuffled_rows(first_row: np.ndarray, group_of_row: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Row index ``[N]`` that gives every row the first row of another group (the groups as
    :func:`group_representatives` gives them): with factors constant per group, indexing them with it
    shuffles the groups' factor values among the groups, each group's rows kept together (the null of
    clustered data, where a row-level shuffle would break the clusters)."""
    return first_row[rng.permutation(len(first_row))][group_of_row]


def clustered_scores_with_null(
    codes: np.ndarray, factors: np.ndarray, groups: np.ndarray, scoring: NullScoring
) -> dict:
    """MIG and SAP of ``codes [N, C]`` against ``factors [N, K]`` that are constant per group: the true
    factors of windows, one value per clip.

    Windows of one clip share their factors, so the independent samples are the clips, not the windows.
    With a bin per one or two clips (the 20 bins of :func:`scores_with_null` on the ~30 clips of a synthetic
    test subject) the plug-in MI of *any* code that tells the clips apart approaches the factor's entropy:
    it measures clip identity, and MIG's gap closes for every code. The plug-in MI of a code unrelated to a
    factor is biased up by about (B − 1)² / 2G nats for B bins and G groups, so here the B × B table of a code
    and a factor has at least ``scoring.groups_per_cell`` groups per cell (:func:`bins_for_groups`: 3 bins for 30
    clips, 7 for 150), which holds that bias near 6 % of the factor's entropy; and the null shuffles the
    factor values among the groups (:func:`group_shuffled_rows`), so that a null code keeps its clip
    structure.

    Returns ``mig`` (and ``mig_per_factor [K]``), ``sap`` (squared correlations, as :func:`sap`), each
    ``<score>_null95`` (95th percentile over ``scoring.permutations`` group shuffles), ``<score>_excess = score −
    null95``, ``n``, ``n_groups`` and ``bins``.
    """
    codes, factors = _as_2d(codes, "codes"), _as_2d(factors, "factors")
    _same_length(codes, factors)
    if scoring.permutations < 1:
        raise ValueError(f"clustered scores need at least one group shuffle, got {scoring.permutations}")
    check_constant_per_group(factors, groups)
    first_row, group_of_row = group_representatives(groups)
    n_groups = len(first_row)
    bins = bins_for_groups(n_groups, scoring.num_bins, scoring.groups_per_cell)
    code_bins, factor_bins = discretize(codes, bins, scoring.binning), discretize(factors, bins, scoring.binning)
    entropy = discrete_entropy(factor_bins)
    rng = np.random.default_rng(scoring.seed)
    shuffles = [group_shuffled_rows(first_row, group_of_row, rng) for _ in range(scoring.permutations)]

    def gaps(factor_rows):
        return mutual_info_gap(discrete_mutual_info(code_bins, factor_bins[factor_rows]), entropy)

    per_factor = gaps(np.arange(len(codes)))
    null_mig = [float(np.mean(gaps(rows))) for rows in shuffles]
    null_sap = [sap(codes, factors[rows])["sap"] for rows in shuffles]
    out = {"mig": float(np.mean(per_factor)), "mig_per_factor": per_factor.tolist(), "sap": sap(codes, factors)["sap"],
           "n": int(len(codes)), "n_groups": int(n_groups), "bins": int(bins)}  # fmt: skip
    for name, null in (("mig", null_mig), ("sap", null_sap)):
        out[f"{name}_null95"] = float(np.percentile(null, 95))
        out[f"{name}_excess"] = out[name] - out[f"{name}_null95"]
    return out


def grouped_split(groups: np.ndarray, train_fraction: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Row indices (train, test) of a split that keeps every group (clip) on one side."""
    groups = np.asarray(groups)
    names = np.unique(groups)
    order = np.random.default_rng(seed).permutation(len(names))
    n_train = int(round(train_fraction * len(names)))
    if n_train < 1 or n_train >= len(names):
        raise ValueError(f"a grouped split needs at least 2 groups on the two sides, got {len(names)} group(s)")
    train_names = set(names[order[:n_train]].tolist())
    in_train = np.array([g in train_names for g in groups.tolist()])
    return np.flatnonzero(in_train), np.flatnonzero(~in_train)
