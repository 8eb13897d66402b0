"""DVC stage evaluate: metrics of the VAE, its sliders and the baselines → reports/metrics.json + reports/plots/."""

from __future__ import annotations

from pathlib import Path

from walkvae.analysis.evaluate import EvalConfig
from walkvae.analysis.ground_truth import source_true_factors
from walkvae.analysis.report import Paths, body_from_params, run_evaluation
from walkvae.config import load_params, run_stage, section


def main() -> int:
    params = load_params()
    cfg = section(params, "analysis")
    ecfg = section(params, "analysis.evaluate")
    paths = Paths(
        model_dir=Path(cfg["model_dir"]),
        windows=Path(cfg["windows"]),
        stats=Path(cfg["stats"]),
        sliders=Path(section(params, "analysis.pca.out")),
        metrics=Path(ecfg["metrics"]),
        plots=Path(ecfg["plots"]),
        ae_model_dir=Path(ecfg["ae_model_dir"]) if ecfg.get("ae_model_dir") else None,
        claims_table=Path(ecfg["claims_table"]),
    )
    run_evaluation(
        paths,
        body_from_params(params),
        EvalConfig.from_config(ecfg, batch_size=cfg["batch_size"], seed=cfg["seed"]),
        ecfg.get("plots_cfg") or {},
        fail_on_nan=bool(ecfg.get("fail_on_nan", False)),
        tracking_uri=cfg.get("tracking_uri"),
        true_factors=source_true_factors(section(params, "data.sources")),
    )
    return 0


if __name__ == "__main__":
    run_stage("evaluate", main)
