"""Evaluation of a trained VAE and its sliders: the numbers of ``reports/metrics.json``.

Keys (nested; the first evaluated split, normally ``test``, at the top level, each further split under
``<split>.``, which gets the reconstruction, baseline and latent blocks only):

``recon.{mpjpe_cm, mpjpe_local_cm, mse_normalised}``
    Decode μ, de-normalise, compare joint positions with the input window: globally after integrating the
    root velocities from the window's first frame (``mpjpe_cm``, drift included), and in the body-local
    frame (``mpjpe_local_cm``); cm, mean over windows, frames and joints.
``baseline.pca_full_<k>.*`` and ``baseline.ae.*``
    The same for the full-space PCA baselines (:mod:`walkvae.analysis.baseline`, fitted on training
    windows) and an optional plain autoencoder.
``latent.{kl_per_dim, kl_total, active_units, total_correlation, mean_abs_offdiag_corr}``
    :mod:`walkvae.analysis.latent` on the μ / log σ² of the split.
``factors.{n_windows, n_clips, observed.<factor>, sd.<factor>}``
    The gait factors of the evaluated windows (:mod:`walkvae.analysis.gait`: measured on each window alone,
    the same function as for decoded clips): the fraction of windows where each is observed and its SD
    (the unit of every ``change_sd``).
``codes.<code>.{roles, encoding, generation}``
    Per code (:mod:`walkvae.analysis.codes`: ``vae_sliders``, ``latents``, ``pca5``, ``ae_sliders``): which
    slider takes which role (chosen on the training windows), the encoding block (Spearman / partial ρ of
    each slider with the factors) and the generation block (each role slider swept from random bases,
    :mod:`walkvae.analysis.claims`).
``disentanglement.<code>.{factors, mig, mig_null95, mig_excess, sap, sap_null95, sap_excess, dci.*}``
    MIG (quantile bins) and SAP with a permutation null; DCI fitted on the training windows and scored on
    the evaluated (held-out) ones. ``latents`` over the six factors of
    :data:`walkvae.analysis.gait.SCORED_FACTORS`, the slider codes over the three they claim.
``disentanglement_true``
    Only for sources with true factors (the synthetic set): the same scores against the true factors (the
    clip as the sample), and how the measured factors agree with them.
``calibration.<factor>.{slider, mae, bias, slope, r2, n}``
    For calibrated sliders (:mod:`walkvae.analysis.calibration`): on the claims' sweeps of ``vae_sliders``,
    the factor asked for through the slider's line (m, deg/s) against the decoded clip's.
``stability.pca_halves_angles_deg``
    Principal angles between the PCA slider subspaces fitted on the latent means of two halves of the
    training clips (the slider directions' sensitivity to the data).
``stability.regression_halves.{angles_deg.<factor>, subspace_angles_deg, max_angle_deg}``
    For sliders fitted to the gait factors: the same halves, the regression of the means on the factors
    (the fit the decoupling starts from); per claimed factor the angle between the two halves' steps.
``quality.{generated, reconstructed, real, real_low_passed}.*``
    :mod:`walkvae.analysis.quality` of decoded random slider settings, of the reconstructions, of the real
    windows, and (for a model with an output low-pass, ``model.output_smoothing`` > 0) of the real windows
    through the same low-pass: how much of the real clips' acceleration and jerk lies above its cut-off
    (on CMU mocap, most of it). Q compares with ``real``.
``claims``
    The verdict of every claim of ``../shared/EVALUATION.md`` (C1–C6, R, Q) with numbers, bootstrap
    intervals, thresholds and pass / fail; ``claims.by_code`` holds C1–C4 of every code (C5 compares them).
``failed_metrics``
    ``[{"key", "reason"}]`` for every metric that came out NaN / infinite (written as null) or raised.
"""

from __future__ import annotations

import math
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from walkvae.analysis import baseline as bl
from walkvae.analysis import calibration as calib
from walkvae.analysis import claims as cl
from walkvae.analysis import codes as cd
from walkvae.analysis import disentanglement as dis
from walkvae.analysis import gait
from walkvae.analysis import ground_truth as gt
from walkvae.analysis import latent as lat
from walkvae.analysis import quality as qual
from walkvae.analysis import stats as st
from walkvae.analysis.encoding import decode, encode
from walkvae.analysis.gait import Body
from walkvae.analysis.pca import (
    Sliders,
    dial_settings,
    fit_regression_sliders,
    fit_sliders,
    latent_steps,
    sliders_to_latent,
    subset,
)
from walkvae.features import local_frame as lf
from walkvae.models.conv_vae import low_pass
from walkvae.sections import strict_section

