"""Training callbacks: per-step reseeding (exact resume), the per-epoch metric history / MLflow log, and the
resume checkpoint."""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import lightning as L
import torch
from lightning.pytorch.callbacks import ModelCheckpoint

METRIC_KEYS = ("recon", "kl", "l1", "beta", "total")


class EpochSeed(L.Callback):
    """Reseed torch's RNG (dropout, reparameterisation noise) before every training batch from ``seed`` and
    the global step, so a run resumed from a checkpoint draws exactly the noise an uninterrupted one does
    (independent of which epoch hooks Lightning replays on restart)."""

    def __init__(self, seed: int) -> None:
        self.seed = int(seed)

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx: int) -> None:
        torch.manual_seed(self.seed * 1_000_003 + trainer.global_step)


class EpochHistory(L.Callback):
    """Collects ``train/*`` and ``val/*`` epoch means into ``history`` (kept in checkpoints) and hands each
    epoch's row plus its wall time ``time/epoch_s`` to ``on_epoch(row)`` (e.g. MLflow ``log_batch`` with
    step = epoch). The history holds no timings: it goes into the reproducible model directory."""

    def __init__(self, on_epoch: Callable[[dict], None] | None = None) -> None:
        self.on_epoch = on_epoch
        self.history: list[dict] = []
        self._t0 = 0.0

    def on_train_start(self, trainer, pl_module) -> None:  # a restart may skip the first epoch-start hook
        self._t0 = time.perf_counter()

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        self._t0 = time.perf_counter()

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        row: dict = {"epoch": int(trainer.current_epoch)}
        for key, value in trainer.callback_metrics.items():
            if key.split("/")[0] in ("train", "val"):
                row[key] = float(value)
        seconds = time.perf_counter() - self._t0
        self.history = [r for r in self.history if r["epoch"] != row["epoch"]] + [row]
        if self.on_epoch is not None:
            self.on_epoch({**row, "time/epoch_s": seconds})

    def state_dict(self) -> dict:
        return {"history": list(self.history)}

    def load_state_dict(self, state_dict: dict) -> None:
        self.history = list(state_dict.get("history", []))


class ResumeCheckpoint(ModelCheckpoint):
    """``<dirpath>/last.ckpt`` after every training epoch, written to a temporary file and renamed, so a
    ``kill -9`` mid-write leaves the previous checkpoint intact. (Lightning ≥ 2.6 writes ``save_last``
    only when a top-k checkpoint was saved, so this is a top-1 checkpoint named ``last`` instead.)"""

    def __init__(self, dirpath: str | os.PathLike) -> None:
        super().__init__(dirpath=dirpath, filename="last", save_top_k=1, save_last=False,
                         save_on_train_epoch_end=True, enable_version_counter=False)

    def _save_checkpoint(self, trainer: L.Trainer, filepath: str) -> None:
        tmp = f"{filepath}.tmp"
        super()._save_checkpoint(trainer, tmp)
        if trainer.is_global_zero and os.path.exists(tmp):
            os.replace(tmp, filepath)
        self._last_checkpoint_saved = filepath


def portable_checkpoint(checkpoint: dict) -> dict:
    """A Lightning checkpoint without the :class:`ResumeCheckpoint` state (the absolute paths of a resume
    folder that is gone after training): what the model directory keeps, a pure function of the training.
    Fine-tuning from it works as before; a checkpoint callback without saved state simply starts afresh."""
    callbacks = {k: v for k, v in checkpoint.get("callbacks", {}).items()
                 if not str(k).startswith(ResumeCheckpoint.__name__)}
    return {**checkpoint, "callbacks": callbacks}
