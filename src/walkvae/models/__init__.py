"""The conv β-VAE (plain nn.Module), its LightningModule and β schedule, and the trained-model loader.

A trained model directory (``models/vae/``, written by the train stage) holds:

- ``vae.pt``      state_dict of the whole :class:`ConvVAE` (what :func:`load_trained` reads)
- ``decoder.pt``  state_dict of the decoder part only (``fc_dec.*``, ``decoder.*``), for decode-only use
- ``model.ckpt``  the Lightning checkpoint (optimizer state, β, epoch) for fine-tuning
- ``stats.npz``   the normaliser stats it was trained with (``mean [66]``, ``std [66]``; Normalizer.load)
- ``config.json`` ``{"model": ConvVAE kwargs, "train": …, "trainer": …, "metrics": final val losses, "fps"}``
- ``history.json`` the per-epoch ``train/*`` and ``val/*`` means, and ``loss_curves.png``
- ``mlflow_run.json`` ``{"run_id", "tracking_uri", "experiment", "run_key", …}``

Every file but ``mlflow_run.json`` is a byte-reproducible function of the data and the config (the train
stage's DVC outs); the run id, timings and the resume key live in ``mlflow_run.json`` and MLflow only.
Directories written before that (``config.json`` with ``timing`` / ``mlflow`` keys) load the same way.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

from walkvae.models.conv_vae import ConvVAE, kl_divergence

__all__ = ["ConvVAE", "kl_divergence", "load_trained", "MODEL_FILES"]

MODEL_FILES = {
    "weights": "vae.pt",
    "decoder": "decoder.pt",
    "checkpoint": "model.ckpt",
    "stats": "stats.npz",
    "config": "config.json",
    "run": "mlflow_run.json",
    "figure": "loss_curves.png",
}


def model_kwargs(model_cfg: dict) -> dict:
    """ConvVAE keyword arguments from a ``model`` config section (drops ``_target_`` and friends)."""
    return {k: v for k, v in model_cfg.items() if not str(k).startswith("_")}


def load_trained(model_dir: str | Path, map_location: str | torch.device = "cpu") -> ConvVAE:
    """The trained :class:`ConvVAE` of a model directory, in eval mode (``encode``/``decode``, normalised space).

    The normaliser stats it was trained with are ``<dir>/stats.npz`` (``MODEL_FILES["stats"]``, for
    ``Normalizer.load``); the model's arguments, training config and final metrics are ``config.json``.
    """
    model_dir = Path(model_dir)
    needed = (MODEL_FILES[k] for k in ("weights", "stats", "config"))
    missing = [n for n in needed if not (model_dir / n).is_file()]
    if missing:
        raise FileNotFoundError(f"{model_dir}: not a trained model directory, missing {', '.join(missing)} "
                                "(run `dvc repro train`)")
    config_path = model_dir / MODEL_FILES["config"]
    try:
        config = json.loads(config_path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{config_path}:{err.lineno}: not valid JSON ({err.msg})") from None
    if "model" not in config:
        raise ValueError(f"{config_path}: no 'model' key (the ConvVAE arguments)")
    vae = ConvVAE(**model_kwargs(config["model"]))
    state = torch.load(model_dir / MODEL_FILES["weights"], map_location=map_location, weights_only=True)
    vae.load_state_dict(state)
    vae.eval()
    return vae
