"""MLflow plumbing: the tracking URI, a liveness check, experiments, runs, params, and logging analysis
results to a model's run.

Default backend: ``sqlite:///<project root>/mlflow.db`` (MLflow 3's file store refuses to start), with
artifacts in ``<project root>/mlruns``; ``MLFLOW_TRACKING_URI`` (or ``train.mlflow.tracking_uri``) points
runs at a shared server instead. URIs are absolute so Hydra multirun jobs all write to the same store.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import re
import urllib.error
import urllib.request
import warnings
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

from filelock import FileLock

from walkvae.config import PROJECT_ROOT
from walkvae.errors import WalkvaeError

PARAM_VALUE_MAX = 6000  # MLflow 3's limit on one param value
_BAD_KEY_CHARS = re.compile(r"[^A-Za-z0-9_\-. /]")


class TrackingError(WalkvaeError, RuntimeError):
    """The MLflow tracking backend does not answer."""


def tracking_uri(configured: str | None = None) -> str:
    """``train.mlflow.tracking_uri``, else ``$MLFLOW_TRACKING_URI``, else the project's sqlite db (absolute)."""
    uri = configured or os.environ.get("MLFLOW_TRACKING_URI") or f"sqlite:///{PROJECT_ROOT / 'mlflow.db'}"
    if uri.startswith("sqlite:///") and not uri.startswith("sqlite:////"):
        path = Path(uri[len("sqlite:///") :])
        if not path.is_absolute():  # relative sqlite paths would follow the working directory
            uri = f"sqlite:///{(PROJECT_ROOT / path).resolve()}"
    elif "://" not in uri:  # a bare path: a sqlite file
        uri = f"sqlite:///{(PROJECT_ROOT / uri).resolve()}"
    return uri


def default_artifact_root(uri: str, configured: str | None = None) -> str | None:
    """Artifact location for new experiments: configured, else ``<sqlite db folder>/mlruns``, else the server's."""
    if configured:
        return configured if "://" in configured else (PROJECT_ROOT / configured).resolve().as_uri()
    if uri.startswith("sqlite:///"):
        return (Path(uri[len("sqlite:///") :]).parent / "mlruns").as_uri()
    return None


@contextlib.contextmanager
def quiet_database_setup() -> Iterator[None]:
    """MLflow's INFO lines about creating and migrating a fresh sqlite database held back (its warnings and
    errors still show): a first run should not open with database bookkeeping."""
    logger = logging.getLogger("mlflow.store.db.utils")
    level = logger.level
    logger.setLevel(max(level, logging.WARNING))
    try:
        yield
    finally:
        logger.setLevel(level)


@contextlib.contextmanager
def no_download_progress_bar() -> Iterator[None]:
    """MLflow's artifact progress bar (``Downloading artifacts: 100%|...``, one line per file on stderr)
    off while the block runs: a model directory of a few files downloads in a moment, and the log that
    follows should show what the app serves, not a bar."""
    key = "MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR"
    before = os.environ.get(key)
    os.environ[key] = "false"
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = before


def check_tracking(uri: str, timeout_s: float = 5.0) -> None:
    """Raise :class:`TrackingError` (with what to do) unless the backend at ``uri`` answers a query."""
    hint = "start the server or unset MLFLOW_TRACKING_URI / train.mlflow.tracking_uri to use the local sqlite db"
    if uri.startswith(("http://", "https://")):
        try:
            urllib.request.urlopen(uri.rstrip("/") + "/health", timeout=timeout_s).close()
        except (urllib.error.URLError, OSError, ValueError) as err:
            raise TrackingError(f"MLflow tracking server {uri} does not answer ({err}); {hint}") from None
    lock = contextlib.nullcontext()
    if uri.startswith("sqlite:///"):
        db = Path(uri[len("sqlite:///") :])
        try:
            db.parent.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise TrackingError(f"MLflow sqlite backend {uri}: cannot create {db.parent} ({err})") from None
        # parallel sweep jobs must not create / migrate a fresh database at the same time
        lock = FileLock(str(db) + ".lock", timeout=120)
    try:
        from mlflow.tracking import MlflowClient

        with lock, quiet_database_setup():
            MlflowClient(tracking_uri=uri).search_experiments(max_results=1)
    except Exception as err:  # noqa: BLE001 - any failure means "does not answer"
        msg = f"MLflow tracking backend {uri} does not answer: {type(err).__name__}: {err}; {hint}"
        raise TrackingError(msg) from None


def source_tags(root: str | os.PathLike = PROJECT_ROOT) -> dict[str, str]:
    """MLflow tags naming the code a run comes from, so that a number quoted from the run can be traced to
    committed code: ``mlflow.source.git.commit`` and ``git.dirty`` ("true" when a tracked file other than
    dvc.lock, which ``dvc repro`` rewrites as it goes, differs from that commit). ``{}`` outside git."""
    import subprocess

    def git(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=30)

    try:
        head = git("rev-parse", "--verify", "HEAD")
        status = git("status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)dvc.lock")
    except (OSError, subprocess.SubprocessError):
        return {}
    if head.returncode or status.returncode:
        return {}
    return {"mlflow.source.git.commit": head.stdout.strip(), "git.dirty": str(bool(status.stdout.strip())).lower()}


