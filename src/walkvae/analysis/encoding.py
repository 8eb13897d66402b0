"""Batched encode / decode of numpy clips through a trained model, and the model directory's bookkeeping.

The model is any ``nn.Module`` with ``encode(x [B, T, D]) -> (mu [B, c], logvar [B, c])`` and
``decode(z [B, c]) -> x [B, T, D]`` in normalised space (``walkvae.models``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from walkvae.models import MODEL_FILES


def _dtype(model: torch.nn.Module) -> torch.dtype:
    try:
        return next(model.parameters()).dtype
    except StopIteration:
        return torch.float32


def encode(model: torch.nn.Module, x: np.ndarray, batch_size: int = 512) -> tuple[np.ndarray, np.ndarray]:
    """Posterior means and log-variances ``[N, c]`` (float64) of normalised clips ``x [N, T, D]``."""
    x = np.asarray(x)
    if x.ndim != 3:
        raise ValueError(f"clips must be [N, T, D], got shape {x.shape}")
    model.eval()
    mus, logvars = [], []
    with torch.inference_mode():
        for i in range(0, len(x), batch_size):
            mu, logvar = model.encode(torch.as_tensor(x[i : i + batch_size], dtype=_dtype(model)))
            mus.append(mu.double().numpy())
            logvars.append(logvar.double().numpy())
    if not mus:
        raise ValueError("no clips to encode")
    return np.concatenate(mus), np.concatenate(logvars)


def decode(model: torch.nn.Module, z: np.ndarray, batch_size: int = 512) -> np.ndarray:
    """Normalised clips ``[N, T, D]`` (float64) decoded from latents ``z [N, c]``."""
    z = np.atleast_2d(np.asarray(z))
    model.eval()
    out = []
    with torch.inference_mode():
        for i in range(0, len(z), batch_size):
            out.append(model.decode(torch.as_tensor(z[i : i + batch_size], dtype=_dtype(model))).double().numpy())
    return np.concatenate(out)


def run_record(model_dir: str | Path) -> dict:
    """The model directory's MLflow record (``mlflow_run.json``: run id, tracking URI …); ``{}`` when it has
    none (a model trained without tracking), an error naming the file and line when it is not JSON."""
    path = Path(model_dir) / MODEL_FILES["run"]
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}:{err.lineno}: not valid JSON ({err.msg})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def find_run_id(model_dir: str | Path) -> str | None:
    """The MLflow run id recorded in a model directory, if any."""
    return str(run_record(model_dir).get("run_id") or "") or None


def find_tracking_uri(model_dir: str | Path) -> str | None:
    """The MLflow tracking URI recorded beside the run id, if any."""
    return str(run_record(model_dir).get("tracking_uri") or "") or None


def check_stats(model_dir: str | Path, stats_path: str | Path, rtol: float = 1e-5) -> None:
    """Fail when the model directory's own copy of the normaliser stats differs from ``stats_path``.

    A mismatch means the model was trained on another data version than the windows being evaluated.
    A directory without its own copy passes (nothing to compare).
    """
    model_dir, stats_path = Path(model_dir), Path(stats_path)
    own = model_dir / MODEL_FILES["stats"]
    if not own.is_file() or own.resolve() == stats_path.resolve():
        return
    if not stats_path.is_file():
        raise FileNotFoundError(f"{stats_path}: normaliser stats not found (run the normalize stage)")
    with np.load(own) as a, np.load(stats_path) as b:
        for key in ("mean", "std"):
            if key not in a or key not in b:
                raise KeyError(f"{own if key not in a else stats_path}: no {key!r} array")
            if a[key].shape != b[key].shape or not np.allclose(a[key], b[key], rtol=rtol, atol=1e-8):
                worst = float(np.max(np.abs(a[key] - b[key]))) if a[key].shape == b[key].shape else float("nan")
                raise ValueError(
                    f"{model_dir}: the model was trained with other normaliser stats than {stats_path} "
                    f"({own.name} {key} differs, max |Δ| = {worst:.3g}): it comes from another data version; "
                    "retrain it (dvc repro train) or evaluate it against its own data"
                )
