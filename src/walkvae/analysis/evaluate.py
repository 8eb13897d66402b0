"""Evaluation of a trained VAE and its sliders: the numbers of ``reports/metrics.json``.

Keys (nested; the first evaluated split, normally ``test``, at the top level, each further split under
``<split>.``):

``recon.{mpjpe_cm, mpjpe_local_cm, mse_normalised}``
    Decode μ, de-normalise, compare joint positions with the input window: globally after integrating the
    root velocities from the window's first frame (``mpjpe_cm``, drift included), and in the body-local
    frame (``mpjpe_local_cm``); cm, mean over windows, frames and joints.
``baseline.pca_full_<k>.{mpjpe_cm, mpjpe_local_cm, mse_normalised, spearman}`` and ``baseline.ae.*``
    The same for the full-space PCA baselines (:mod:`walkvae.analysis.baseline`, fitted on training
    windows) and an optional plain autoencoder. ``spearman`` (PCA baselines, top-level split only): the
    Spearman ρ of each baseline component with each proxy, as for the sliders.
``latent.{kl_per_dim, kl_total, active_units, total_correlation, mean_abs_offdiag_corr}``
    :mod:`walkvae.analysis.latent` on the μ / log σ² of the split.
``disentanglement.{latents, sliders, pca5}.{mig, sap, dci.{disentanglement, completeness, informativeness,
informativeness_train}}``
    :mod:`walkvae.analysis.disentanglement` of the 20 latent means, the 3 slider coordinates of μ and the
    first 5 full-space PCA coefficients, against the windows' gait proxies (``disentanglement.factors``).
    DCI's predictors are fitted on (up to ``max_train_windows`` of) the train split and scored on the
    evaluated split (``dci_fit_on: train``; test has only ~100 windows), or on a split of it (``split``).
``disentanglement_true.*``
    only for sources with true factors (the synthetic set): the same scores against the true factors, for
    the latents, sliders, PCA-5 and the AE, and how the measured proxies agree with the true factors
    (:mod:`walkvae.analysis.ground_truth`).
``sliders.explained_variance_ratio``, ``sliders.spearman.{slider_k, abs_slider_k}.<proxy>``
    Spearman ρ over the split's windows between each slider coordinate of μ (and its magnitude) and each
    measured proxy.
``sliders.consistency.slider_k.<proxy>.{mean_change_per_unit, sign_agreement, cv}``
    From ``base_points`` random settings of the other sliders, slider k is set to ``at`` ± ``delta``; both
    are decoded and the proxies measured on the decoded clips. ``sign_agreement`` = the fraction of base
    points whose change has the majority sign, ``cv`` = std / |mean| of the change.
``quality.{generated, reconstructed, real}.{foot_skating_cm_s, contact_fraction, bone_length_std_cm,
acceleration_m_s2, jerk_m_s3}``
    :mod:`walkvae.analysis.quality` of ``samples`` decoded random slider settings, of the reconstructions,
    and of the real windows.
``failed_metrics``
    ``[{"key", "reason"}]`` for every metric that came out NaN / infinite (written as null) or raised.
"""

from __future__ import annotations

import math
import traceback
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.stats

from walkvae.analysis import baseline as bl
from walkvae.analysis import disentanglement as dis
from walkvae.analysis import ground_truth as gt
from walkvae.analysis import latent as lat
from walkvae.analysis import quality as qual
from walkvae.analysis.encoding import decode, encode
from walkvae.analysis.pca import Sliders, latent_to_sliders, sliders_to_latent, subset
from walkvae.features import factors as fac
from walkvae.features import local_frame as lf

Integrator = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Body:
    """What the metrics need to know of the skeleton and the motion features."""

    fps: float
    parents: Sequence[int]
    roles: lf.JointRoles
    contacts: fac.ContactParams

    @property
    def feet(self) -> list[int]:
        return list(self.roles.feet)

    @property
    def contact_heights(self) -> list[float]:
        per_foot = list(self.contacts.heights)
        return per_foot[: len(self.roles.left_foot)] + per_foot[: len(self.roles.right_foot)]