__all__ = ["Body", "EvalConfig", "EvalResult", "evaluate"]


@dataclass(frozen=True)
class EvalConfig:
    """The ``analysis.evaluate`` settings the library uses (see ``conf/analysis/default.yaml``)."""

    splits: Sequence[str]
    sources: Sequence[str] | None  # evaluate only windows of these sources (None = all)
    max_windows: int | None
    batch_size: int
    seed: int
    baseline_components: Sequence[int]
    clip_mean: str
    max_train_windows: int | None
    active_threshold: float
    scoring: dis.NullScoring
    max_points: int | None
    dci: dis.DCIConfig
    claims: cl.ClaimsConfig
    quality_samples: int
    quality_range: float
    contact_heights: Sequence[float] | None  # per foot joint (ankle, toe); None = the features' own

    @classmethod
    def from_config(cls, cfg: Mapping, batch_size: int, seed: int) -> EvalConfig:
        """From ``analysis.evaluate``; ``batch_size`` and ``seed`` are ``analysis.batch_size`` and ``.seed``."""
        where = "analysis.evaluate"
        cfg = strict_section(cfg, EVALUATE_KEYS, where)
        base = strict_section(cfg["baseline"], ("components", "clip_mean", "max_train_windows"), f"{where}.baseline")
        latent = strict_section(cfg["latent"], ("active_threshold",), f"{where}.latent")
        dcfg = strict_section(cfg["disentanglement"], ("num_bins", "binning", "null_permutations",
                                                          "groups_per_cell", "max_points", "dci"),
                              f"{where}.disentanglement")  # fmt: skip
        qcfg = strict_section(cfg["quality"], ("samples", "range", "contact_heights"), f"{where}.quality")
        return cls(
            splits=tuple(cfg["splits"]),
            sources=tuple(str(s) for s in cfg["sources"]) if cfg["sources"] else None,
            max_windows=cfg["max_windows"],
            batch_size=int(batch_size),
            seed=int(seed),
            baseline_components=tuple(int(k) for k in base["components"]),
            clip_mean=str(base["clip_mean"]),
            max_train_windows=base["max_train_windows"],
            active_threshold=float(latent["active_threshold"]),
            scoring=dis.NullScoring.from_config(dcfg, int(seed)),
            max_points=dcfg["max_points"],
            dci=dis.DCIConfig.from_config(dcfg["dci"], int(seed), f"{where}.disentanglement.dci"),
            claims=cl.ClaimsConfig.from_config(cfg["claims"], seed=int(seed)),
            quality_samples=int(qcfg["samples"]),
            quality_range=float(qcfg["range"]),
            contact_heights=tuple(float(h) for h in qcfg["contact_heights"]) if qcfg["contact_heights"] else None,
        )


#: The keys of ``analysis.evaluate``: :class:`EvalConfig`'s and those the stage reads itself (its outputs,
#: the autoencoder to compare with, ``fail_on_nan``, the figures' ``plots_cfg``).
EVALUATE_KEYS = ("splits", "sources", "metrics", "claims_table", "plots", "ae_model_dir", "max_windows",
                 "fail_on_nan", "baseline", "latent", "disentanglement", "claims", "quality", "plots_cfg")  # fmt: skip


# ----------------------------------------------------------------------------------------------------------
# Features → positions and proxies


def integrate_all(feats: np.ndarray, fps: float) -> np.ndarray:
    """Global positions ``[N, T, 21, 3]`` of features ``[N, T, 66]`` (each clip from the origin, facing +Z)."""
    return np.stack([lf.integrate(f, fps) for f in np.asarray(feats, dtype=np.float64)])


