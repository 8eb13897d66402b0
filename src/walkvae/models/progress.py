"""What training shows a person: a progress bar on a terminal, else one line per epoch (epoch k/N, the
losses, seconds per epoch, time left), and none of the known noise (:func:`quiet_training_log`)."""

from __future__ import annotations

import logging
import sys
import time
import warnings
from typing import TextIO

import lightning as L

#: Epoch metrics on the per-epoch line, in this order (those the run has).
LINE_KEYS = ("train/total", "val/total", "val/recon", "val/kl", "train/beta")


def duration(seconds: float) -> str:
    """``1h02m``, ``3m05s``, ``42s``."""
    seconds = max(0, round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    if hours:
        return f"{hours}h{minutes:02d}m"
    return f"{minutes}m{secs:02d}s" if minutes else f"{secs}s"


class EpochProgress(L.Callback):
    """One line per finished epoch on ``stream`` (rank zero only; wrapped here):

        train: epoch 12/200  train/total 0.2345  val/total 0.2401  val/recon 0.2211  val/kl 15.81  \
            train/beta 0.0012  4.1 s/epoch  12m51s left

    Seconds per epoch are the mean over the epochs this process ran (a resumed run counts from its
    restart); time left is that times the epochs still to run."""

    def __init__(self, stream: TextIO | None = None, prefix: str = "train") -> None:
        self.stream = stream
        self.prefix = prefix
        self._t0 = 0.0
        self._first = 0

    def on_train_start(self, trainer, pl_module) -> None:
        self._t0 = time.perf_counter()
        self._first = int(trainer.current_epoch)

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        if not trainer.is_global_zero:
            return
        epoch = int(trainer.current_epoch) + 1
        total = int(trainer.max_epochs) if trainer.max_epochs and trainer.max_epochs > 0 else None
        per_epoch = (time.perf_counter() - self._t0) / max(1, epoch - self._first)
        metrics = trainer.callback_metrics
        parts = [f"{self.prefix}: epoch {epoch}/{total or '?'}"]
        parts += [f"{key} {float(metrics[key]):.4g}" for key in LINE_KEYS if key in metrics]
        parts.append(f"{per_epoch:.1f} s/epoch")
        if total:
            parts.append(f"{duration(per_epoch * (total - epoch))} left")
        print("  ".join(parts), file=self.stream or sys.stdout, flush=True)


def progress(stream: TextIO | None = None) -> tuple[list[L.Callback], bool]:
    """The progress callbacks and ``enable_progress_bar`` for a Trainer: Lightning's bar when ``stream``
    (stdout) is a terminal, else :class:`EpochProgress` lines (a log file, DVC, CI)."""
    stream = stream or sys.stdout
    if stream.isatty():
        return [], True
    return [EpochProgress(stream)], False


#: Warnings that are no news to a person reading the training log: (category, message regex). None comes
#: from a walkvae call (those are fixed at the call, never hidden here).
NOISE = (
    # the resume folder holds this run's MLflow id (and, resuming, last.ckpt) by design
    (UserWarning, r"Checkpoint directory .* exists and is not empty"),
    # Lightning's own pytree code on torch >= 2.10, once per fit
    (FutureWarning, r"`isinstance\(treespec, LeafSpec\)` is deprecated"),
)
#: Lightning's rank-zero INFO lines: the hardware summary and the "💡 Tip" advertising a logging service
#: (warnings still show); the per-epoch line says what a person needs.
QUIET_LOGGERS = ("lightning.pytorch.utilities.rank_zero",)


class _DropMessages(logging.Filter):
    def __init__(self, *fragments: str) -> None:
        super().__init__()
        self.fragments = fragments

    def filter(self, record: logging.LogRecord) -> bool:
        return not any(f in record.getMessage() for f in self.fragments)


#: Logger -> message fragments it drops: mlflow.pytorch warns on every pickled model, which walkvae
#: chooses on purpose (the loaded model keeps encode/decode; see walkvae.train).
DROPPED = {"mlflow.pytorch": ("Saving pytorch model by Pickle or CloudPickle",)}


def quiet_training_log() -> None:
    """Silence :data:`NOISE`, :data:`QUIET_LOGGERS`' INFO lines and the :data:`DROPPED` messages."""
    for category, message in NOISE:
        warnings.filterwarnings("ignore", message=message, category=category)
    for name in QUIET_LOGGERS:
        logging.getLogger(name).setLevel(logging.WARNING)
    for name, fragments in DROPPED.items():
        logger = logging.getLogger(name)
        if not any(isinstance(f, _DropMessages) for f in logger.filters):
            logger.addFilter(_DropMessages(*fragments))