@dataclass(frozen=True)
class EvalConfig:
    """The ``analysis.evaluate`` settings the library uses (see ``conf/analysis/default.yaml``)."""

    splits: Sequence[str] = ("test", "val")
    max_windows: int | None = 4000
    batch_size: int = 512
    seed: int = 0
    baseline_components: Sequence[int] = (5, 20)
    clip_mean: str = "scalar"
    max_train_windows: int | None = 8000
    active_threshold: float = 0.01
    factors: Sequence[str] = ("step_left", "step_right", "turning_deg", "speed")
    num_bins: int = 20
    train_fraction: float = 0.8
    dci_fit_on: str = "train"  # "train": DCI predictors fitted on the train split; "split": on part of each split
    max_points: int | None = 3000
    dci: dis.DCIConfig = field(default_factory=dis.DCIConfig)
    proxies: Sequence[str] = ("step_left", "step_right", "turning_deg", "speed", "cadence")
    base_points: int = 100
    consistency_range: float = 2.0
    consistency_at: float = 1.0
    delta: float = 0.5
    quality_samples: int = 500
    quality_range: float = 2.0
    contact_heights: Sequence[float] | None = None  # per foot joint (ankle, toe); None = the features' own

    @classmethod
    def from_config(cls, cfg: Mapping, batch_size: int = 512, seed: int = 0) -> EvalConfig:
        base, dcfg, sl = cfg.get("baseline", {}), cfg.get("disentanglement", {}), cfg.get("sliders", {})
        cons, qcfg = sl.get("consistency", {}), cfg.get("quality", {})
        d = dcfg.get("dci", {})
        defaults = cls()
        return cls(
            splits=tuple(cfg.get("splits", defaults.splits)),
            max_windows=cfg.get("max_windows", defaults.max_windows),
            batch_size=int(batch_size),
            seed=int(seed),
            baseline_components=tuple(int(k) for k in base.get("components", defaults.baseline_components)),
            clip_mean=str(base.get("clip_mean", defaults.clip_mean)),
            max_train_windows=base.get("max_train_windows", defaults.max_train_windows),
            active_threshold=float(cfg.get("latent", {}).get("active_threshold", defaults.active_threshold)),
            factors=tuple(dcfg.get("factors", defaults.factors)),
            num_bins=int(dcfg.get("num_bins", defaults.num_bins)),
            train_fraction=float(dcfg.get("train_fraction", defaults.train_fraction)),
            dci_fit_on=str(dcfg.get("dci_fit_on", defaults.dci_fit_on)),
            max_points=dcfg.get("max_points", defaults.max_points),
            dci=dis.DCIConfig(
                model=str(d.get("model", "gbt_regressor")),
                n_estimators=int(d.get("n_estimators", 50)),
                max_depth=int(d.get("max_depth", 3)),
                num_bins=int(d.get("num_bins", 20)),
                lasso_alpha=float(d.get("lasso_alpha", 0.01)),
                seed=int(seed),
            ),
            proxies=tuple(sl.get("proxies", defaults.proxies)),
            base_points=int(cons.get("base_points", defaults.base_points)),
            consistency_range=float(cons.get("range", defaults.consistency_range)),
            consistency_at=float(cons.get("at", defaults.consistency_at)),
            delta=float(cons.get("delta", defaults.delta)),
            quality_samples=int(qcfg.get("samples", defaults.quality_samples)),
            quality_range=float(qcfg.get("range", defaults.quality_range)),
            contact_heights=tuple(float(h) for h in qcfg["contact_heights"]) if qcfg.get("contact_heights") else None,
        )


# ----------------------------------------------------------------------------------------------------------
# Features → positions and proxies


def integrate_all(feats: np.ndarray, fps: float) -> np.ndarray:
    """Global positions ``[N, T, 21, 3]`` of features ``[N, T, 66]`` (each clip from the origin, facing +Z)."""
    return np.stack([lf.integrate(f, fps) for f in np.asarray(feats, dtype=np.float64)])


def local_positions(feats: np.ndarray) -> np.ndarray:
    """Body-local joint positions ``[N, T, 21, 3]`` of features ``[N, T, 66]``."""
    feats = np.asarray(feats, dtype=np.float64)
    return feats[..., : 3 * lf.NUM_JOINTS].reshape(*feats.shape[:-1], lf.NUM_JOINTS, 3)


