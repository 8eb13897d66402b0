"""LightningDataModule over ``data/normalize/windows.npz`` (``X [N, 61, 66]`` float32 normalised, ``split``).

Shuffling is reproducible across interruptions: :class:`EpochShuffleSampler` draws epoch e's order from
``seed + e`` (Lightning calls ``set_epoch`` each epoch), so a run resumed at epoch e sees the same batches
as an uninterrupted one.
"""

from __future__ import annotations

import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Sampler, TensorDataset

from walkvae.errors import WalkvaeError

SPLITS = ("train", "val", "test")


class WindowsFileError(WalkvaeError, ValueError):
    """The windows file is missing or does not have the contract's layout."""


def load_windows(path: str | Path, n_frames: int = 61, n_channels: int = 66) -> dict[str, np.ndarray]:
    """Read X [N, T, D] float32 and split [N] from a windows npz, checking the layout (errors name the file)."""
    path = Path(path)
    if not path.is_file():
        raise WindowsFileError(f"{path}: windows file not found (train.data.windows); run `dvc repro normalize`")
    try:
        with np.load(path, allow_pickle=False) as npz:
            if not hasattr(npz, "files"):
                raise WindowsFileError(f"{path}: a single array, not a windows npz (X, split)")
            for key in ("X", "split"):
                if key not in npz.files:
                    raise WindowsFileError(f"{path}: missing array {key!r} (has {sorted(npz.files)})")
            X, split = npz["X"], npz["split"].astype(str)
    except WindowsFileError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as err:  # random bytes, a truncated file
        raise WindowsFileError(f"{path}: not a readable windows npz ({type(err).__name__}: {err})") from None
    if X.ndim != 3 or X.shape[1:] != (n_frames, n_channels):
        raise WindowsFileError(f"{path}: X has shape {X.shape}, expected [N, {n_frames}, {n_channels}] "
                               f"(model.n_frames, model.n_channels)")
    if split.shape != (X.shape[0],):
        raise WindowsFileError(f"{path}: split has shape {split.shape}, expected [{X.shape[0]}]")
    if not np.isfinite(X).all():
        raise WindowsFileError(f"{path}: X contains NaN or inf")
    return {"X": X.astype(np.float32, copy=False), "split": split}


class EpochShuffleSampler(Sampler[int]):
    """Random permutation of range(n) drawn from ``seed + epoch``.

    ``epoch_fn`` (e.g. the trainer's ``current_epoch``) overrides ``set_epoch``: Lightning passes its
    processed-epoch counter, which lags by one right after a restart from an epoch-end checkpoint.
    """

    def __init__(self, n: int, seed: int = 0, epoch_fn: Callable[[], int | None] | None = None) -> None:
        self.n, self.seed, self.epoch, self.epoch_fn = int(n), int(seed), 0, epoch_fn

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def current_epoch(self) -> int:
        epoch = self.epoch_fn() if self.epoch_fn is not None else None
        return self.epoch if epoch is None else int(epoch)

    def __iter__(self) -> Iterator[int]:
        g = torch.Generator().manual_seed(self.seed + self.current_epoch())
        return iter(torch.randperm(self.n, generator=g).tolist())

    def __len__(self) -> int:
        return self.n


class EpochWeightedSampler(EpochShuffleSampler):
    """``len(weights)`` indices drawn with replacement, ``P(i) ∝ weights[i]``, from ``seed + epoch``."""

    def __init__(self, weights: np.ndarray, seed: int = 0, epoch_fn: Callable[[], int | None] | None = None) -> None:
        super().__init__(len(weights), seed, epoch_fn)
        self.weights = torch.as_tensor(np.asarray(weights, dtype=np.float64))

    def __iter__(self) -> Iterator[int]:
        g = torch.Generator().manual_seed(self.seed + self.current_epoch())
        return iter(torch.multinomial(self.weights, self.n, replacement=True, generator=g).tolist())


def balancing_weights(values: np.ndarray, bins: int, power: float) -> np.ndarray:
    """Sampling weights that flatten the histogram of ``values`` over ``bins`` equal-width bins: a window in
    a bin of ``n`` windows gets ``n^-power`` (0 = uniform, 1 = every occupied bin drawn equally often),
    scaled to mean 1. Used to draw turning windows as often as straight ones."""
    values = np.asarray(values, dtype=np.float64)
    if bins < 1 or not np.isfinite(values).all():
        raise ValueError(f"balancing needs bins >= 1 and finite values (bins = {bins})")
    lo, hi = float(values.min()), float(values.max())
    which = np.zeros(len(values), dtype=int) if hi <= lo else np.minimum(
        ((values - lo) / (hi - lo) * bins).astype(int), bins - 1)
    counts = np.bincount(which, minlength=bins)
    w = counts[which].astype(np.float64) ** -float(power)
    return w / w.mean()


