"""Benchmark: training throughput (windows/s) of the Lightning loop vs a plain PyTorch loop, same run.

Both loops train the same LitVAE (same config, same initial weights, same batches, β schedule, epoch
reseeding) for the same epochs, each with a validation pass per epoch; rounds alternate plain/Lightning
so load from other processes hits both alike. The Lightning figure includes its per-step logging
(5 terms × train/val), the callbacks and the fit-loop machinery; MLflow and checkpoint I/O are left out
of both (they run once per epoch, not per step).

    .venv/bin/python bench/train.py                          # default model config, 4096 synthetic windows
    .venv/bin/python bench/train.py --windows data/normalize/windows.npz --epochs 3 --rounds 3
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import lightning as L
import torch

from walkvae.config import compose
from walkvae.data.datamodule import WindowsDataModule
from walkvae.data.synthetic import write_synthetic
from walkvae.models.beta_schedule import BetaSigmoid, sigmoid_beta
from walkvae.models.callbacks import EpochSeed
from walkvae.models.lit_vae import LitVAE


def clocks() -> tuple[float, float]:
    """(wall, CPU time of this process): CPU time is what other processes on a shared machine cannot inflate."""
    return time.perf_counter(), time.process_time()


class EpochTimer(L.Callback):
    """(wall, CPU) seconds of each epoch, training start → end of its validation (on_train_epoch_end)."""

    def __init__(self) -> None:
        self.times: list[tuple[float, float]] = []
        self._t0 = (0.0, 0.0)

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        self._t0 = clocks()

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        t = clocks()
        self.times.append((t[0] - self._t0[0], t[1] - self._t0[1]))


def make_module(cfg: dict, seed: int) -> LitVAE:
    torch.manual_seed(seed)
    return LitVAE(net=cfg["model"], optimizer=cfg["train"]["optimizer"], alpha=cfg["train"]["loss"]["alpha"],
                  gamma=cfg["train"]["loss"]["gamma"])


def plain_epochs(cfg: dict, dm: WindowsDataModule, epochs: int, seed: int) -> list[tuple[float, float]]:
    """The same training written as a bare PyTorch loop; returns per-epoch wall times (train + val)."""
    lit = make_module(cfg, seed)
    opt = lit.configure_optimizers()
    beta = BetaSigmoid(**cfg["train"]["beta"])
    dm.trainer = None  # detach from an earlier Lightning run: the sampler then follows set_epoch
    train_dl, val_dl = dm.train_dataloader(), dm.val_dataloader()
    n = len(train_dl)
    times = []
    for epoch in range(epochs):
        t0 = clocks()
        train_dl.sampler.set_epoch(epoch)
        lit.train()
        for i, (x,) in enumerate(train_dl):
            torch.manual_seed(seed * 1_000_003 + epoch * n + i)  # as EpochSeed does per step
            lit.beta.fill_(sigmoid_beta(epoch + i / n, beta.max, beta.midpoint, beta.steepness))
            opt.zero_grad(set_to_none=True)
            loss = lit.losses(x)["total"]
            loss.backward()
            opt.step()
        lit.eval()
        with torch.no_grad():
            for (x,) in val_dl:
                lit.losses(x)
        t = clocks()
        times.append((t[0] - t0[0], t[1] - t0[1]))
    return times


def lightning_epochs(cfg: dict, dm: WindowsDataModule, epochs: int, seed: int) -> list[tuple[float, float]]:
    lit = make_module(cfg, seed)
    timer = EpochTimer()
    trainer = L.Trainer(accelerator="cpu", devices=1, max_epochs=epochs, logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False, num_sanity_val_steps=0,
                        callbacks=[BetaSigmoid(**cfg["train"]["beta"]), EpochSeed(seed), timer])
    trainer.fit(lit, datamodule=dm)
    return timer.times


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--windows", type=Path, default=None, help="a windows npz (default: synthetic)")
    ap.add_argument("--n", type=int, default=4096, help="synthetic windows to make")
    ap.add_argument("--epochs", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1, help="torch threads (1: CPU time ≈ work done)")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. model.filter_width=9")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    import logging

    logging.getLogger("lightning.pytorch").setLevel(logging.WARNING)
    cfg = compose(args.overrides)
    windows = args.windows or write_synthetic(Path("bench/out"), n=args.n, seed=0)[0]
    dm = WindowsDataModule(windows, cfg["train"]["data"]["batch_size"], 0, cfg["train"]["data"]["max_train_windows"],
                           cfg["train"]["seed"])
    dm.setup("fit")
    n_train, n_val = dm.summary["n_train"], dm.summary["n_val"]
    m = cfg["model"]
    bs = cfg["train"]["data"]["batch_size"]
    print(f"bench/train: {windows} — {n_train} train + {n_val} val windows, batch {bs}, "
          f"model latent {m['latent_dim']} width {m['filter_width']} channels {m['channels']}, "
          f"{args.epochs} epochs × {args.rounds} rounds, {torch.get_num_threads()} threads")
    plain, light = [], []
    for r in range(args.rounds):
        p = plain_epochs(cfg, dm, args.epochs, cfg["train"]["seed"])
        lt = lightning_epochs(cfg, dm, args.epochs, cfg["train"]["seed"])
        plain += p[1:] if len(p) > 1 else p  # first epoch of each loop = warm-up
        light += lt[1:] if len(lt) > 1 else lt
        print(f"  round {r + 1}: s/epoch (wall/CPU) plain {[f'{w:.2f}/{c:.2f}' for w, c in p]}, "
              f"lightning {[f'{w:.2f}/{c:.2f}' for w, c in lt]}")
    for k, clock in enumerate(("wall", "CPU")):
        tp, tl = statistics.median(t[k] for t in plain), statistics.median(t[k] for t in light)
        print(f"[{clock:4s}] plain PyTorch loop {n_train / tp:7.0f} train windows/s ({tp:.2f} s/epoch incl. val), "
              f"Lightning {n_train / tl:7.0f} windows/s ({tl:.2f} s/epoch): overhead {100 * (tl / tp - 1):+.1f}% "
              "(target ≤ 5%)")
    tl = statistics.median(t[0] for t in light)
    print(f"default config, 200 epochs on these {n_train} train windows ≈ {200 * tl / 60:.1f} min wall at this load")
    return 0


if __name__ == "__main__":
    sys.exit(main())
