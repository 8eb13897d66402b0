"""DVC stage train: the conv β-VAE on data/normalize/windows.npz → models/vae/ + reports/train_metrics.json.

Reads params.yaml (sections model, trainer, train, paths, data) and calls :func:`walkvae.train.train`, which
also logs the run to MLflow (sqlite:///<project>/mlflow.db unless MLFLOW_TRACKING_URI is set).
"""

from __future__ import annotations

from walkvae.config import load_params, section
from walkvae.errors import run_stage


def main() -> int:
    params = load_params()
    cfg = {key: section(params, key) for key in ("model", "trainer", "train", "paths", "data")}  # data: lineage tags
    from walkvae.train import train

    final = train(cfg)  # a bad config, data file or tracking store, a failed training: one line (run_stage)
    print(f"train: {final['epochs']} epochs, val/recon {final['val/recon']:.4f}, val/kl {final['val/kl']:.2f}, "
          f"val/total {final['val/total']:.4f} → {cfg['train']['out_dir']}")
    return 0


if __name__ == "__main__":
    run_stage(main)