class WindowsDataModule(L.LightningDataModule):
    """Train/val/test loaders of normalised clips; batches are ``(x [B, T, D],)``.

    ``max_train_windows`` keeps a fixed random subset of the train split (CPU-sized sweeps); val/test are
    used whole. ``mirror_stats`` (the normaliser stats file) adds the left-right mirror of every train
    window (:mod:`walkvae.features.mirror`). ``turning_balance`` (a power, 0 = off) draws the train windows
    with replacement so that the histogram of their turning rate (``turning_deg``, negated for mirrored
    windows) over ``turning_bins`` bins is flattened (:func:`balancing_weights`). An empty val split falls
    back to 10% of train (with a warning in ``summary``).
    """

    def __init__(
        self,
        windows: str | Path,
        batch_size: int = 64,
        num_workers: int = 0,
        max_train_windows: int | None = None,
        seed: int = 0,
        n_frames: int = 61,
        n_channels: int = 66,
        mirror_stats: str | Path | None = None,
        turning_balance: float = 0.0,
        turning_bins: int = 8,
    ) -> None:
        super().__init__()
        self.turning_balance, self.turning_bins = float(turning_balance), int(turning_bins)
        self.train_weights: np.ndarray | None = None
        self.mirror_stats = Path(mirror_stats) if mirror_stats else None
        self.windows, self.batch_size, self.num_workers = Path(windows), int(batch_size), int(num_workers)
        self.max_train_windows, self.seed = max_train_windows, int(seed)
        self.n_frames, self.n_channels = int(n_frames), int(n_channels)
        self.data: dict[str, torch.Tensor] = {}
        self.summary: dict[str, int | str] = {}

    def setup(self, stage: str | None = None) -> None:
        if self.data:
            return
        d = load_windows(self.windows, self.n_frames, self.n_channels)
        idx = {s: np.flatnonzero(d["split"] == s) for s in SPLITS}
        rng = np.random.default_rng(self.seed)
        if len(idx["val"]) == 0:
            perm = rng.permutation(idx["train"])
            k = max(1, len(perm) // 10)
            idx["val"], idx["train"] = np.sort(perm[:k]), np.sort(perm[k:])
            self.summary["note"] = "no val split in the file: 10% of train held out"
        if len(idx["train"]) == 0:
            raise WindowsFileError(f"{self.windows}: no windows with split == 'train'")
        if self.max_train_windows and len(idx["train"]) > self.max_train_windows:
            idx["train"] = np.sort(rng.choice(idx["train"], int(self.max_train_windows), replace=False))
        arrays = {s: d["X"][i] for s, i in idx.items()}
        turning = self._train_turning(idx["train"]) if self.turning_balance > 0 else None
        if self.mirror_stats is not None:  # train.augment.mirror: every train window also mirrored left <-> right
            from walkvae.features.mirror import mirror_normalised
            from walkvae.features.normalize import Normalizer

            stats = Normalizer.load(self.mirror_stats)
            mirrored = mirror_normalised(arrays["train"], stats.mean, stats.std)
            arrays["train"] = np.concatenate([arrays["train"], mirrored])
            turning = None if turning is None else np.concatenate([turning, -turning])
            self.summary["mirrored"] = int(len(idx["train"]))
        if turning is not None:
            self.train_weights = balancing_weights(turning, self.turning_bins, self.turning_balance)
            self.summary["turning_balance_max_weight"] = round(float(self.train_weights.max()), 3)
        self.data = {s: torch.from_numpy(np.ascontiguousarray(a)) for s, a in arrays.items()}
        self.summary.update({f"n_{s}": int(len(a)) for s, a in arrays.items()})

    def _train_turning(self, rows: np.ndarray) -> np.ndarray:
        with np.load(self.windows, allow_pickle=False) as npz:
            if "turning_deg" not in npz.files:
                raise WindowsFileError(f"{self.windows}: no 'turning_deg' array, which "
                                       "train.data.turning_balance needs (re-run the features stage)")
            return npz["turning_deg"][rows].astype(np.float64)

    def _loader(self, split: str, shuffle: bool) -> DataLoader:
        ds = TensorDataset(self.data[split])
        sampler = None
        if shuffle and self.train_weights is not None:
            sampler = EpochWeightedSampler(self.train_weights, self.seed, self._trainer_epoch)
        elif shuffle:
            sampler = EpochShuffleSampler(len(ds), self.seed, self._trainer_epoch)
        return DataLoader(ds, batch_size=self.batch_size, sampler=sampler, num_workers=self.num_workers,
                          persistent_workers=self.num_workers > 0)

    def _trainer_epoch(self) -> int | None:
        trainer = getattr(self, "trainer", None)
        return None if trainer is None else int(trainer.current_epoch)

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", shuffle=False)

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", shuffle=False)
