"""The evaluate stage end to end: load the model dir, compute the metrics, draw the figures, log to MLflow."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from walkvae import tracking
from walkvae.analysis import encoding, plots
from walkvae.analysis.evaluate import Body, EvalConfig, EvalResult, evaluate, integrate_all
from walkvae.analysis.latent import correlation_matrix
from walkvae.analysis.pca import Sliders, load_sliders, sliders_to_latent
from walkvae.analysis.windows import load_windows
from walkvae.features import local_frame as lf
from walkvae.features.windows import FeatureConfig
from walkvae.io import atomic_write_json

#: Figures written into the plots folder (DVC plots; also MLflow artifacts).
FIGURES = {
    "loss": "loss_curves.png",
    "grid": "slider_grid_first_pose.png",
    "strips": "slider_strips.png",
    "scatter": "slider_vs_proxy.png",
    "corr": "latent_correlation.png",
    "spearman": "slider_proxy_spearman.png",
    "gif": "slider_extremes.gif",
}


def parents_from_skeleton(skeleton: Mapping, names: Sequence[str] = lf.COMMON21) -> list[int]:
    """Parent indices (into ``names``) from the ``skeleton`` config section (``joints: [{name, parent}]``)."""
    joints = skeleton.get("joints") if isinstance(skeleton, Mapping) else None
    if not joints:
        raise KeyError("params.yaml skeleton.joints is missing: the common skeleton's joints and parents are needed")
    parent_of = {j["name"]: j.get("parent") for j in joints}
    missing = [n for n in names if n not in parent_of]
    if missing:
        raise KeyError(f"params.yaml skeleton.joints lacks joint(s) {missing}")
    out = []
    for n in names:
        p = parent_of[n]
        if p is not None and p not in names:
            raise KeyError(f"params.yaml skeleton.joints: parent {p!r} of {n!r} is not one of the common joints")
        out.append(-1 if p is None else list(names).index(p))
    return out


def body_from_params(params: Mapping) -> Body:
    """The :class:`Body` (fps, parents, joint roles, contact thresholds) of the composed params."""
    fcfg = FeatureConfig.from_config(params.get("features") or {})
    return Body(
        fps=fcfg.fps,
        parents=parents_from_skeleton(params.get("skeleton") or {}),
        roles=lf.JointRoles.from_names(lf.COMMON21, fcfg.roles),
        contacts=fcfg.contacts,
    )


@dataclass(frozen=True)
class Paths:
    model_dir: Path
    windows: Path
    stats: Path
    sliders: Path
    metrics: Path
    plots: Path
    ae_model_dir: Path | None = None


def load_model(model_dir: Path, stats: Path):
    """``walkvae.models.load_trained`` after checking the model was trained on these normaliser stats."""
    from walkvae.models import load_trained

    encoding.check_stats(model_dir, stats)
    return load_trained(model_dir)


def run_evaluation(
    paths: Paths,
    body: Body,
    cfg: EvalConfig,
    plot_cfg: Mapping,
    fail_on_nan: bool = False,
    artifact_path: str | None = None,
    tracking_uri: str | None = None,
    log: Callable[[str], None] = print,
    true_factors: Mapping | None = None,
) -> dict:
    """Evaluate, write ``metrics.json`` and the figures, log both to the model's MLflow run; the metrics."""
    from walkvae.features.normalize import Normalizer

    model = load_model(paths.model_dir, paths.stats)
    ae = load_model(paths.ae_model_dir, paths.stats) if paths.ae_model_dir else None
    normalizer = Normalizer.load(paths.stats)
    sliders = load_sliders(paths.sliders)
    if sliders.latent_dim != getattr(model, "latent_dim", sliders.latent_dim):
        raise ValueError(
            f"{paths.sliders}: sliders are for a {sliders.latent_dim}-d latent, "
            f"the model in {paths.model_dir} has {model.latent_dim}: rerun the pca stage"
        )
    keys = ["X", "split", *dict.fromkeys([*cfg.factors, *cfg.proxies]), *(["source", "clip"] if true_factors else [])]
    windows = load_windows(paths.windows, keys)
    result = evaluate(model, normalizer, sliders, windows, body, cfg, ae_model=ae, log=log, true_factors=true_factors)
    _, figure_errors = make_figures(result, model, normalizer, sliders, body, paths, plot_cfg, log)
    result.metrics["failed_metrics"] += figure_errors
    atomic_write_json(paths.metrics, result.metrics)
    log(f"evaluate: wrote {paths.metrics}")
    for failure in result.metrics["failed_metrics"]:
        print(f"evaluate: metric FAILED {failure['key']}: {failure['reason']}", file=sys.stderr)

    run_id = encoding.find_run_id(paths.model_dir)
    if run_id:
        split_names = set(cfg.splits[1:])
        top = {k: v for k, v in result.metrics.items() if k not in split_names}
        metrics = tracking.numeric_metrics(top, f"eval/{cfg.splits[0]}/")
        for name in split_names & set(result.metrics):
            metrics.update(tracking.numeric_metrics(result.metrics[name], f"eval/{name}/"))
        tracking.log_to_run(
            run_id,
            encoding.find_tracking_uri(paths.model_dir) or tracking_uri,
            metrics,
            {"eval.failed_metrics": len(result.metrics["failed_metrics"])},
            [paths.metrics, paths.plots],
            artifact_path="evaluation",
        )
        log(f"evaluate: logged {len(metrics)} metrics and the figures to MLflow run {run_id}")
    else:
        log(f"evaluate: {paths.model_dir} records no MLflow run id; nothing logged to MLflow")
    if fail_on_nan and result.metrics["failed_metrics"]:
        raise RuntimeError(f"{len(result.metrics['failed_metrics'])} metric(s) failed (see {paths.metrics})")
    return result.metrics


