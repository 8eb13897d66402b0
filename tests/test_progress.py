"""Training progress a person can follow, and a training log without the known noise."""

from __future__ import annotations

import io
import logging
import re
import warnings

import lightning as L
import torch

from walkvae.models.progress import EpochProgress, duration, progress, quiet_training_log


class Tiny(L.LightningModule):
    def __init__(self) -> None:
        super().__init__()
        self.layer = torch.nn.Linear(2, 1)

    def _loss(self, batch, stage):
        loss = self.layer(batch[0]).pow(2).mean()
        self.log_dict({f"{stage}/total": loss, f"{stage}/recon": loss}, on_step=False, on_epoch=True)
        return loss

    def training_step(self, batch, batch_idx):
        return self._loss(batch, "train")

    def validation_step(self, batch, batch_idx):
        return self._loss(batch, "val")

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.1)


def loader():
    data = torch.utils.data.TensorDataset(torch.randn(16, 2))
    return torch.utils.data.DataLoader(data, batch_size=8)


def test_one_line_per_epoch_with_losses_speed_and_time_left():
    quiet_training_log()  # as walkvae.train does: Lightning's own pytree FutureWarning is no news
    out = io.StringIO()
    trainer = L.Trainer(max_epochs=3, accelerator="cpu", logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False, callbacks=[EpochProgress(out)])
    trainer.fit(Tiny(), loader(), loader())
    lines = out.getvalue().splitlines()
    assert len(lines) == 3, lines
    for k, line in enumerate(lines, 1):
        assert re.fullmatch(rf"train: epoch {k}/3  train/total \S+  val/total \S+  val/recon \S+  "
                            r"[0-9.]+ s/epoch  \S+ left", line), line
    assert lines[-1].endswith("  0s left")


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_bar_on_a_terminal_lines_elsewhere():
    assert progress(Terminal()) == ([], True)
    callbacks, bar = progress(io.StringIO())
    assert bar is False and [type(c) for c in callbacks] == [EpochProgress]


def test_durations_read_like_a_clock():
    assert [duration(s) for s in (0.4, 42, 185, 3725)] == ["0s", "42s", "3m05s", "1h02m"]


def test_the_known_noise_is_silenced_and_other_warnings_still_show(caplog):
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        quiet_training_log()
        warnings.warn("Checkpoint directory /tmp/x exists and is not empty.", UserWarning, stacklevel=1)
        warnings.warn("`isinstance(treespec, LeafSpec)` is deprecated, use ...", FutureWarning, stacklevel=1)
        warnings.warn("a real problem", UserWarning, stacklevel=1)
    assert [str(w.message) for w in seen] == ["a real problem"]
    with caplog.at_level(logging.INFO):
        logging.getLogger("lightning.pytorch.utilities.rank_zero").info("💡 Tip: For seamless cloud logging")
        logging.getLogger("lightning.pytorch.utilities.rank_zero").warning("a Lightning warning")
        logging.getLogger("mlflow.pytorch").warning("Saving pytorch model by Pickle or CloudPickle format ...")
        logging.getLogger("mlflow.pytorch").warning("another mlflow warning")
    assert [r.getMessage() for r in caplog.records] == ["a Lightning warning", "another mlflow warning"]
