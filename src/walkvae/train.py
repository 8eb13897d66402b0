"""Train the conv β-VAE: ``python -m walkvae.train [overrides]`` (Hydra, conf/) or the DVC stage
(:mod:`walkvae.stages.train` reads params.yaml); both call :func:`train`.

    python -m walkvae.train                                   # the paper's config → models/vae, MLflow run
    python -m walkvae.train experiment=ae                     # the plain autoencoder baseline
    python -m walkvae.train -m experiment=sweep model.latent_dim=3,10,20 model.filter_width=9,15,25

Every run is an MLflow run (whole resolved config as params, per-epoch ``train/*`` and ``val/*`` metrics
with step = epoch, the loss-curve figure, stats, checkpoint and the ``mlflow.pytorch`` model). Config
errors and an unreachable tracking backend stop the run before any training. Killed runs resume: the
same command finds ``<train.ckpt_root>/<config hash>/last.ckpt`` and continues (the MLflow run too).
In a multirun each job writes its model directory and metrics under its Hydra job folder.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import math
import shutil
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import hydra
import numpy as np
from omegaconf import DictConfig, OmegaConf

from walkvae.config import CONF_DIR, PROJECT_ROOT, ParamsError, check_finite
from walkvae.errors import WalkvaeError
from walkvae.files import atomic_write_json, staged_files
from walkvae.sections import strict_section

MLFLOW_KEYS = ("tracking_uri", "artifact_root", "experiment", "run_name", "log_model", "register", "tags")


class ConfigError(WalkvaeError, ValueError):
    """A config value that cannot train; the message names the key."""


class TrainingError(WalkvaeError, RuntimeError):
    """Training failed after its MLflow run started: the run is marked FAILED and what this attempt wrote
    is removed; the message is one line."""


def project_path(path: str | Path) -> Path:
    """Relative config paths are relative to the project root (never the working directory)."""
    path = Path(path)
    return path if path.is_absolute() else PROJECT_ROOT / path


def _get(cfg: Mapping, dotted: str):
    node: Any = cfg
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            raise ConfigError(f"config key {dotted} is missing (regenerate params.yaml / check conf/)")
        node = node[part]
    return node


def _int(cfg: Mapping, key: str, low: int = 1, high: int | None = None) -> int:
    value = _get(cfg, key)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{key} must be an integer, got {value!r}")
    if value < low or (high is not None and value > high):
        rng = f"≥ {low}" if high is None else f"in [{low}, {high}]"
        raise ConfigError(f"{key} = {value} is invalid: must be {rng}")
    return value


def _number(cfg: Mapping, key: str, low: float | None = None, positive: bool = False) -> float:
    value = _get(cfg, key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{key} = {value!r} must be a finite number")
    if (low is not None and value < low) or (positive and value <= 0):
        raise ConfigError(f"{key} = {value!r} must be {'> 0' if positive else f'≥ {low:g}'}")
    return value


def _optimizer_numbers(cfg: Mapping) -> None:
    """The optimizer's keyword arguments that are numbers (or lists of them: Adam's betas) are finite;
    ``lr`` is positive."""
    for name, value in _get(cfg, "train.optimizer").items():
        key = f"train.optimizer.{name}"
        if name.startswith("_") or isinstance(value, bool):
            continue
        if isinstance(value, list | tuple):
            for i, item in enumerate(value):
                if isinstance(item, int | float) and not isinstance(item, bool) and not math.isfinite(item):
                    raise ConfigError(f"{key}[{i}] = {item!r} must be a finite number")
        elif isinstance(value, int | float):
            _number(cfg, key, positive=name == "lr")


def validate_config(cfg: Mapping) -> None:
    """Check everything training needs before anything heavy runs; raise :class:`ConfigError` naming the key."""
    n_frames = _int(cfg, "model.n_frames", 8)
    _int(cfg, "model.n_channels", 1)
    _int(cfg, "model.latent_dim", 1)
    w = _int(cfg, "model.filter_width", 1)
    if w > n_frames:
        raise ConfigError(f"model.filter_width = {w} is larger than the clip (model.n_frames = {n_frames} frames)")
    channels = _get(cfg, "model.channels")
    if not isinstance(channels, list | tuple) or len(channels) != 3 or any(
        isinstance(c, bool) or not isinstance(c, int) or c < 1 for c in channels
    ):
        raise ConfigError(f"model.channels must be 3 positive integers, got {channels!r}")
    dropout = _get(cfg, "model.dropout")
    if not isinstance(dropout, int | float) or not 0.0 <= dropout < 1.0:
        raise ConfigError(f"model.dropout = {dropout!r} must be in [0, 1)")
    _number(cfg, "model.output_smoothing", low=0)
    foot_skate_config(cfg)
    _int(cfg, "train.data.batch_size", 1)
    _int(cfg, "train.data.num_workers", 0)
    _int(cfg, "trainer.max_epochs", 1)
    if _get(cfg, "train.steps") is not None:
        _int(cfg, "train.steps", 1)
    _int(cfg, "train.warmup_steps", 0)
    from walkvae.models.lit_vae import LR_DECAYS

    if _get(cfg, "train.lr_decay") not in LR_DECAYS:
        raise ConfigError(f"train.lr_decay = {_get(cfg, 'train.lr_decay')!r} must be one of {', '.join(LR_DECAYS)}")
    _number(cfg, "train.data.turning_balance", low=0)
    _int(cfg, "train.data.turning_bins", 1)
    mtw = _get(cfg, "train.data.max_train_windows")
    if mtw is not None:
        _int(cfg, "train.data.max_train_windows", 1)
    for key in ("train.loss.alpha", "train.loss.gamma", "train.loss.tc", "train.loss.root_weight", "train.beta.max",
                "train.beta.steepness"):
        _number(cfg, key, low=0)
    _number(cfg, "train.beta.midpoint")
    _optimizer_numbers(cfg)
    if _get(cfg, "train.beta.unit") not in ("epoch", "step"):
        raise ConfigError(f"train.beta.unit = {_get(cfg, 'train.beta.unit')!r} must be 'epoch' or 'step'")
    ml = strict_section(_get(cfg, "train.mlflow"), MLFLOW_KEYS, "train.mlflow")
    for key in ("train.resume", "train.mlflow.log_model"):
        if not isinstance(_get(cfg, key), bool):
            raise ConfigError(f"{key} = {_get(cfg, key)!r} must be true or false")
    register = ml["register"]
    if register is not None and not (isinstance(register, Mapping) and isinstance(register.get("name"), str)
                                     and register["name"] and isinstance(register.get("alias"), str | None)):
        raise ConfigError(f"train.mlflow.register = {register!r} must be null or {{name: <model name>, alias: "
                          "<alias or null>}")
    for key in ("train.data.windows", "train.data.stats"):
        path = project_path(_get(cfg, key))
        if not path.is_file():
            raise ConfigError(f"{key}: data file {path} not found (run `dvc repro normalize` or set {key})")
    _get(cfg, "train.optimizer._target_")


def foot_skate_config(cfg: Mapping) -> dict:
    """``train.loss.foot_skate`` as :func:`walkvae.models.foot_skate.foot_skate_setting` reads it (joint
    indices of the common skeleton), or a :class:`ConfigError` naming the bad key."""
    from walkvae.common_skeleton import common_skeleton
    from walkvae.models.foot_skate import foot_skate_setting

    try:
        return foot_skate_setting(_get(cfg, "train.loss.foot_skate"), common_skeleton().names)
    except ValueError as err:
        raise ConfigError(str(err)) from err


def stats_arrays(stats: bytes) -> tuple[np.ndarray, np.ndarray]:
    """The per-channel (mean, std) of a normaliser stats file's bytes (``walkvae.features.normalize``)."""
    with np.load(io.BytesIO(stats), allow_pickle=False) as data:
        return np.asarray(data["mean"]), np.asarray(data["std"])


