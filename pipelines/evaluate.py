"""DVC stage evaluate: the claims, metrics and figures of the VAE and its sliders (:mod:`walkvae.stages.evaluate`)."""

from __future__ import annotations

from walkvae.config import load_params
from walkvae.errors import ANALYSIS_INPUT_ERRORS, run_stage
from walkvae.stages import evaluate


def main() -> int:
    return evaluate.main(load_params())


if __name__ == "__main__":
    run_stage(main, also=ANALYSIS_INPUT_ERRORS)