def clip_proxies(feats: np.ndarray, body: Body) -> dict[str, float]:
    """Gait proxies (:data:`walkvae.features.factors.FACTOR_KEYS`) of one decoded clip ``[T, 66]``.

    The clip is integrated from the origin on the ground (the features' local heights are above the
    ground, so the ground is at 0) and its facing is the integrated yaw rate, as the features define it.
    A decoded clip has no frames around it, so a foot that makes no step inside it (in contact from
    frame 0 on, about 4 clips in 10 at 1.6 steps/s) would get step length 0: for the step lengths only,
    such a foot's contact at frame 0 counts as a step measured at frame 0 (on the CMU test windows this
    raises the correlation with the windows' own step proxies from 0.47 to 0.71 (left) and 0.76 (right)).
    """
    feats = np.asarray(feats, dtype=np.float64)
    positions = lf.integrate(feats, body.fps)
    yaw = np.concatenate([[0.0], np.cumsum(feats[:-1, lf.YAW_RATE] / body.fps)])
    origin = positions[:, body.roles.root].copy()
    origin[:, 1] = 0.0
    frame = lf.BodyFrame(origin=origin, yaw=yaw, ground=0.0)
    gait = fac.clip_gait(positions, feats, frame, body.roles, body.contacts, body.fps)
    out = fac.window_factors(gait, 0, len(feats))
    ankle_l, ankle_r = positions[:, body.roles.left_foot[0]], positions[:, body.roles.right_foot[0]]
    for key, onsets, contacts, a, b in (
        ("step_left", gait.onsets_left, gait.contacts_left, ankle_l, ankle_r),
        ("step_right", gait.onsets_right, gait.contacts_right, ankle_r, ankle_l),
    ):
        if len(onsets) == 0 and contacts[0]:
            out[key] = float(fac.planar_distance(a[0], b[0]))
    return out


def decoded_proxies(feats: np.ndarray, body: Body, keys: Sequence[str]) -> np.ndarray:
    """Proxies ``[N, len(keys)]`` of decoded clips ``[N, T, 66]``."""
    return np.array([[clip_proxies(f, body)[k] for k in keys] for f in feats], dtype=np.float64)


# ----------------------------------------------------------------------------------------------------------
# Metric blocks


def reconstruction(true_feats: np.ndarray, rec_feats: np.ndarray, fps: float, x_true=None, x_rec=None) -> dict:
    """MPJPE (cm) globally after integration and in the body-local frame; optionally the normalised MSE."""
    glob = np.linalg.norm(integrate_all(true_feats, fps) - integrate_all(rec_feats, fps), axis=-1)
    loc = np.linalg.norm(local_positions(true_feats) - local_positions(rec_feats), axis=-1)
    out = {"mpjpe_cm": float(glob.mean() * 100.0), "mpjpe_local_cm": float(loc.mean() * 100.0)}
    if x_true is not None and x_rec is not None:
        out["mse_normalised"] = float(np.mean((np.asarray(x_true) - np.asarray(x_rec)) ** 2))
    return out


def spearman_table(
    codes: np.ndarray, factors: np.ndarray, factor_names: Sequence[str], prefix: str, with_abs: bool = True
) -> dict:
    """``{prefix_k: {factor: ρ}}`` (and ``abs_prefix_k`` for |code|) of codes ``[N, K]`` vs factors ``[N, P]``."""
    out: dict[str, dict[str, float]] = {}
    variants = [("", codes)] + ([("abs_", np.abs(codes))] if with_abs else [])
    for tag, values in variants:
        for k in range(values.shape[1]):
            row = {}
            for j, name in enumerate(factor_names):
                with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
                    warnings.simplefilter("ignore", scipy.stats.ConstantInputWarning)  # NaN → a listed failure
                    rho = scipy.stats.spearmanr(values[:, k], factors[:, j]).statistic
                row[name] = float(rho)
            out[f"{tag}{prefix}_{k + 1}"] = row
    return out


