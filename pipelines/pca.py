"""DVC stage pca: encode training windows, PCA of the latent means → sliders (models/vae/sliders.npz)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from walkvae import tracking
from walkvae.analysis import encoding, pca
from walkvae.analysis.windows import load_windows, split_rows
from walkvae.config import load_params, run_stage, section


def main() -> int:
    params = load_params()
    cfg = section(params, "analysis")
    pcfg = section(params, "analysis.pca")
    model_dir = Path(cfg["model_dir"])

    from walkvae.models import load_trained

    encoding.check_stats(model_dir, cfg["stats"])
    windows = load_windows(cfg["windows"], keys=("X", "split"))
    rows = split_rows(windows, pcfg["split"], cfg["windows"])
    model = load_trained(model_dir)
    sliders, used = pca.fit_model_sliders(
        model,
        windows["X"][rows],
        int(pcfg["n_components"]),
        pcfg.get("max_windows"),
        int(cfg["seed"]),
        int(cfg["batch_size"]),
    )
    out = Path(pcfg["out"])
    pca.save_sliders(sliders, out, windows_used=np.asarray(rows[used], dtype=np.int64))
    ratio = ", ".join(f"{r:.3f}" for r in sliders.explained_variance_ratio)
    print(
        f"pca: {len(used)} {pcfg['split']} windows, {sliders.latent_dim} → {sliders.n_sliders}; "
        f"explained variance ratio {ratio} → {out}"
    )

    run_id = encoding.find_run_id(model_dir)
    if run_id:
        metrics = {
            f"pca/explained_variance_ratio/{i + 1}": float(r) for i, r in enumerate(sliders.explained_variance_ratio)
        }
        metrics.update({f"pca/scale/{i + 1}": float(s) for i, s in enumerate(sliders.scale)})
        tags = {f"analysis.pca.{k}": v for k, v in pcfg.items()}
        tracking.log_to_run(
            run_id,
            encoding.find_tracking_uri(model_dir) or cfg.get("tracking_uri"),
            metrics,
            tags,
            [out],
            artifact_path=cfg.get("artifact_path"),
        )
        print(f"pca: logged to MLflow run {run_id}")
    return 0


if __name__ == "__main__":
    run_stage("pca", main)