def local_positions(feats: np.ndarray) -> np.ndarray:
    """Body-local joint positions ``[N, T, 21, 3]`` of features ``[N, T, 66]``."""
    feats = np.asarray(feats, dtype=np.float64)
    n = lf.num_joints()
    return feats[..., : 3 * n].reshape(*feats.shape[:-1], n, 3)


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
    evidence: dict[str, cl.CodeEvidence] = field(default_factory=dict)
    sweep_values: tuple[float, ...] = ()


def clip_groups(windows: Mapping[str, np.ndarray], rows: np.ndarray) -> np.ndarray:
    """``"<source>/<clip>"`` of each window: the unit a bootstrap or a grouped split resamples."""
    sources = np.asarray(windows["source"]).astype(str)[rows] if "source" in windows else np.full(len(rows), "")
    return np.char.add(np.char.add(sources, "/"), np.asarray(windows["clip"]).astype(str)[rows])


def build_codes(model, normalizer, sliders: Sliders, x_train, baselines, ae_model, cfg: EvalConfig) -> dict:
    """The codes every claim is tested on (:mod:`walkvae.analysis.codes`), by name."""
    out = {
        "vae_sliders": cd.slider_code("vae_sliders", model, normalizer, sliders, cfg.batch_size),
        "latents": cd.latent_axes_code("latents", model, normalizer, x_train, cfg.batch_size),
    }
    if 5 in baselines:
        out["pca5"] = cd.clip_pca_code("pca5", baselines[5], normalizer, x_train)
    if ae_model is not None:
        out["ae_sliders"] = cd.pca_sliders_code(
            "ae_sliders", ae_model, normalizer, x_train, sliders.n_sliders, cfg.seed, cfg.batch_size
        )
    return out


def factors_block(factors: Mapping[str, np.ndarray], groups: np.ndarray) -> dict:
    """How many windows observe each factor, and its SD over them."""
    return {
        "n_windows": int(len(groups)),
        "n_clips": int(len(np.unique(groups))),
        "observed": {k: float(np.mean(np.isfinite(v))) for k, v in factors.items()},
        "sd": cl.data_sds(factors),
    }


def disentanglement_block(code_values, train_values, factors, train_factors, names, cfg: EvalConfig) -> dict:
    """MIG / SAP with their null on the evaluated windows, DCI fitted on the training windows."""
    f_eval, f_train = gait.factor_matrix(factors, names), gait.factor_matrix(train_factors, names)
    keep = st.finite_rows(*f_eval.T) & st.finite_rows(*code_values.T)
    keep_train = st.finite_rows(*f_train.T)
    pick = np.flatnonzero(keep)[subset(int(keep.sum()), cfg.max_points, cfg.seed)]
    out = {"factors": list(names)}
    out.update(
        dis.scores_with_null(code_values[pick], f_eval[pick], cfg.scoring)
    )
    scores = dis.dci_train_test(train_values[keep_train], f_train[keep_train], code_values[keep], f_eval[keep], cfg.dci)
    out["dci"] = {k: v for k, v in scores.items() if k != "importance"}
    return out


def pca_halves_angles(mu: np.ndarray, groups: np.ndarray, k: int, seed: int) -> dict:
    """Principal angles between the k-slider PCA subspaces of the latent means ``mu`` of two halves of the
    clips (``groups``)."""
    a, b = dis.grouped_split(groups, 0.5, seed)
    angles = st.principal_angles_deg(fit_sliders(mu[a], k, seed).basis, fit_sliders(mu[b], k, seed).basis)
    return {"pca_halves_angles_deg": angles, "max_angle_deg": max(angles)}


def regression_halves_angles(mu: np.ndarray, covariates: np.ndarray, groups: np.ndarray, factors: Sequence[str],
                             seed: int) -> dict:  # fmt: skip
    """The fitted sliders' first step, the regression of the latent means ``mu`` on ``covariates`` (the
    sliders' own ``factors``: the claimed ones, then the phase), fitted on two halves of the clips: per
    claimed factor the angle (0–180°: a slider's sign is its meaning) between the two halves' latent steps,
    and the principal angles between the two claimed subspaces."""
    k = len(gait.CLAIMED_FACTORS)
    halves = [
        latent_steps(fit_regression_sliders(mu[h], covariates[h, :k], covariates[h, k:], tuple(factors)))[:k]
        for h in dis.grouped_split(groups, 0.5, seed)
    ]
    unit = [steps / np.linalg.norm(steps, axis=1, keepdims=True) for steps in halves]
    angles = np.degrees(np.arccos(np.clip(np.sum(unit[0] * unit[1], axis=1), -1.0, 1.0)))
    return {
        "angles_deg": dict(zip(gait.CLAIMED_FACTORS, angles.tolist(), strict=True)),
        "subspace_angles_deg": st.principal_angles_deg(halves[0], halves[1]),
        "max_angle_deg": float(angles.max()),
    }


