"""Per-channel normalisation of feature windows: one small artifact that training, evaluation and synthesis load.

``Normalizer.fit`` takes windows ``[N, T, C]`` (or frames ``[N, C]``) of the training split only and
stores the per-channel mean and standard deviation over every frame, the std floored at ``std_floor`` so
channels that never move (the root's local x and z are always 0) neither divide by zero nor blow up
noise. ``apply`` maps to ``(x - mean) / std``, ``invert`` back to ``x * std + mean``, both computed in
float64 and returned in the input's dtype; ``invert(apply(x))`` equals ``x`` to float rounding.
``save`` / ``load`` use one plain npz with ``mean [C]``, ``std [C]`` (float32), ``std_floor`` and
``count`` (frames fitted).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from walkvae.files import write_npz


@dataclass(frozen=True)
class Normalizer:
    """Per-channel ``mean [C]`` and ``std [C]`` (already floored)."""

    mean: np.ndarray
    std: np.ndarray
    std_floor: float = 1e-3
    count: int = 0

    def __post_init__(self):
        mean = np.asarray(self.mean, dtype=np.float32).reshape(-1)
        std = np.asarray(self.std, dtype=np.float32).reshape(-1)
        if mean.shape != std.shape:
            raise ValueError(f"Normalizer: mean {mean.shape} and std {std.shape} differ in shape")
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(std)) and np.all(std > 0)):
            raise ValueError("Normalizer: mean and std must be finite and std positive")
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "std", std)

    @property
    def channels(self) -> int:
        return len(self.mean)

    @classmethod
    def fit(cls, x: np.ndarray, std_floor: float = 1e-3) -> Normalizer:
        """Statistics of ``x [..., C]`` over every leading axis (windows and frames)."""
        x = np.asarray(x)
        if x.ndim < 2 or x.shape[0] == 0:
            raise ValueError(f"Normalizer.fit: need at least one frame of [..., C] data, got shape {x.shape}")
        if std_floor <= 0:
            raise ValueError(f"Normalizer.fit: std_floor must be positive, got {std_floor}")
        flat = x.reshape(-1, x.shape[-1]).astype(np.float64)
        if not np.all(np.isfinite(flat)):
            raise ValueError("Normalizer.fit: data contains NaN or inf")
        mean = flat.mean(axis=0)
        std = np.maximum(flat.std(axis=0), std_floor)
        return cls(mean=mean, std=std, std_floor=float(std_floor), count=len(flat))

    def _check(self, x: np.ndarray, what: str) -> np.ndarray:
        x = np.asarray(x)
        if x.shape[-1] != self.channels:
            raise ValueError(f"Normalizer.{what}: last axis has {x.shape[-1]} channels, the statistics {self.channels}")
        return x

    def apply(self, x: np.ndarray) -> np.ndarray:
        """``(x - mean) / std`` over the last axis ``[..., C]``."""
        x = self._check(x, "apply")
        out = (x.astype(np.float64) - self.mean) / self.std.astype(np.float64)
        return out.astype(x.dtype if np.issubdtype(x.dtype, np.floating) else np.float64)

    def invert(self, z: np.ndarray) -> np.ndarray:
        """``z * std + mean`` over the last axis ``[..., C]``."""
        z = self._check(z, "invert")
        out = z.astype(np.float64) * self.std + self.mean.astype(np.float64)
        return out.astype(z.dtype if np.issubdtype(z.dtype, np.floating) else np.float64)

    def save(self, path: str | os.PathLike) -> None:
        write_npz(path, {"mean": self.mean, "std": self.std, "std_floor": np.float64(self.std_floor),
                         "count": np.int64(self.count)})

    @classmethod
    def load(cls, path: str | os.PathLike) -> Normalizer:
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"normalisation statistics {path} do not exist (run `dvc repro normalize`)")
        with np.load(path, allow_pickle=False) as data:
            missing = {"mean", "std"} - set(data.files)
            if missing:
                raise KeyError(f"{path}: missing array(s) {sorted(missing)}")
            floor = float(data["std_floor"]) if "std_floor" in data.files else 0.0
            count = int(data["count"]) if "count" in data.files else 0
            return cls(mean=data["mean"], std=data["std"], std_floor=floor or 1e-3, count=count)


def normalize_windows(windows: dict[str, np.ndarray], split: str, std_floor: float) -> tuple[Normalizer, dict]:
    """Fit on the windows of ``split`` and return the normaliser and the windows with ``X`` normalised."""
    mask = windows["split"] == split
    if not mask.any():
        raise ValueError(
            f"no windows in split {split!r} to fit the normalisation on (splits: {sorted(set(windows['split']))})"
        )
    norm = Normalizer.fit(windows["X"][mask], std_floor=std_floor)
    return norm, {**windows, "X": norm.apply(windows["X"])}
