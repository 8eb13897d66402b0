"""DVC stage pca: encode training windows, PCA of the latent means → sliders (models/vae/sliders.npz)."""

from __future__ import annotations

from pathlib import Path

from walkvae.analysis.stage import fit_sliders_stage
from walkvae.config import load_params, section
from walkvae.errors import ANALYSIS_INPUT_ERRORS, run_stage


def main() -> int:
    params = load_params()
    fit_sliders_stage(params, Path(section(params, "analysis.model_dir")), Path(section(params, "analysis.pca.out")))
    return 0


if __name__ == "__main__":
    run_stage(main, also=ANALYSIS_INPUT_ERRORS)
