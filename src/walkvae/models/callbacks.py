"""Training callbacks: per-epoch reseeding (exact resume) and the per-epoch metric history / MLflow log."""

from __future__ import annotations

import time
from collections.abc import Callable

import lightning as L
import torch

METRIC_KEYS = ("recon", "kl", "l1", "beta", "total")


class EpochSeed(L.Callback):
    """Reseed torch's RNG (dropout, reparameterisation noise) at each epoch start from ``seed`` and the
    epoch, so a run resumed from an epoch-end checkpoint continues exactly as an uninterrupted one."""

    def __init__(self, seed: int) -> None:
        self.seed = int(seed)

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        torch.manual_seed(self.seed * 100_003 + trainer.current_epoch)


class EpochHistory(L.Callback):
    """Collects ``train/*`` and ``val/*`` epoch means into ``history`` (kept in checkpoints) and hands each
    epoch's row to ``on_epoch(row)`` (e.g. MLflow ``log_batch`` with step = epoch)."""

    def __init__(self, on_epoch: Callable[[dict], None] | None = None) -> None:
        self.on_epoch = on_epoch
        self.history: list[dict] = []
        self._t0 = 0.0

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        self._t0 = time.perf_counter()

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        row: dict = {"epoch": int(trainer.current_epoch)}
        for key, value in trainer.callback_metrics.items():
            if key.split("/")[0] in ("train", "val"):
                row[key] = float(value)
        row["time/epoch_s"] = time.perf_counter() - self._t0
        self.history = [r for r in self.history if r["epoch"] != row["epoch"]] + [row]
        if self.on_epoch is not None:
            self.on_epoch(row)

    def state_dict(self) -> dict:
        return {"history": list(self.history)}

    def load_state_dict(self, state_dict: dict) -> None:
        self.history = list(state_dict.get("history", []))