def epochs_for_steps(steps: int, n_train: int, batch_size: int) -> int:
    """Whole epochs that make at least ``steps`` optimiser steps (``train.steps``: a training length that
    does not grow with the data set; every epoch ends with its validation)."""
    return max(1, math.ceil(steps / math.ceil(n_train / batch_size)))


def training_epochs(cfg: Mapping, n_train: int) -> int:
    """The run's length in epochs: ``trainer.max_epochs``, or the whole epochs ``train.steps`` round up to."""
    steps = cfg["train"]["steps"]
    if steps is None:
        return int(cfg["trainer"]["max_epochs"])
    return epochs_for_steps(int(steps), n_train, cfg["train"]["data"]["batch_size"])


def check_warmup(warmup_steps: int, epochs: int, n_train: int, batch_size: int) -> None:
    """A warm-up must end before the run does, or the learning rate never reaches ``train.optimizer.lr``."""
    total = epochs * math.ceil(n_train / batch_size)
    if warmup_steps >= total:
        raise ConfigError(f"train.warmup_steps = {warmup_steps} is not shorter than the run ({total} optimiser "
                          f"steps: {epochs} epochs of {n_train} windows in batches of {batch_size}): the learning "
                          "rate would never reach train.optimizer.lr; lower it or train longer")


