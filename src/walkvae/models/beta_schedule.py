"""β schedule as a Lightning callback: 0 at the start, rising along a sigmoid to ``max``.

``β(t) = max · (s(t) − s(0)) / (1 − s(0))`` with ``s(t) = sigmoid(steepness · (t − midpoint))``, so β is
exactly 0 at t = 0, ``≈ max/2`` at the midpoint and tends to ``max``. ``t`` counts epochs (fractional:
``epoch + batch/batches_per_epoch``) or optimizer steps (``unit: step``). β depends only on the trainer's
position, so a resumed run continues the same curve.
"""

from __future__ import annotations

import math

import lightning as L


def sigmoid_beta(t: float, max_beta: float, midpoint: float, steepness: float) -> float:
    """β at position t (epochs or steps) for the shifted sigmoid above."""
    s0 = 1.0 / (1.0 + math.exp(steepness * midpoint))
    st = 1.0 / (1.0 + math.exp(-steepness * (t - midpoint)))
    return max_beta * max(0.0, (st - s0) / (1.0 - s0))


class BetaSigmoid(L.Callback):
    """Sets ``pl_module.beta`` before every training batch (and for validation, to the epoch-end value)."""

    def __init__(self, max: float = 1e-3, midpoint: float = 80.0, steepness: float = 0.1, unit: str = "epoch"):
        if unit not in ("epoch", "step"):
            raise ValueError(f"train.beta.unit must be 'epoch' or 'step', got {unit!r}")
        self.max, self.midpoint, self.steepness, self.unit = float(max), float(midpoint), float(steepness), unit

    def value(self, trainer: L.Trainer, batch_idx: int | None = None) -> float:
        """β at the trainer's current position (batch_idx None = end of the current epoch)."""
        if self.unit == "step":
            t = float(trainer.global_step)
        else:
            n = max(1, int(trainer.num_training_batches)) if trainer.num_training_batches != float("inf") else 1
            t = trainer.current_epoch + (1.0 if batch_idx is None else batch_idx / n)
        return sigmoid_beta(t, self.max, self.midpoint, self.steepness)

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx: int) -> None:
        pl_module.beta.fill_(self.value(trainer, batch_idx))

    def on_validation_epoch_start(self, trainer, pl_module) -> None:
        if trainer.state.fn == "fit":  # a stand-alone validate() keeps the checkpoint's β
            pl_module.beta.fill_(self.value(trainer, None))
