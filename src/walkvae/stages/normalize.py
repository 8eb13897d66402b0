"""DVC stage normalize: per-channel mean/std of the training windows → stats.npz + normalised windows.npz."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from walkvae.config import section
from walkvae.features.normalize import normalize_windows
from walkvae.files import write_npz


def main(params: Mapping) -> int:
    cfg = section(params, "features.normalize")
    in_path, out_dir = Path(cfg["in_path"]), Path(cfg["out_dir"])
    if not in_path.exists():
        raise FileNotFoundError(f"{in_path} missing (run `dvc repro features`)")
    with np.load(in_path, allow_pickle=False) as data:
        windows = {k: data[k] for k in data.files}
    norm, normalised = normalize_windows(windows, cfg["fit_split"], float(cfg["std_floor"]))
    norm.save(out_dir / "stats.npz")
    write_npz(out_dir / "windows.npz", normalised)
    floored = int(np.sum(norm.std <= norm.std_floor))
    print(
        f"normalize: fitted on {norm.count} {cfg['fit_split']} frames, {norm.channels} channels "
        f"({floored} at the std floor {norm.std_floor:g}); {len(normalised['X'])} windows → {out_dir}"
    )
    return 0

