"""Reading the normalised windows file (``data/normalize/windows.npz``) for analysis."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np


def load_windows(path: str | Path, keys: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """The arrays ``keys`` (all when ``None``) of a windows npz, with errors naming the file and key."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: windows file not found (run the normalize stage: dvc repro normalize)")
    with np.load(path, allow_pickle=False) as data:
        names = list(data.keys()) if keys is None else list(keys)
        missing = [k for k in names if k not in data]
        if missing:
            raise KeyError(f"{path}: missing array(s) {missing} (has {sorted(data.keys())})")
        out = {k: data[k] for k in names}
    if "X" in out and out["X"].ndim != 3:
        raise ValueError(f"{path}: X must be [N, T, D], got shape {out['X'].shape}")
    n = {k: len(v) for k, v in out.items() if np.ndim(v) > 0}
    if len(set(n.values())) > 1:
        raise ValueError(f"{path}: arrays differ in length: {n}")
    return out


def split_rows(windows: dict[str, np.ndarray], split: str, path: str | Path = "windows") -> np.ndarray:
    """Indices of the windows in ``split``; an error naming the splits present when there are none."""
    if "split" not in windows:
        raise KeyError(f"{path}: no 'split' array")
    rows = np.flatnonzero(windows["split"].astype(str) == split)
    if len(rows) == 0:
        present = sorted(set(windows["split"].astype(str).tolist()))
        raise ValueError(f"{path}: no windows in split {split!r} (splits present: {present})")
    return rows
