"""DVC stage evaluate: the claims, metrics and figures of the VAE, its sliders and the baselines →
reports/metrics.json, reports/claims.md, reports/plots/."""

from __future__ import annotations

from walkvae.analysis.stage import evaluate_stage, evaluation_paths
from walkvae.config import load_params
from walkvae.errors import ANALYSIS_INPUT_ERRORS, run_stage


def main() -> int:
    params = load_params()
    evaluate_stage(params, evaluation_paths(params))
    return 0


if __name__ == "__main__":
    run_stage(main, also=ANALYSIS_INPUT_ERRORS)
