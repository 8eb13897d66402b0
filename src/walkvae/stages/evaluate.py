"""DVC stage evaluate: the claims, metrics and figures of the VAE, its sliders and the baselines →
reports/metrics.json, reports/claims.md, reports/plots/.

:func:`evaluate_stage` works on the paths of one model directory (:func:`evaluation_paths`): the DVC
stage (:func:`main`) and :mod:`walkvae.runs` (every job of a sweep or a seeds experiment) run the same
code."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

from walkvae.analysis.evaluate import EvalConfig
from walkvae.analysis.report import Paths, body_from_params, run_evaluation
from walkvae.config import section
from walkvae.models import directory


def evaluation_paths(params: Mapping, model_dir: Path | None = None, reports: Path | None = None) -> Paths:
    """The evaluate stage's paths; ``model_dir`` / ``reports`` put the model and every output elsewhere."""
    cfg, ecfg = section(params, "analysis"), section(params, "analysis.evaluate")
    model_dir = Path(cfg["model_dir"]) if model_dir is None else Path(model_dir)
    own_sliders = model_dir / directory.MODEL_FILES["sliders"]
    sliders = Path(section(params, "analysis.pca.out")) if reports is None else own_sliders

    def out(key: str, name: str) -> Path:
        return Path(ecfg[key]) if reports is None else Path(reports) / name

    return Paths(
        model_dir=model_dir,
        windows=Path(cfg["windows"]),
        stats=Path(cfg["stats"]),
        sliders=sliders,
        metrics=out("metrics", "metrics.json"),
        plots=out("plots", "plots"),
        ae_model_dir=Path(ecfg["ae_model_dir"]) if ecfg["ae_model_dir"] else None,
        claims_table=out("claims_table", "claims.md"),
    )


def evaluate_stage(params: Mapping, paths: Paths, log: Callable[[str], None] = print) -> dict:
    """The evaluate stage on ``paths`` with the params' settings; the metrics."""
    cfg, ecfg = section(params, "analysis"), section(params, "analysis.evaluate")
    return run_evaluation(
        paths,
        body_from_params(params),
        EvalConfig.from_config(ecfg, batch_size=cfg["batch_size"], seed=cfg["seed"]),
        ecfg["plots_cfg"],
        fail_on_nan=bool(ecfg["fail_on_nan"]),
        tracking_uri=cfg["tracking_uri"],
        log=log,
    )


def main(params: Mapping) -> int:
    evaluate_stage(params, evaluation_paths(params))
    return 0