def run_key(cfg: Mapping) -> str:
    """Hash of what determines the training result (model, trainer, train minus bookkeeping, data file
    identity): the resume folder name, so the same command resumes and a changed one starts afresh."""
    skip = ("out_dir", "metrics_file", "ckpt_root", "resume", "mlflow")
    train = {k: v for k, v in cfg["train"].items() if k not in skip}
    data = []
    for key in ("windows", "stats"):
        st = project_path(cfg["train"]["data"][key]).stat()
        data.append([st.st_size, st.st_mtime_ns])
    blob = json.dumps({"model": cfg["model"], "trainer": cfg["trainer"], "train": train, "data": data},
                      sort_keys=True, default=str)
    return hashlib.sha1(blob.encode()).hexdigest()[:12]


def hydra_context() -> dict | None:
    """Mode, job folder, sweep folder, job number and task overrides when running under Hydra."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return None
    hc = HydraConfig.get()
    mode = str(hc.mode.name if hc.mode is not None else "RUN")
    multi = mode == "MULTIRUN"
    return {
        "mode": mode,
        "output_dir": hc.runtime.output_dir,
        "sweep_dir": str(project_path(hc.sweep.dir)) if multi else None,
        "job_num": hc.job.num if multi else None,
        "overrides": list(hc.overrides.task),
    }


def _to_dict(cfg: DictConfig | Mapping) -> dict:
    if isinstance(cfg, DictConfig):
        return OmegaConf.to_container(cfg, resolve=True)
    return json.loads(json.dumps(cfg, default=str))


def _start_mlflow_run(client, cfg: dict, uri: str, ckpt_dir: Path, resuming: bool,
                      hctx: dict | None) -> tuple[str, str]:
    """(experiment_id, run_id): the interrupted run when resuming, else a new one with params and tags."""
    from walkvae import tracking
    from walkvae.tracking import default_artifact_root, get_or_create_experiment, log_params, source_tags

    ml = cfg["train"]["mlflow"]
    exp_id = get_or_create_experiment(client, ml["experiment"], default_artifact_root(uri, ml["artifact_root"]))
    id_file = ckpt_dir / "mlflow_run_id"
    if resuming and id_file.is_file():
        run_id = id_file.read_text().strip()
        try:
            client.update_run(run_id, status="RUNNING")
            client.set_tag(run_id, "resumed", "true")
            return exp_id, run_id
        except Exception:  # noqa: BLE001 - the run was deleted: start a fresh one
            pass
    tags = {str(k): str(v) for k, v in (ml["tags"] or {}).items()}
    windows = project_path(cfg["train"]["data"]["windows"])
    lineage = tracking.data_lineage(cfg, windows, PROJECT_ROOT)  # which data, its DVC hash; source_tags: which code
    tags.update({"model.variational": str(cfg["model"]["variational"]), "run_key": ckpt_dir.name, **source_tags(),
                 **lineage})
    run_name = ml["run_name"]
    if hctx and hctx["mode"] == "MULTIRUN":
        tags.update({"sweep": hctx["sweep_dir"], "sweep.job": str(hctx["job_num"]),
                     "sweep.overrides": " ".join(hctx["overrides"])})
        run_name = run_name or " ".join(hctx["overrides"]) or None
    run = client.create_run(exp_id, run_name=run_name, tags=tags)
    run_id = run.info.run_id
    log_params(client, run_id, cfg)
    if "data.windows.md5" in lineage:
        tracking.log_dataset(client, run_id, windows, lineage["data.windows.md5"])
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    id_file.write_text(run_id + "\n")
    return exp_id, run_id


def _epoch_logger(client, run_id: str):
    from mlflow.entities import Metric

    def log(row: dict) -> None:
        now = int(time.time() * 1000)
        metrics = [Metric(k, float(v), now, int(row["epoch"])) for k, v in row.items() if k != "epoch"]
        client.log_batch(run_id, metrics=metrics)

    return log


def _write_model_dir(out_dir: Path, lit, ckpt_file: Path, stats: bytes, config: dict, history: list[dict],
                     run_info: dict) -> None:
    """The model directory of a finished training (:func:`walkvae.models.directory.write_trained`) and its
    loss figure. All but ``mlflow_run.json`` (the run id, not a DVC output) are byte-reproducible."""
    import torch

    from walkvae.models import directory
    from walkvae.models.callbacks import portable_checkpoint
    from walkvae.models.plots import plot_loss_curves

    state = {k: v.detach().cpu() for k, v in lit.net.eval().state_dict().items()}
    checkpoint = portable_checkpoint(torch.load(ckpt_file, map_location="cpu", weights_only=False))
    directory.write_trained(out_dir, state, checkpoint, stats, config, history, run_info)
    title = (f"latent {config['model']['latent_dim']}, width {config['model']['filter_width']}, "
             f"β max {config['train']['beta']['max']:g}")
    plot_loss_curves(history, out_dir / directory.MODEL_FILES["figure"], title=title)


def _log_mlflow_outputs(uri: str, run_id: str, cfg: dict, out_dir: Path, lit, dm, final: dict,
                        timing: dict) -> None:
    import mlflow
    import torch
    from mlflow.models import infer_signature

    from walkvae.models.directory import MODEL_FILES

    client = mlflow.tracking.MlflowClient(uri)
    now = int(time.time() * 1000)
    scalars = {**{f"final/{k}": v for k, v in final.items()}, **{f"timing/{k}": v for k, v in timing.items()}}
    client.log_batch(run_id, metrics=[mlflow.entities.Metric(k, float(v), now, 0)
                                      for k, v in scalars.items() if isinstance(v, int | float)])
    for key in ("config", "figure", "stats", "checkpoint", "weights", "decoder", "run", "history"):
        client.log_artifact(run_id, str(out_dir / MODEL_FILES[key]), artifact_path="model_dir")
    client.log_text(run_id, OmegaConf.to_yaml(OmegaConf.create(cfg)), "config.yaml")
    if cfg["train"]["mlflow"]["log_model"]:
        net = lit.net.eval().cpu()
        example = dm.data["val"][:2].numpy().astype(np.float32)
        with torch.no_grad():
            pred = net(torch.from_numpy(example)).numpy()
        mlflow.set_tracking_uri(uri)
        with mlflow.start_run(run_id=run_id):
            # pickle, not the default pt2 export: loading by run id gives back the ConvVAE with
            # encode/decode (walkvae must be importable), not just a traced forward graph.
            info = mlflow.pytorch.log_model(
                net, name="model", signature=infer_signature(example, pred), input_example=example,
                serialization_format="pickle",
                pip_requirements=[f"torch=={torch.__version__.split('+')[0]}", f"numpy=={np.__version__}"],
            )
        register = cfg["train"]["mlflow"]["register"]
        if register:  # the Model Registry's walkvae, its alias on this version: walkvae app --model models:/…
            from walkvae.tracking import register_model

            version = register_model(client, register["name"], info.model_uri, run_id, register.get("alias"),
                                     model_id=info.model_id)
            client.set_tag(run_id, "registered_model", f"models:/{register['name']}/{version}")
    client.set_terminated(run_id, "FINISHED")


def _check_finite_weights(net) -> None:
    """Refuse a model whose weights are NaN or infinite (nothing would be written)."""
    import torch

    bad = [name for name, value in net.state_dict().items()
           if value.is_floating_point() and not torch.isfinite(value).all()]
    if bad:
        names = ", ".join(bad[:3]) + (" …" if len(bad) > 3 else "")
        raise TrainingError(f"the trained weights are not finite ({names}); no model directory written")


def _one_line(err: BaseException) -> str:
    """The error as one line: the message of walkvae's own errors, ``Type: message`` of any other."""
    from walkvae.models.lit_vae import NonFiniteLossError

    text = " ".join(str(err).split())
    own = isinstance(err, TrainingError | ConfigError | NonFiniteLossError) and text
    return (text if own else f"{type(err).__name__}: {text}")[:500]


