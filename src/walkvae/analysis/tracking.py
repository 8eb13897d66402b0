"""Logging analysis results to the model's MLflow run (when the model directory records one)."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from pathlib import Path


def flatten(tree: Mapping, prefix: str = "", sep: str = ".") -> dict[str, object]:
    """Nested dict → ``{"a.b.c": leaf}``; list leaves of numbers become ``a.b.0``, ``a.b.1`` ..."""
    out: dict[str, object] = {}
    for key, value in tree.items():
        name = f"{prefix}{sep}{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            out.update(flatten(value, name, sep))
        elif isinstance(value, list | tuple) and all(isinstance(v, int | float) or v is None for v in value):
            for i, v in enumerate(value):
                out[f"{name}{sep}{i:02d}"] = v
        else:
            out[name] = value
    return out


def numeric_metrics(tree: Mapping, prefix: str = "") -> dict[str, float]:
    """The finite numbers of a nested metrics dict, keyed ``prefix/a/b/c`` (MLflow metric names)."""
    out = {}
    for key, value in flatten(tree, sep="/").items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            continue
        if math.isfinite(value):
            out[f"{prefix}{key}"] = float(value)
    return out


def log_to_run(
    run_id: str,
    tracking_uri: str | None = None,
    metrics: Mapping[str, float] | None = None,
    tags: Mapping[str, object] | None = None,
    artifacts: Iterable[str | Path] = (),
    artifact_path: str | None = None,
) -> None:
    """Log metrics, tags and artifact files to an existing MLflow run.

    Settings go in as tags, not params: MLflow refuses to change a logged param, and the analysis may be
    rerun with other settings on the same model.
    """
    import mlflow
    from mlflow.exceptions import MlflowException

    client = mlflow.MlflowClient(tracking_uri=tracking_uri)
    try:
        client.get_run(run_id)
    except MlflowException as err:
        raise LookupError(
            f"MLflow run {run_id!r} recorded in the model directory is not in the tracking store "
            f"{tracking_uri or mlflow.get_tracking_uri()}: {err.message if hasattr(err, 'message') else err}"
        ) from None
    for key, value in (metrics or {}).items():
        client.log_metric(run_id, key, float(value))
    for key, value in (tags or {}).items():
        client.set_tag(run_id, key, str(value))
    for path in artifacts:
        path = Path(path)
        if path.is_dir():
            client.log_artifacts(run_id, str(path), artifact_path)
        elif path.is_file():
            client.log_artifact(run_id, str(path), artifact_path)