def make_figures(
    result: EvalResult,
    model,
    normalizer,
    sliders: Sliders,
    body: Body,
    paths: Paths,
    plot_cfg: Mapping,
    log: Callable[[str], None] = print,
) -> tuple[dict[str, str], list[dict[str, str]]]:
    """Draw every figure into ``paths.plots``; ``({figure: path}, [{"key", "reason"} of figures that failed])``."""
    from walkvae.analysis.encoding import decode

    out_dir = paths.plots
    out_dir.mkdir(parents=True, exist_ok=True)
    names = lf.COMMON21
    values = [float(v) for v in plot_cfg.get("grid_values", [-2, -1, 0, 1, 2])]
    frames = [int(f) for f in plot_cfg.get("strip_frames", [0, 15, 30, 45, 60])]
    k = sliders.n_sliders
    written: dict[str, str] = {}
    errors: list[dict[str, str]] = []

    def positions_of(settings: np.ndarray) -> np.ndarray:
        feats = normalizer.invert(decode(model, sliders_to_latent(sliders, settings)))
        return integrate_all(feats, body.fps)

    def attempt(key: str, fn) -> None:
        try:
            fn(out_dir / FIGURES[key])
            written[key] = str(out_dir / FIGURES[key])
        except Exception as err:  # noqa: BLE001 — one figure failing must not lose the metrics
            log(f"evaluate: figure {FIGURES[key]} failed: {type(err).__name__}: {err}")
            errors.append({"key": f"figures.{FIGURES[key]}", "reason": f"{type(err).__name__}: {err}"})

    history_file = paths.model_dir / "history.json"

    def loss(path):
        from walkvae.models.plots import plot_loss_curves

        if not history_file.is_file():
            raise FileNotFoundError(f"{history_file}: no training history")
        plot_loss_curves(json.loads(history_file.read_text()), path)

    def grid(path):
        settings = np.zeros((len(values), len(values), k))
        settings[..., 0] = np.asarray(values)[None, :]
        settings[..., 1] = np.asarray(values)[:, None]
        pos = positions_of(settings.reshape(-1, k))[:, 0]
        plots.pose_grid(pos.reshape(len(values), len(values), *pos.shape[1:]), values, body.parents, names, path)

    def strips(path):
        settings = np.zeros((k, len(values), k))
        for s in range(k):
            settings[s, :, s] = values
        pos = positions_of(settings.reshape(-1, k))
        plots.slider_strips(pos.reshape(k, len(values), *pos.shape[1:]), values, frames, body.parents, names, path)

    def scatter(path):
        rho = (result.metrics.get("sliders") or {}).get("spearman") or {}
        plots.slider_proxy_scatter(result.slider_values, result.factors, path, rho)

    def corr(path):
        c = result.mu.shape[1]
        plots.heatmap(
            correlation_matrix(result.mu),
            path,
            [f"z{i}" for i in range(c)],
            [f"z{i}" for i in range(c)],
            "Correlation of the latent means μ (test windows)",
        )

    def spearman(path):
        rho = (result.metrics.get("sliders") or {}).get("spearman") or {}
        base = ((result.metrics.get("baseline") or {}).get("pca_full_5") or {}).get("spearman") or {}
        proxies = list(result.factors)
        rows = [r for r in rho if not r.startswith("abs_")] + [r for r in rho if r.startswith("abs_")]
        rows += list(base)
        matrix = [[(rho.get(r) or base.get(r) or {}).get(p, np.nan) for p in proxies] for r in rows]
        matrix = np.array([[np.nan if v is None else v for v in row] for row in matrix], dtype=float)
        labels = [
            r.replace("abs_slider_", "|slider| ").replace("slider_", "slider ").replace("component_", "PCA-5 #")
            for r in rows
        ]
        plots.heatmap(matrix, path, labels, proxies, "Spearman ρ with the gait proxies (test windows)", annotate=True)

    def gif(path):
        ext = float(plot_cfg.get("gif_extreme", 2.0))
        settings = np.zeros((2 * k, k))
        labels = []
        for s in range(k):
            settings[s, s], settings[k + s, s] = -ext, ext
        labels = [f"slider {s + 1} = {-ext:+.0f}" for s in range(k)] + [
            f"slider {s + 1} = {ext:+.0f}" for s in range(k)
        ]
        pos = positions_of(settings)
        plots.clip_gif(
            list(pos),
            labels,
            body.parents,
            names,
            path,
            fps=body.fps,
            gif_fps=float(plot_cfg.get("gif_fps", 20)),
            columns=k,
        )

    for key, fn in (
        ("loss", loss),
        ("grid", grid),
        ("strips", strips),
        ("scatter", scatter),
        ("corr", corr),
        ("spearman", spearman),
        ("gif", gif),
    ):
        attempt(key, fn)
    log(f"evaluate: {len(written)} of {len(FIGURES)} figures in {out_dir}")
    return written, errors
