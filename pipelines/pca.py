"""DVC stage pca: the latent means of the training windows → sliders (:mod:`walkvae.stages.pca`)."""

from __future__ import annotations

from walkvae.config import load_params
from walkvae.errors import ANALYSIS_INPUT_ERRORS, run_stage
from walkvae.stages import pca


def main() -> int:
    return pca.main(load_params())


if __name__ == "__main__":
    run_stage(main, also=ANALYSIS_INPUT_ERRORS)