def stability_block(model, train: Mapping, sliders: Sliders, cfg: EvalConfig, failures: MetricFailures) -> dict:
    """``stability``: the PCA sliders' subspace over two halves of the training clips and, for sliders fitted
    to the gait factors, their regression steps' too (each part on its own: too few windows for the
    regression's halves leaves the PCA's)."""
    mu = encode(model, train["x"], cfg.batch_size)[0]
    out = failures.run("stability", lambda: pca_halves_angles(mu, train["groups"], sliders.n_sliders, cfg.seed)) or {}
    if gait.claimed_first(sliders.factors):
        covariates = gait.factor_matrix(train["factors"], tuple(sliders.factors))
        halves = failures.run("stability.regression_halves", lambda: regression_halves_angles(
            mu, covariates, train["groups"], sliders.factors, cfg.seed))  # fmt: skip
        if halves is not None:
            out["regression_halves"] = halves
    return out


def code_blocks(ev: cl.CodeEvidence, factors, sds, cfg: EvalConfig) -> dict:
    """``codes.<code>``: roles, encoding of the evaluated windows, generation of each swept slider."""
    values = np.asarray(cfg.claims.sweep_values)
    return {
        "reading": ev.code.reading,
        "roles": {role: k + 1 for role, k in ev.roles.items()},
        "encoding": cl.encoding_block(ev.enc_values, factors, ev.code.reading),
        "generation": {
            f"slider_{k + 1}": cl.generation_block(sw, values, sds, ev.code.reading, cfg.claims.monotone_tol_sd)
            for k, sw in ev.sweeps.items()
        },
    }


def _ground_truth(windows, rows, code_values, factors, groups, cfg) -> dict:
    claimed = [gt.TRUE_OF_PROXY[f] for f in gait.CLAIMED_FACTORS]
    every = [*claimed, gt.TRUE_OF_PROXY["cadence"], gt.TRUE_OF_PROXY["speed"]]
    truths = gt.window_truths(windows, rows, every)
    code_factors = {name: (every[:4] if name == "latents" else claimed) for name in code_values}
    measured = {k: v for k, v in factors.items() if k in gt.TRUE_OF_PROXY}
    return gt.ground_truth_block(code_values, code_factors, truths, groups, cfg.dci, cfg.scoring, measured)