def consistency(model, normalizer, sliders: Sliders, body: Body, cfg: EvalConfig, proxies: Sequence[str]) -> dict:
    """Per slider and proxy: how the proxy changes when that slider moves, over random other sliders."""
    rng = np.random.default_rng(cfg.seed + 1)
    k_all = sliders.n_sliders
    out = {}
    for k in range(k_all):
        base = np.clip(rng.normal(size=(cfg.base_points, k_all)), -cfg.consistency_range, cfg.consistency_range)
        base[:, k] = cfg.consistency_at
        plus, minus = base.copy(), base.copy()
        plus[:, k] += cfg.delta
        minus[:, k] -= cfg.delta
        settings = np.concatenate([plus, minus])
        feats = normalizer.invert(decode(model, sliders_to_latent(sliders, settings), cfg.batch_size))
        values = decoded_proxies(feats, body, proxies)
        change = values[: cfg.base_points] - values[cfg.base_points :]
        per = {}
        for j, name in enumerate(proxies):
            d = change[:, j]
            mean = float(d.mean())
            agree = float(max(np.mean(d > 0), np.mean(d < 0)))
            per[name] = {
                "mean_change_per_unit": mean / (2 * cfg.delta),
                "sign_agreement": agree,
                "cv": float(d.std() / abs(mean)) if mean != 0 else float("nan"),
            }
        out[f"slider_{k + 1}"] = per
    return out


def random_slider_settings(n: int, k: int, limit: float, seed: int) -> np.ndarray:
    """``[n, k]`` slider values drawn from N(0, 1), clipped to ±``limit``."""
    return np.clip(np.random.default_rng(seed).normal(size=(n, k)), -limit, limit)


def quality_block(positions: np.ndarray, body: Body, heights: Sequence[float] | None = None) -> dict:
    """:func:`walkvae.analysis.quality.quality_summary` with a foot joint in contact below its height (up to
    ``heights`` per joint of a foot, ankle then toe; default the features' contact heights)."""
    per_joint = body.contact_heights
    if heights is not None:
        n_l, n_r = len(body.roles.left_foot), len(body.roles.right_foot)
        if len(heights) < max(n_l, n_r):
            raise ValueError(f"quality.contact_heights has {len(heights)} value(s) for {max(n_l, n_r)} foot joints")
        per_joint = list(heights[:n_l]) + list(heights[:n_r])
    return qual.quality_summary(positions, body.fps, body.parents, body.feet, per_joint)


# ----------------------------------------------------------------------------------------------------------
# Failures


class MetricFailures:
    """Collects metric blocks that raised, so the rest of the evaluation still runs."""

    def __init__(self) -> None:
        self.errors: list[dict[str, str]] = []

    def run(self, key: str, fn: Callable[[], object]):
        try:
            return fn()
        except Exception as err:  # noqa: BLE001 — one metric failing must not hide the others
            last = traceback.extract_tb(err.__traceback__)[-1]
            self.errors.append({"key": key, "reason": f"{type(err).__name__}: {err} ({last.filename}:{last.lineno})"})
            return None


def scrub_non_finite(tree, prefix: str = "") -> tuple[object, list[dict[str, str]]]:
    """Replace NaN / ±inf leaves of a nested dict / list by ``None``; return the tree and the failures."""
    failures: list[dict[str, str]] = []

    def walk(node, key):
        if isinstance(node, Mapping):
            return {k: walk(v, f"{key}.{k}" if key else str(k)) for k, v in node.items()}
        if isinstance(node, list | tuple):
            return [walk(v, f"{key}[{i}]") for i, v in enumerate(node)]
        if isinstance(node, float | np.floating) and not math.isfinite(float(node)):
            failures.append({"key": key, "reason": f"{float(node)} (not a finite number)"})
            return None
        return node

    return walk(tree, prefix), failures


# ----------------------------------------------------------------------------------------------------------
# The whole evaluation


@dataclass
class EvalResult:
    """The metrics and what the plots need (of the first split)."""

    metrics: dict
    mu: np.ndarray | None = None
    slider_values: np.ndarray | None = None
    factors: dict[str, np.ndarray] = field(default_factory=dict)
    pca5_codes: np.ndarray | None = None


def _factor_matrix(windows: Mapping[str, np.ndarray], rows: np.ndarray, names: Sequence[str]) -> np.ndarray:
    missing = [n for n in names if n not in windows]
    if missing:
        raise KeyError(f"windows lack proxy factor array(s) {missing}")
    return np.stack([np.asarray(windows[n], dtype=np.float64)[rows] for n in names], axis=1)