def file_md5(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """The md5 of a file's bytes: what DVC records for a file out in dvc.lock."""
    import hashlib

    digest = hashlib.md5()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def dvc_hash(path: str | os.PathLike, root: str | os.PathLike = PROJECT_ROOT) -> tuple[str, str]:
    """``(md5, where)`` of a DVC-tracked file: its entry in ``<root>/dvc.lock`` (``where`` "dvc.lock") when
    that matches the file, else the file's own md5 (``where`` "file": no lock entry, or one the file no
    longer matches, e.g. an edit not yet reproduced)."""
    import yaml

    root, path = Path(root), Path(path)
    actual = file_md5(path)
    lock = root / "dvc.lock"
    try:
        rel = path.resolve().relative_to(root.resolve()).as_posix()
        stages = (yaml.safe_load(lock.read_text()) or {}).get("stages") or {} if lock.is_file() else {}
    except (ValueError, OSError, yaml.YAMLError):
        return actual, "file"
    for stage in stages.values():
        for out in stage.get("outs") or []:
            if out.get("path") == rel and out.get("md5") == actual:
                return actual, "dvc.lock"
    return actual, "file"


def windows_lineage(windows: str | os.PathLike, root: str | os.PathLike = PROJECT_ROOT) -> dict[str, str]:
    """MLflow tags naming a windows file: ``data.windows`` (its path, relative to ``root`` when inside it)
    and, when it exists, ``data.windows.md5`` with where that hash came from (:func:`dvc_hash`)."""
    windows, root = Path(windows), Path(root)
    tags = {"data.windows": str(windows.relative_to(root) if windows.is_relative_to(root) else windows)}
    if windows.is_file():
        tags["data.windows.md5"], tags["data.windows.hash_from"] = dvc_hash(windows, root)
    return tags


def data_lineage(cfg: Mapping[str, Any], windows: str | os.PathLike,
                 root: str | os.PathLike = PROJECT_ROOT) -> dict[str, str]:
    """MLflow tags naming the data a run was trained on: the data config (``data.name``, its sources and
    their folders) and the windows file with its DVC hash (:func:`windows_lineage`)."""
    data = cfg["data"]  # every conf/data/*.yaml names its set and its sources
    sources = data["sources"] or {}
    tags = {"data.name": str(data["name"]), "data.sources": ",".join(map(str, sources))}
    for name, src in sources.items():
        if isinstance(src, Mapping) and src.get("root") is not None:
            tags[f"data.source.{name}.root"] = str(src["root"])
    return {**tags, **windows_lineage(windows, root)}


def log_dataset(client, run_id: str, windows: str | os.PathLike, digest: str, context: str = "train") -> None:
    """Record the windows file as the run's input dataset (MLflow's *Datasets* column, ``mlflow.log_input``)
    with its DVC hash as the digest."""
    from mlflow.data.dataset_source_registry import resolve_dataset_source
    from mlflow.data.meta_dataset import MetaDataset
    from mlflow.entities import DatasetInput, InputTag

    with warnings.catch_warnings():  # MLflow registers its local file source twice and says so
        warnings.filterwarnings("ignore", message="The specified dataset source can be interpreted")
        source = resolve_dataset_source(Path(windows).resolve().as_uri())
    dataset = MetaDataset(source, name=Path(windows).stem, digest=digest)
    entity = DatasetInput(dataset._to_mlflow_entity(), tags=[InputTag("mlflow.data.context", context)])
    client.log_inputs(run_id, datasets=[entity])


def get_or_create_experiment(client, name: str, artifact_location: str | None) -> str:
    """The id of experiment ``name``, created if needed (safe against a parallel job creating it first)."""
    exp = client.get_experiment_by_name(name)
    if exp is not None:
        return exp.experiment_id
    try:
        return client.create_experiment(name, artifact_location=artifact_location)
    except Exception:  # noqa: BLE001 - another job won the race
        exp = client.get_experiment_by_name(name)
        if exp is None:
            raise
        return exp.experiment_id


def flatten_params(cfg: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, str]]:
    """``("a.b.c", "value")`` for every leaf of a nested mapping; lists become their repr, keys are sanitised."""
    for key, value in cfg.items():
        name = f"{prefix}{_BAD_KEY_CHARS.sub('_', str(key))}"
        if isinstance(value, Mapping) and value:
            yield from flatten_params(value, name + ".")
        else:
            yield name, str(value)[:PARAM_VALUE_MAX]