def evaluate(
    model,
    normalizer,
    sliders: Sliders,
    windows: Mapping[str, np.ndarray],
    body: Body,
    cfg: EvalConfig,
    ae_model=None,
    log: Callable[[str], None] = print,
) -> EvalResult:
    """All metrics of ``model`` + ``sliders`` on the windows' splits ``cfg.splits`` (normalised ``X``).

    ``windows`` needs ``X``, ``split``, ``clip`` (and ``source``); where it carries true factors
    (``true_*`` arrays, the synthetic set) they add ``disentanglement_true``.
    """
    failures = MetricFailures()
    split = np.asarray(windows["split"]).astype(str)
    x_all = np.asarray(windows["X"])

    train_rows = np.flatnonzero(split == "train")
    if len(train_rows) == 0:
        raise ValueError("windows have no 'train' split to fit the baselines and choose the slider roles on")
    train_rows = train_rows[subset(len(train_rows), cfg.max_train_windows, cfg.seed)]
    x_train = x_all[train_rows]
    baselines = {}
    for k in cfg.baseline_components:
        log(f"evaluate: fitting the full-space PCA baseline with {k} components on {len(train_rows)} windows")
        fitted = failures.run(
            f"baseline.pca_full_{k}", lambda k=k: bl.fit_full_pca(x_train, k, cfg.clip_mean, cfg.seed)
        )
        if fitted is not None:
            baselines[k] = fitted
    log(f"evaluate: measuring the gait factors of {len(train_rows)} training windows")
    train = {
        "x": x_train,
        "factors": cl.with_derived(gait.measure(normalizer.invert(x_train), body)),
        "groups": clip_groups(windows, train_rows),
    }
    codes = build_codes(model, normalizer, sliders, x_train, baselines, ae_model, cfg)
    context = SplitContext(model, normalizer, sliders, body, cfg, baselines, ae_model, failures, codes, train, log)

    result = EvalResult(metrics={})
    evaluated = np.ones(len(split), dtype=bool)
    if cfg.sources is not None:
        evaluated = np.isin(np.asarray(windows["source"]).astype(str), cfg.sources)
    for i, name in enumerate(cfg.splits):
        rows = np.flatnonzero((split == name) & evaluated)
        if len(rows) == 0:
            of = "" if cfg.sources is None else f" of sources {list(cfg.sources)}"
            failures.errors.append({"key": name, "reason": f"no windows{of} in split {name!r}"})
            continue
        rows = rows[subset(len(rows), cfg.max_windows, cfg.seed)]
        log(f"evaluate: split {name}, {len(rows)} windows")
        block = _evaluate_split(context, windows, rows, result if i == 0 else None)
        if i == 0:
            result.metrics.update(block)
        else:
            result.metrics[name] = block

    result.metrics["sliders"] = {"explained_variance_ratio": sliders.explained_variance_ratio.tolist()}
    scrubbed, nan_failures = scrub_non_finite(result.metrics)
    result.metrics = scrubbed
    result.metrics["failed_metrics"] = failures.errors + nan_failures
    return result


@dataclass(frozen=True)
class SplitContext:
    """What every split's evaluation shares: the model, its sliders and baselines, the codes, the training
    windows' factors, the settings, and where failures and log lines go."""

    model: object
    normalizer: object
    sliders: Sliders
    body: Body
    cfg: EvalConfig
    baselines: Mapping[int, bl.FullPCA]
    ae_model: object | None
    failures: MetricFailures
    codes: Mapping[str, cd.Code]
    train: Mapping[str, object]
    log: Callable[[str], None]


