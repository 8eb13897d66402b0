"""DVC stage resample: ``<ingest.out_dir>/<source>.npz`` → ``<resample.out_dir>/<source>.npz`` at
``resample.fps`` (slerp of joint rotations, linear translations), for every source in ``data.sources``."""

from __future__ import annotations

from pathlib import Path

from walkvae.config import load_params, section
from walkvae.data.resample_stage import resample_store
from walkvae.errors import run_stage


def main() -> int:
    params = load_params()
    cfg = section(params, "resample")
    in_dir, out_dir = Path(section(params, "ingest.out_dir")), Path(cfg["out_dir"])
    for name in section(params, "data.sources"):
        s = resample_store(in_dir / f"{name}.npz", out_dir / f"{name}.npz", float(cfg["fps"]))
        print(f"resample {name}: {s['clips']} clips, {s['frames_in']} → {s['frames_out']} frames at {s['fps']:g} fps "
              f"→ {out_dir / (name + '.npz')}")
    return 0


if __name__ == "__main__":
    run_stage(main)
