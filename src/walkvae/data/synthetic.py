"""Synthetic normalised windows in the ``data/normalize/windows.npz`` layout (tests, benchmarks).

Each clip is a sum of per-channel sinusoids whose amplitude, frequency and phase depend on a few
hidden factors, so an autoencoder has structure to learn; values are roughly unit-variance.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from walkvae.files import write_npz


def synthetic_windows(n: int = 256, n_frames: int = 61, n_channels: int = 66, seed: int = 0,
                      val_fraction: float = 0.15, test_fraction: float = 0.1) -> dict[str, np.ndarray]:
    """``X [n, T, D]`` float32 plus ``split``, minimal meta arrays (``clip``, ``subject``, ``source``, ``start``)
    and ``turning_deg`` (the hidden turning factor, ±60 deg/s)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) / 60.0
    factors = rng.uniform(-1, 1, size=(n, 3))  # "step length", "turning", "phase"
    freq = 1.0 + 0.3 * factors[:, :1]  # Hz
    ch = np.arange(n_channels)
    amp = 1.0 + 0.5 * np.sin(ch[None, :] * 0.7 + factors[:, 1:2] * 2.0)
    phase = ch[None, :] * 0.35 + np.pi * factors[:, 2:3]
    X = amp[:, None, :] * np.sin(2 * np.pi * freq[:, :, None] * t[None, :, None] + phase[:, None, :])
    X += 0.05 * rng.standard_normal(X.shape)
    u = rng.uniform(size=n)
    split = np.where(u < test_fraction, "test", np.where(u < test_fraction + val_fraction, "val", "train"))
    return {
        "X": X.astype(np.float32),
        "split": split.astype("U5"),
        "clip": np.array([f"syn_{i // 8:04d}" for i in range(n)]),
        "subject": np.array([f"s{i % 5}" for i in range(n)]),
        "source": np.full(n, "synthetic"),
        "start": (np.arange(n) % 8 * 15).astype(np.int64),
        "turning_deg": (60.0 * factors[:, 1]).astype(np.float32),
    }


def write_synthetic(directory: str | Path, n: int = 256, seed: int = 0) -> tuple[Path, Path]:
    """Write ``windows.npz`` and ``stats.npz`` (mean 0, std 1 per channel) into ``directory``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    d = synthetic_windows(n, seed=seed)
    windows, stats = directory / "windows.npz", directory / "stats.npz"
    write_npz(windows, d)
    write_npz(stats, {"mean": np.zeros(66, np.float32), "std": np.ones(66, np.float32)})
    return windows, stats