def _evaluate_split(ctx: SplitContext, windows: Mapping[str, np.ndarray], rows: np.ndarray, result: EvalResult | None):
    """The metrics of one split; with ``result`` (the first split) also the claims, filling ``result``'s extras."""
    model, normalizer, sliders, body, cfg = ctx.model, ctx.normalizer, ctx.sliders, ctx.body, ctx.cfg
    baselines, ae_model, failures, codes, train, log = (
        ctx.baselines,
        ctx.ae_model,
        ctx.failures,
        ctx.codes,
        ctx.train,
        ctx.log,
    )
    run = failures.run
    x = np.asarray(windows["X"][rows], dtype=np.float64)
    feats = normalizer.invert(x)
    mu, logvar = encode(model, x, cfg.batch_size)
    x_rec = decode(model, mu, cfg.batch_size)
    rec_feats = normalizer.invert(x_rec)
    out: dict = {"n_windows": int(len(rows))}
    out["recon"] = run("recon", lambda: reconstruction(feats, rec_feats, body.fps, x, x_rec))

    base_out = {}
    for k, fitted in baselines.items():
        rec = bl.reconstruct_full(fitted, x)
        base_out[f"pca_full_{k}"] = run(
            f"baseline.pca_full_{k}", lambda rec=rec: reconstruction(feats, normalizer.invert(rec), body.fps, x, rec)
        )
    if ae_model is not None:

        def ae_block():
            ae_rec = decode(ae_model, encode(ae_model, x, cfg.batch_size)[0], cfg.batch_size)
            return reconstruction(feats, normalizer.invert(ae_rec), body.fps, x, ae_rec)

        base_out["ae"] = run("baseline.ae", ae_block)
    out["baseline"] = base_out
    out["latent"] = run("latent", lambda: lat.latent_summary(mu, logvar, cfg.active_threshold))
    if result is None:
        return out

    groups = clip_groups(windows, rows)
    factors = cl.with_derived(gait.measure(feats, body))
    sds = cl.data_sds(factors)
    out["factors"] = factors_block(factors, groups)
    identifiable = cl.identifiability(factors, groups, cfg.claims)

    evidence, by_code, code_out, dis_out, enc_values = {}, {}, {}, {}, {}
    for name, code in codes.items():
        ev = run(
            f"codes.{name}",
            lambda code=code: cl.gather_evidence(code, body, cfg.claims, x, train["x"], train["factors"], log=log),
        )
        if ev is None:
            continue
        evidence[name], enc_values[name] = ev, ev.enc_values
        code_out[name] = run(f"codes.{name}", lambda ev=ev: code_blocks(ev, factors, sds, cfg))
        by_code[name] = run(
            f"claims.by_code.{name}",
            lambda ev=ev: cl.code_claims(ev, factors, groups, sds, cfg.claims, identifiable["identifiable"]),
        )
        names = gait.SCORED_FACTORS if name == "latents" else gait.CLAIMED_FACTORS
        dis_out[name] = run(
            f"disentanglement.{name}",
            lambda code=code, ev=ev, names=names: disentanglement_block(
                ev.enc_values, code.encode(train["x"]), factors, train["factors"], names, cfg
            ),
        )
    out["codes"] = code_out
    out["disentanglement"] = dis_out
    if "vae_sliders" in evidence:
        sweeps, values = evidence["vae_sliders"].sweeps, cfg.claims.sweep_values
        out["calibration"] = run("calibration", lambda: calib.check_block(sliders, sweeps, values))
    if gt.has_truths(windows):
        out["disentanglement_true"] = run(
            "disentanglement_true", lambda: _ground_truth(windows, rows, enc_values, factors, groups, cfg)
        )
    out["stability"] = stability_block(model, train, sliders, cfg, failures)

    def quality():
        settings = dial_settings(sliders, cfg.quality_samples, cfg.quality_range, cfg.seed + 2, cfg.claims.phase_dial)
        gen = normalizer.invert(decode(model, sliders_to_latent(sliders, settings), cfg.batch_size))
        q_rows = subset(len(rows), cfg.quality_samples, cfg.seed)
        blocks = {
            "generated": quality_block(integrate_all(gen, body.fps), body, cfg.contact_heights),
            "reconstructed": quality_block(integrate_all(rec_feats[q_rows], body.fps), body, cfg.contact_heights),
            "real": quality_block(integrate_all(feats[q_rows], body.fps), body, cfg.contact_heights),
        }
        sigma = float(getattr(model, "output_smoothing", 0.0))
        if sigma > 0:
            low = low_pass(feats[q_rows], sigma)
            blocks["real_low_passed"] = quality_block(integrate_all(low, body.fps), body, cfg.contact_heights)
        return blocks

    out["quality"] = run("quality", quality)

    def claims():
        thr = cfg.claims.thresholds
        rec_factors = gait.measure(rec_feats, body)
        product = by_code.get("vae_sliders") or {}
        ae_local = (base_out.get("ae") or {}).get("mpjpe_local_cm")
        return {
            "code": "vae_sliders",
            "identifiability": identifiable,
            **{c: product[c] for c in ("C1", "C2", "C3", "C4", "effects") if c in product},
            "C5": cl.comparison_claims(by_code),
            "C6": cl.autoencoder_claim((out["recon"] or {}).get("mpjpe_local_cm"), ae_local, thr),
            "R": cl.reconstruction_claims(factors, rec_factors, groups, cfg.claims),
            "Q": cl.quality_claims(out["quality"], thr),
            "by_code": by_code,
        }

    out["claims"] = run("claims", claims)
    if out["claims"]:
        out["claims"]["summary"] = claims_summary(out["claims"])
    result.mu, result.factors = mu, factors
    result.slider_values = enc_values.get("vae_sliders")
    result.evidence, result.sweep_values = evidence, tuple(cfg.claims.sweep_values)
    return out


CLAIM_IDS = ("C1", "C2", "C3", "C4", "C5", "C6", "R", "Q")


def claims_summary(claims: Mapping) -> dict:
    """``{claim: status}`` and the counts of each status."""
    statuses = {c: (claims.get(c) or {}).get("status", "not_measured") for c in CLAIM_IDS}
    counts = {s: sum(v == s for v in statuses.values()) for s in ("pass", "fail", "not_identifiable", "not_measured")}
    return {"status": statuses, **{f"n_{k}": v for k, v in counts.items()}}