@contextlib.contextmanager
def _run_fails_cleanly(client, run_id: str, ckpt_dir: Path):
    """Any error inside marks the MLflow run FAILED (tag ``error``: the message), removes this attempt's
    resume folder and is raised again as a one-line :class:`TrainingError`. An interrupt (Ctrl-C) marks
    the run FAILED but keeps the folder, so the same command resumes."""
    try:
        yield
    except Exception as err:
        message = _one_line(err)
        with contextlib.suppress(Exception):  # the tracking store may be what failed
            client.set_tag(run_id, "error", message)
            client.set_terminated(run_id, "FAILED")
        shutil.rmtree(ckpt_dir, ignore_errors=True)
        raise TrainingError(f"{message} (MLflow run {run_id} marked FAILED)") from err
    except BaseException:
        with contextlib.suppress(Exception):
            client.set_terminated(run_id, "FAILED")
        raise


def train(cfg: DictConfig | Mapping, out_dir: str | Path | None = None, metrics_file: str | Path | None = None) -> dict:
    """Train from a composed config (``model``, ``trainer``, ``train``, ``paths`` …); returns the final metrics.

    ``out_dir`` / ``metrics_file`` default to ``train.out_dir`` / ``train.metrics_file`` (under the job
    folder in a Hydra multirun). Raises :class:`ConfigError` or :class:`~walkvae.tracking.TrackingError`
    before training when the config or the tracking backend is unusable.
    """
    cfg = check_finite(_to_dict(cfg), "the training config")
    validate_config(cfg)

    import lightning as L
    import torch
    from hydra.utils import instantiate
    from mlflow.tracking import MlflowClient

    from walkvae.data.datamodule import WindowsDataModule
    from walkvae.models.beta_schedule import BetaSigmoid
    from walkvae.models.callbacks import EpochHistory, EpochSeed, ResumeCheckpoint
    from walkvae.models.lit_vae import LitVAE
    from walkvae.models.progress import progress, quiet_training_log

    tc, mc = cfg["train"], cfg["model"]
    hctx = hydra_context()
    if hctx and hctx["mode"] == "MULTIRUN":
        job_dir = Path(hctx["output_dir"])
        out_dir = out_dir or job_dir / "vae"
        metrics_file = metrics_file or job_dir / "train_metrics.json"
    out_dir = project_path(out_dir or tc["out_dir"])
    metrics_file = project_path(metrics_file or tc["metrics_file"])
    if tc["num_threads"]:
        torch.set_num_threads(int(tc["num_threads"]))
    L.seed_everything(int(tc["seed"]), workers=True, verbose=False)

    mirror = project_path(tc["data"]["stats"]) if tc["augment"]["mirror"] else None
    dm = WindowsDataModule(project_path(tc["data"]["windows"]), tc["data"]["batch_size"], tc["data"]["num_workers"],
                           tc["data"]["max_train_windows"], tc["seed"], mc["n_frames"], mc["n_channels"], mirror,
                           tc["data"]["turning_balance"], tc["data"]["turning_bins"])
    dm.setup("fit")
    epochs = training_epochs(cfg, dm.summary["n_train"])
    check_warmup(tc["warmup_steps"], epochs, dm.summary["n_train"], tc["data"]["batch_size"])
    from walkvae.tracking import check_tracking, tracking_uri

    uri = tracking_uri(tc["mlflow"]["tracking_uri"])
    check_tracking(uri)  # the training's own checks first: a bad config does not touch the tracking store
    # the stats as they were when the windows were read: a data stage that reruns during the training
    # must not hand the model another version's normaliser
    stats = project_path(tc["data"]["stats"]).read_bytes()

    ckpt_dir = project_path(tc["ckpt_root"]) / run_key(cfg)
    last = ckpt_dir / "last.ckpt"
    ckpt_path, start_epoch = None, 0
    if tc["resume"] and last.is_file():
        try:
            start_epoch = int(torch.load(last, map_location="cpu", weights_only=False)["epoch"]) + 1
            ckpt_path = str(last)
        except Exception as err:  # noqa: BLE001 - a checkpoint cut short by a kill: start over
            print(f"walkvae.train: ignoring unreadable checkpoint {last} ({err}); training from scratch")
    client = MlflowClient(uri)
    if ckpt_path is None and ckpt_dir.exists():
        stale = ckpt_dir / "mlflow_run_id"
        if stale.is_file():  # the run of a killed attempt that left no usable checkpoint
            try:
                client.set_terminated(stale.read_text().strip(), "KILLED")
            except Exception:  # noqa: BLE001 - deleted or foreign run: nothing to close
                pass
        shutil.rmtree(ckpt_dir)
    exp_id, run_id = _start_mlflow_run(client, cfg, uri, ckpt_dir, ckpt_path is not None, hctx)
    if ckpt_path:
        print(f"walkvae.train: resuming from {ckpt_path} (MLflow run {run_id})")

    with _run_fails_cleanly(client, run_id, ckpt_dir):
        loss = tc["loss"]
        lit = LitVAE(net=mc, optimizer=tc["optimizer"], alpha=loss["alpha"], gamma=loss["gamma"], tc=loss["tc"],
                     root_weight=loss["root_weight"], dataset_size=dm.summary["n_train"],
                     warmup_steps=tc["warmup_steps"], lr_decay=tc["lr_decay"], foot_skate=foot_skate_config(cfg),
                     feature_stats=stats_arrays(stats))  # read by LitVAE only when a foot term is on
        history = EpochHistory(on_epoch=_epoch_logger(client, run_id))
        quiet_training_log()
        shown, bar = progress()  # a bar on a terminal, else a line per epoch
        callbacks = [
            BetaSigmoid(**tc["beta"]),
            EpochSeed(tc["seed"]),
            history,
            ResumeCheckpoint(ckpt_dir),
            *shown,
        ]
        trainer_cfg = {**cfg["trainer"], "max_epochs": epochs}
        trainer = instantiate(trainer_cfg, callbacks=callbacks, logger=False, default_root_dir=str(ckpt_dir),
                              enable_progress_bar=bar)
        t0 = time.perf_counter()
        trainer.fit(lit, datamodule=dm, ckpt_path=ckpt_path)
        seconds = time.perf_counter() - t0
        _check_finite_weights(lit.net)

        rows = history.history
        final = {k: v for k, v in rows[-1].items() if k.startswith(("val/", "train/"))}
        final.update({"epochs": len(rows), **dm.summary})
        timing = {"fit_seconds": seconds, "epochs_run": trainer.current_epoch - start_epoch,
                  "seconds_per_epoch": seconds / max(1, trainer.current_epoch - start_epoch)}
        run_info = {"run_id": run_id, "experiment_id": exp_id, "experiment": tc["mlflow"]["experiment"],
                    "tracking_uri": uri, "model_uri": f"runs:/{run_id}/model", "run_key": ckpt_dir.name}
        # config.json is a DVC output: what the run was, never when, where or which run (timings, run id and
        # run_key go to MLflow and mlflow_run.json)
        config = {"model": mc, "train": tc, "trainer": cfg["trainer"], "metrics": final, "fps": 60.0}
        with staged_files(out_dir) as staging:  # the model files appear together, once the run is logged
            _write_model_dir(staging, lit, last, stats, config, rows, run_info)
            _log_mlflow_outputs(uri, run_id, cfg, staging, lit, dm, final, timing)
        atomic_write_json(metrics_file, {k: v for k, v in final.items() if not isinstance(v, str)})
    shutil.rmtree(ckpt_dir, ignore_errors=True)
    return final


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> float:
    """Hydra entry point; returns the final ``val/total`` (for Hydra sweepers that optimise)."""
    import sys

    from walkvae.data.datamodule import WindowsFileError
    from walkvae.tracking import TrackingError

    try:
        return float(train(cfg)["val/total"])
    except (ConfigError, ParamsError, TrainingError, TrackingError, WindowsFileError, FileNotFoundError) as err:
        print(f"walkvae.train: {err}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
