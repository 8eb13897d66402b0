"""A model directory: the one place that names its files, writes them and reads them back.

The train stage writes it (``models/vae/``), the pca stage adds the sliders, and the app, the evaluation
and the benchmarks read it, from a folder or from the MLflow run that logged it. It holds:

- ``vae.pt``      state_dict of the whole :class:`ConvVAE` (what :func:`load_trained` reads)
- ``decoder.pt``  state_dict of the decoder part only (``fc_dec.*``, ``decoder.*``), for decode-only use
- ``model.ckpt``  the Lightning checkpoint (optimizer state, β, epoch) for fine-tuning
- ``stats.npz``   the normaliser stats it was trained with (``mean [66]``, ``std [66]``; Normalizer.load)
- ``config.json`` ``{"model": ConvVAE kwargs, "train": …, "trainer": …, "metrics": final val losses, "fps"}``
- ``history.json`` the per-epoch ``train/*`` and ``val/*`` means, and ``loss_curves.png``
- ``mlflow_run.json`` ``{"run_id", "tracking_uri", "experiment", "run_key", …}`` (:func:`run_record`)
- ``sliders.npz`` the slider basis (written by the pca stage, ``walkvae.analysis.pca.save_sliders``)

Every file but ``mlflow_run.json`` is a byte-reproducible function of the data and the config (the train
stage's DVC outs); the run id, timings and the resume key live in ``mlflow_run.json`` and MLflow only.
Directories written before that (``config.json`` with ``timing`` / ``mlflow`` keys) load the same way.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
import torch

from walkvae.files import atomic_path, atomic_torch_save, atomic_write_json
from walkvae.models.conv_vae import ConvVAE

MODEL_FILES = {
    "weights": "vae.pt",
    "decoder": "decoder.pt",
    "checkpoint": "model.ckpt",
    "stats": "stats.npz",
    "config": "config.json",
    "history": "history.json",
    "run": "mlflow_run.json",
    "figure": "loss_curves.png",
    "sliders": "sliders.npz",
}
DECODER_PREFIXES = ("fc_dec.", "decoder.")


def model_kwargs(model_cfg: dict) -> dict:
    """ConvVAE keyword arguments from a ``model`` config section (drops ``_target_`` and friends)."""
    return {k: v for k, v in model_cfg.items() if not str(k).startswith("_")}


def build_model(model_cfg: dict) -> torch.nn.Module:
    """The model a ``model`` config section describes: its ``_target_`` class instantiated with the other
    keys (Hydra's ``instantiate``, plain lists), or a :class:`ConvVAE` when it names none (model
    directories written before the target was kept). A target that is no ``nn.Module`` with ``encode``
    and ``decode`` is a ValueError naming ``model._target_``."""
    if "_target_" not in model_cfg:
        return ConvVAE(**model_kwargs(model_cfg))
    from hydra.utils import instantiate

    model = instantiate(dict(model_cfg), _convert_="all")
    if not (isinstance(model, torch.nn.Module) and callable(getattr(model, "encode", None))
            and callable(getattr(model, "decode", None))):
        raise ValueError(f"model._target_: {model_cfg['_target_']} is not an nn.Module with encode() and decode()")
    return model


def read_json_object(path: Path) -> dict:
    """A JSON object from ``path``, or a ValueError naming the file (and line) when it is not one."""
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}:{err.lineno}: not valid JSON ({err.msg})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


# ------------------------------------------------------------------------------------------------ reading


def load_trained(model_dir: str | Path, map_location: str | torch.device = "cpu") -> torch.nn.Module:
    """The trained model of a model directory (:func:`build_model` of its config, a :class:`ConvVAE` by
    default), in eval mode (``encode``/``decode``, normalised space).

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
    config = read_json_object(config_path)
    if "model" not in config:
        raise ValueError(f"{config_path}: no 'model' key (the ConvVAE arguments)")
    vae = build_model(config["model"])
    state = torch.load(model_dir / MODEL_FILES["weights"], map_location=map_location, weights_only=True)
    vae.load_state_dict(state)
    vae.eval()
    return vae


def run_record(model_dir: str | Path) -> dict:
    """The model directory's MLflow record (``mlflow_run.json``: run id, tracking URI …); ``{}`` when it has
    none (a model trained without tracking), an error naming the file and line when it is not JSON."""
    path = Path(model_dir) / MODEL_FILES["run"]
    return read_json_object(path) if path.is_file() else {}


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


# ------------------------------------------------------------------------------------------------ writing