def log_params(client, run_id: str, cfg: Mapping[str, Any], batch: int = 100) -> int:
    """Log the whole (resolved) config as params, in batches of ``batch``; returns how many."""
    from mlflow.entities import Param

    params = [Param(k, v) for k, v in flatten_params(cfg)]
    for i in range(0, len(params), batch):
        client.log_batch(run_id, params=params[i : i + batch])
    return len(params)


def flatten_metrics(tree: Mapping, prefix: str = "", sep: str = ".") -> dict[str, object]:
    """Nested dict → ``{"a.b.c": leaf}``; list leaves of numbers become ``a.b.0``, ``a.b.1`` ..."""
    out: dict[str, object] = {}
    for key, value in tree.items():
        name = f"{prefix}{sep}{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            out.update(flatten_metrics(value, name, sep))
        elif isinstance(value, list | tuple) and all(isinstance(v, int | float) or v is None for v in value):
            for i, v in enumerate(value):
                out[f"{name}{sep}{i:02d}"] = v
        else:
            out[name] = value
    return out


def numeric_metrics(tree: Mapping, prefix: str = "", bools: bool = False) -> dict[str, float]:
    """The finite numbers of a nested metrics dict, keyed ``prefix/a/b/c`` (MLflow metric names); with
    ``bools`` a ``True`` / ``False`` (a claim's pass) is logged as 1 / 0."""
    out = {}
    for key, value in flatten_metrics(tree, sep="/").items():
        if isinstance(value, bool):
            if bools:
                out[f"{prefix}{key}"] = float(value)
            continue
        if not isinstance(value, int | float):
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


def start_child_run(parent_run_id: str, tracking_uri: str | None = None, run_name: str | None = None,
                    tags: Mapping[str, object] | None = None) -> str:
    """A new run in the experiment of ``parent_run_id``, nested under it (tag ``mlflow.parentRunId``): the
    run of one evaluation of a trained model, so that evaluating it again, or on other data, adds a run
    instead of overwriting the numbers of the last one. Returns its id."""
    import mlflow
    from mlflow.exceptions import MlflowException

    client = mlflow.MlflowClient(tracking_uri=tracking_uri)
    try:
        parent = client.get_run(parent_run_id)
    except MlflowException as err:
        raise LookupError(
            f"MLflow run {parent_run_id!r} recorded in the model directory is not in the tracking store "
            f"{tracking_uri or mlflow.get_tracking_uri()}: {getattr(err, 'message', err)}"
        ) from None
    all_tags = {str(k): str(v) for k, v in (tags or {}).items()}
    all_tags["mlflow.parentRunId"] = parent_run_id
    run = client.create_run(parent.info.experiment_id, run_name=run_name, tags=all_tags)
    return run.info.run_id


def register_model(client, name: str, source: str, run_id: str, alias: str | None = None,
                   model_id: str | None = None) -> str:
    """Register ``source`` (a logged model's URI) as a new version of the Model Registry's model ``name``
    (created if needed) and point ``alias`` at it; returns the version."""
    from mlflow.exceptions import MlflowException

    try:
        client.get_registered_model(name)
    except MlflowException:
        with contextlib.suppress(MlflowException):  # a parallel job may create it first
            client.create_registered_model(name)
    version = client.create_model_version(name, source, run_id=run_id, model_id=model_id).version
    if alias:
        client.set_registered_model_alias(name, alias, str(version))
    return str(version)


_MODELS_URI = re.compile(r"^models:/(?P<name>[^/@]+)(?:@(?P<alias>[^/]+)|/(?P<version>\d+))/?$")
_RUNS_URI = re.compile(r"^runs:/(?P<run_id>[0-9a-zA-Z]+)(?:/.*)?$")


def is_model_uri(text: str) -> bool:
    """Whether ``text`` is an MLflow model URI (``models:/…`` or ``runs:/…``) rather than a folder."""
    return str(text).startswith(("models:/", "runs:/"))


def run_of_model_uri(uri: str, tracking_uri: str | None = None) -> str:
    """The id of the training run behind ``models:/<name>@<alias>``, ``models:/<name>/<version>`` or
    ``runs:/<run id>/<path>``: the run whose artifacts hold the model directory."""
    import mlflow
    from mlflow.exceptions import MlflowException

    if match := _RUNS_URI.match(uri):
        return match["run_id"]
    match = _MODELS_URI.match(uri)
    if not match:
        raise LookupError(f"{uri!r} is not a model URI: use models:/<name>@<alias>, models:/<name>/<version> "
                          "or runs:/<run id>/model")
    client = mlflow.MlflowClient(tracking_uri=tracking_uri)
    try:
        if match["alias"]:
            version = client.get_model_version_by_alias(match["name"], match["alias"])
        else:
            version = client.get_model_version(match["name"], match["version"])
    except MlflowException as err:
        where = tracking_uri or mlflow.get_tracking_uri()
        raise LookupError(f"{uri}: not in the Model Registry of {where} ({getattr(err, 'message', err)})") from None
    if not version.run_id:
        raise LookupError(f"{uri}: version {version.version} of {match['name']} names no training run")
    return version.run_id