def evaluate(
    model,
    normalizer,
    sliders: Sliders,
    windows: Mapping[str, np.ndarray],
    body: Body,
    cfg: EvalConfig,
    ae_model=None,
    log: Callable[[str], None] = print,
    true_factors: Mapping[str, Mapping[str, Mapping[str, float]]] | None = None,
) -> EvalResult:
    """All metrics of ``model`` + ``sliders`` on the windows' splits ``cfg.splits`` (normalised ``X``).

    ``true_factors`` (``source -> clip -> true_* value``, :func:`walkvae.analysis.ground_truth.source_true_factors`)
    adds the ``disentanglement_true`` block for windows whose clip has them (needs ``source`` and ``clip``
    arrays in ``windows``).
    """
    failures = MetricFailures()
    split = np.asarray(windows["split"]).astype(str)
    x_all = np.asarray(windows["X"])

    train_rows = np.flatnonzero(split == "train")
    if len(train_rows) == 0:
        raise ValueError("windows have no 'train' split to fit the PCA baselines on")
    train_rows = train_rows[subset(len(train_rows), cfg.max_train_windows, cfg.seed)]
    baselines = {}
    for k in cfg.baseline_components:
        log(f"evaluate: fitting the full-space PCA baseline with {k} components on {len(train_rows)} windows")
        fitted = failures.run(
            f"baseline.pca_full_{k}", lambda k=k: bl.fit_full_pca(x_all[train_rows], k, cfg.clip_mean, cfg.seed)
        )
        if fitted is not None:
            baselines[k] = fitted

    dci_train = None
    if cfg.dci_fit_on == "train":
        mu_train = encode(model, x_all[train_rows], cfg.batch_size)[0]
        dci_train = {"latents": mu_train, "sliders": latent_to_sliders(sliders, mu_train)}
        if 5 in baselines:
            dci_train["pca5"] = bl.encode_full(baselines[5], x_all[train_rows])[0]
        f_train = _factor_matrix(windows, train_rows, list(cfg.factors))
        dci_train = {k: (v, f_train) for k, v in dci_train.items()}
    elif cfg.dci_fit_on != "split":
        raise ValueError(f"analysis.evaluate.disentanglement.dci_fit_on must be train or split, not {cfg.dci_fit_on!r}")

    result = EvalResult(metrics={})
    for i, name in enumerate(cfg.splits):
        rows = np.flatnonzero(split == name)
        if len(rows) == 0:
            failures.errors.append({"key": name, "reason": f"no windows in split {name!r}"})
            continue
        rows = rows[subset(len(rows), cfg.max_windows, cfg.seed)]
        log(f"evaluate: split {name}, {len(rows)} windows")
        block, extras = _evaluate_split(
            model, normalizer, sliders, windows, rows, body, cfg, baselines, ae_model, failures, dci_train,
            full=(i == 0), true_factors=true_factors,
        )  # fmt: skip
        if i == 0:
            result.metrics.update(block)
            result.mu, result.slider_values, result.factors, result.pca5_codes = extras
        else:
            result.metrics[name] = block

    result.metrics["sliders"] = {
        "explained_variance_ratio": sliders.explained_variance_ratio.tolist(),
        **result.metrics.get("sliders", {}),
    }
    scrubbed, nan_failures = scrub_non_finite(result.metrics)
    result.metrics = scrubbed
    result.metrics["failed_metrics"] = failures.errors + nan_failures
    return result


def _ground_truth(windows, rows, codes, factor_names, proxies, proxy_names, table, x, body, cfg) -> dict:
    """``disentanglement_true``: the codes scored against the windows' true factors, and the proxies'
    agreement with them (:func:`walkvae.analysis.ground_truth.ground_truth_block`)."""
    names = gt.true_names(factor_names)
    sources, clips = np.asarray(windows["source"])[rows], np.asarray(windows["clip"])[rows]
    true = gt.window_true_factors(table, sources, clips, names)
    extra = [gt.TRUE_OF_PROXY[p] for p in proxy_names if p in gt.TRUE_OF_PROXY and gt.TRUE_OF_PROXY[p] not in names]
    truths = {n: gt.window_true_factors(table, sources, clips, [n])[:, 0] for n in extra}
    measured = {p: proxies[:, j] for j, p in enumerate(proxy_names) if p in gt.TRUE_OF_PROXY}
    return gt.ground_truth_block(
        codes, true, names, measured, truths, (x.shape[1] - 1) / body.fps, cfg.num_bins, cfg.train_fraction, cfg.dci
    )


