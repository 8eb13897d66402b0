"""DVC stage train: the conv β-VAE on data/normalize/windows.npz → models/vae/ + reports/train_metrics.json.

Reads params.yaml (sections model, trainer, train, paths, data) and calls :func:`walkvae.train.train`, which
also logs the run to MLflow (sqlite:///<project>/mlflow.db unless MLFLOW_TRACKING_URI is set).
"""

from __future__ import annotations

from collections.abc import Mapping

from walkvae.config import section


def main(params: Mapping) -> int:
    cfg = {key: section(params, key) for key in ("model", "trainer", "train", "paths", "data")}
    from walkvae.train import train

    final = train(cfg)  # a bad config, data file or tracking store, a failed training: one line (run_stage)
    print(f"train: {final['epochs']} epochs, val/recon {final['val/recon']:.4f}, val/kl {final['val/kl']:.2f}, "
          f"val/total {final['val/total']:.4f} → {cfg['train']['out_dir']}")
    return 0