def write_trained(out_dir: Path, state: dict, checkpoint: dict, stats: bytes, config: dict,
                  history: list[dict], run_info: dict) -> None:
    """Every file :func:`load_trained` and fine-tuning need, each written atomically: the weights
    ``state`` (and its decoder part), the ``checkpoint``, the normaliser ``stats`` (the bytes of the stats
    file as the training read it), the config, the per-epoch ``history`` and the MLflow ``run_info`` (the
    loss figure is the train stage's)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_torch_save(state, out_dir / MODEL_FILES["weights"])
    atomic_torch_save({k: v for k, v in state.items() if k.startswith(DECODER_PREFIXES)},
                      out_dir / MODEL_FILES["decoder"])
    atomic_torch_save(checkpoint, out_dir / MODEL_FILES["checkpoint"])
    with atomic_path(out_dir / MODEL_FILES["stats"]) as tmp:
        tmp.write_bytes(stats)
    atomic_write_json(out_dir / MODEL_FILES["config"], config)
    atomic_write_json(out_dir / MODEL_FILES["run"], run_info)
    atomic_write_json(out_dir / MODEL_FILES["history"], history)


def write_untrained(dst: str | os.PathLike, model_config: dict, mean: np.ndarray, std: np.ndarray,
                    seed: int = 0) -> Path:
    """A model directory with a freshly initialised VAE (for benchmarks and smoke tests, not for use).

    Same files as the train stage writes (``vae.pt``, ``stats.npz``, ``config.json``) plus a random
    orthonormal ``sliders.npz``, so ``walkvae.synthesis.decode.load_synthesizer`` takes the real loading path.
    """
    dst = Path(dst)
    dst.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    vae = build_model(model_config)
    torch.save(vae.state_dict(), dst / MODEL_FILES["weights"])
    np.savez(dst / MODEL_FILES["stats"], mean=np.asarray(mean, np.float32), std=np.asarray(std, np.float32))
    (dst / MODEL_FILES["config"]).write_text(json.dumps({"model": dict(model_config), "untrained": True}))
    rng = np.random.default_rng(seed)
    basis = np.linalg.qr(rng.normal(size=(vae.latent_dim, 3)))[0].T
    np.savez(dst / MODEL_FILES["sliders"], basis=basis, mean=np.zeros(vae.latent_dim), scale=np.ones(3),
             explained_variance=np.ones(3))
    return dst


# ------------------------------------------------------------------------------------------------ MLflow


def download(run_id: str, tracking_uri: str | None = None, dst: str | os.PathLike | None = None,
             artifact_path: str | None = None) -> Path:
    """Download a run's model directory and return the folder that holds ``sliders.npz``.

    The train and pca stages log the model directory under the artifact path ``model_dir``; other
    layouts work too (``artifact_path=None`` then downloads every artifact of the run).
    """
    import mlflow

    from walkvae.tracking import no_download_progress_bar

    dst = Path(dst or tempfile.mkdtemp(prefix=f"walkvae-{run_id[:8]}-"))
    paths = [artifact_path] if artifact_path is not None else ["model_dir", None]
    for i, path in enumerate(paths):
        try:
            with no_download_progress_bar():
                local = Path(mlflow.artifacts.download_artifacts(run_id=run_id, artifact_path=path,
                                                                 dst_path=str(dst), tracking_uri=tracking_uri))
            break
        except (OSError, mlflow.exceptions.MlflowException):
            if i == len(paths) - 1:
                raise
    sliders = MODEL_FILES["sliders"]
    candidates = sorted(p.parent for p in local.rglob(sliders))
    if not candidates:
        raise FileNotFoundError(f"MLflow run {run_id}: no {sliders} among its artifacts under {local}")
    return candidates[0]


def resolve(model: str | os.PathLike, tracking_uri: str | None = None, dst: str | os.PathLike | None = None) -> Path:
    """A local model directory for ``model``: a folder as it is; an MLflow model URI
    (``models:/walkvae@pipeline``, ``models:/walkvae/3``, ``runs:/<run id>/model``) by downloading the
    model directory its training run logged (the weights, stats and config, and the sliders the pca stage
    added) with :func:`download`."""
    from walkvae.tracking import is_model_uri, run_of_model_uri

    if not is_model_uri(str(model)):
        return Path(model)
    import mlflow

    run_id = run_of_model_uri(str(model), tracking_uri)
    try:
        return download(run_id, tracking_uri, dst)
    except mlflow.exceptions.MlflowException as err:
        raise LookupError(f"{model}: the model directory of its run {run_id} cannot be downloaded "
                          f"({err.message})") from None