def _evaluate_split(
    model, normalizer, sliders, windows, rows, body, cfg, baselines, ae_model, failures, dci_train, full,
    true_factors=None,
):
    run = failures.run
    x = np.asarray(windows["X"][rows], dtype=np.float64)
    feats = normalizer.invert(x)
    mu, logvar = encode(model, x, cfg.batch_size)
    x_rec = decode(model, mu, cfg.batch_size)
    rec_feats = normalizer.invert(x_rec)
    out: dict = {"n_windows": int(len(rows))}
    out["recon"] = run("recon", lambda: reconstruction(feats, rec_feats, body.fps, x, x_rec))

    factor_names = list(cfg.factors)
    proxy_names = list(cfg.proxies)
    factors = _factor_matrix(windows, rows, factor_names)
    proxies = _factor_matrix(windows, rows, proxy_names)
    values = latent_to_sliders(sliders, mu)

    base_out, pca5 = {}, None
    for k, fitted in baselines.items():
        coeffs, offsets = bl.encode_full(fitted, x)
        rec = bl.decode_full(fitted, coeffs, offsets)
        entry = run(
            f"baseline.pca_full_{k}", lambda rec=rec: reconstruction(feats, normalizer.invert(rec), body.fps, x, rec)
        )
        if entry is not None and full and k == 5:
            entry["spearman"] = spearman_table(
                coeffs[:, : min(k, 5)], proxies, proxy_names, "component", with_abs=False
            )
        base_out[f"pca_full_{k}"] = entry
        if k == 5:
            pca5 = coeffs
    ae_mu = encode(ae_model, x, cfg.batch_size)[0] if ae_model is not None else None
    if ae_model is not None:

        def ae_block():
            ae_rec = decode(ae_model, ae_mu, cfg.batch_size)
            return reconstruction(feats, normalizer.invert(ae_rec), body.fps, x, ae_rec)

        base_out["ae"] = run("baseline.ae", ae_block)
    out["baseline"] = base_out
    out["latent"] = run("latent", lambda: lat.latent_summary(mu, logvar, cfg.active_threshold))

    pick = subset(len(rows), cfg.max_points, cfg.seed)
    codes = {"latents": mu, "sliders": values}
    if pca5 is not None:
        codes["pca5"] = pca5
    dis_out = {"factors": factor_names}
    for code_name, c in codes.items():
        dis_out[code_name] = run(
            f"disentanglement.{code_name}",
            lambda c=c, n=code_name: dis.all_scores(
                c[pick], factors[pick], cfg.num_bins, cfg.train_fraction, cfg.dci, (dci_train or {}).get(n)
            ),
        )
    out["disentanglement"] = dis_out
    if true_factors:
        true_codes = codes if ae_mu is None else {**codes, "ae": ae_mu}
        out["disentanglement_true"] = run(
            "disentanglement_true",
            lambda: _ground_truth(
                windows, rows, true_codes, factor_names, proxies, proxy_names, true_factors, x, body, cfg
            ),
        )

    if not full:
        return out, None
    out["sliders"] = {
        "spearman": run("sliders.spearman", lambda: spearman_table(values, proxies, proxy_names, "slider")),
        "consistency": run(
            "sliders.consistency", lambda: consistency(model, normalizer, sliders, body, cfg, proxy_names)
        ),
    }

    def quality():
        settings = random_slider_settings(cfg.quality_samples, sliders.n_sliders, cfg.quality_range, cfg.seed + 2)
        gen = normalizer.invert(decode(model, sliders_to_latent(sliders, settings), cfg.batch_size))
        q_rows = subset(len(rows), cfg.quality_samples, cfg.seed)
        return {
            "generated": quality_block(integrate_all(gen, body.fps), body, cfg.contact_heights),
            "reconstructed": quality_block(integrate_all(rec_feats[q_rows], body.fps), body, cfg.contact_heights),
            "real": quality_block(integrate_all(feats[q_rows], body.fps), body, cfg.contact_heights),
        }

    out["quality"] = run("quality", quality)
    fdict = {n: proxies[:, j] for j, n in enumerate(proxy_names)}
    return out, (mu, values, fdict, pca5)
