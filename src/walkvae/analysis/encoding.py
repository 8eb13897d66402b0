"""Batched encode / decode of numpy clips through a trained model, and the model directory's bookkeeping.

The model is any ``nn.Module`` with ``encode(x [B, T, D]) -> (mu [B, c], logvar [B, c])`` and
``decode(z [B, c]) -> x [B, T, D]`` in normalised space (``walkvae.models``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

#: Files in a model directory that may record the MLflow run it came from (first match wins).
RUN_ID_FILES = ("mlflow_run.json", "run.json", "meta.json", "train_meta.json", "run_id.txt", "mlflow_run_id")
#: Files in a model directory that may hold the normaliser stats it was trained with.
STATS_FILES = ("stats.npz", "normalize_stats.npz", "normalizer.npz")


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


def find_run_id(model_dir: str | Path) -> str | None:
    """The MLflow run id recorded in a model directory (``run_id`` / ``mlflow_run_id`` key or a text file)."""
    model_dir = Path(model_dir)
    for name in RUN_ID_FILES:
        path = model_dir / name
        if not path.is_file():
            continue
        text = path.read_text().strip()
        if path.suffix == ".json":
            try:
                data = json.loads(text)
            except json.JSONDecodeError as err:
                raise ValueError(f"{path}:{err.lineno}: not valid JSON ({err.msg})") from None
            for key in ("run_id", "mlflow_run_id"):
                if isinstance(data, dict) and data.get(key):
                    return str(data[key])
                if isinstance(data, dict) and isinstance(data.get("mlflow"), dict) and data["mlflow"].get(key):
                    return str(data["mlflow"][key])
        elif text:
            return text.split()[0]
    return None


def find_tracking_uri(model_dir: str | Path) -> str | None:
    """The MLflow tracking URI recorded beside the run id, if any."""
    model_dir = Path(model_dir)
    for name in RUN_ID_FILES:
        path = model_dir / name
        if path.is_file() and path.suffix == ".json":
            try:
                data = json.loads(path.read_text())
            except json.JSONDecodeError:
                continue
            if isinstance(data, dict):
                for node in (data, data.get("mlflow") if isinstance(data.get("mlflow"), dict) else {}):
                    if node.get("tracking_uri"):
                        return str(node["tracking_uri"])
    return None


def check_stats(model_dir: str | Path, stats_path: str | Path, rtol: float = 1e-5) -> None:
    """Fail when the model directory's own copy of the normaliser stats differs from ``stats_path``.

    A mismatch means the model was trained on another data version than the windows being evaluated.
    A directory without its own copy passes (nothing to compare).
    """
    model_dir, stats_path = Path(model_dir), Path(stats_path)
    own = next((model_dir / n for n in STATS_FILES if (model_dir / n).is_file()), None)
    if own is None or own.resolve() == stats_path.resolve():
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
