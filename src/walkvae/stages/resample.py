"""DVC stage resample: ``<ingest.out_dir>/<source>.npz`` → ``<resample.out_dir>/<source>.npz`` at
``resample.fps``, for every source in ``data.sources``: every clip of an ingested clip store brought to
one frame rate.

Joint rotations are slerped and translations interpolated linearly (:func:`walkvae.motion.resample`);
clips stream one at a time and keep their metadata (``fps`` and ``frames`` become the new ones, the
file's own rate is kept as ``source_fps``).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from pathlib import Path

from walkvae.config import section
from walkvae.io import ClipReader, read_motions, write_motions
from walkvae.motion.resample import resample
from walkvae.motion.skeleton import Motion

STORE_KEYS = ("fps", "frames", "skeleton_key")  # rewritten by the clip store ("source" stays the source name)


def resample_clips(clips: Iterator[tuple[str, Motion, dict]], fps: float,
                   summary: dict | None = None) -> Iterator[tuple[str, Motion, dict]]:
    """``(name, motion, meta)`` at ``fps``; counts clips and frames into ``summary`` if given."""
    for name, motion, meta in clips:
        out = resample(motion, fps)
        meta = {k: v for k, v in meta.items() if k not in STORE_KEYS}
        meta.setdefault("source_fps", motion.fps)
        meta["source_frames"] = motion.num_frames
        if summary is not None:
            summary["clips"] = summary.get("clips", 0) + 1
            summary["frames_in"] = summary.get("frames_in", 0) + motion.num_frames
            summary["frames_out"] = summary.get("frames_out", 0) + out.num_frames
        yield name, out, meta


def resample_store(in_path: str | Path, out_path: str | Path, fps: float) -> dict:
    """Resample every clip of ``in_path`` into ``out_path`` (atomic); returns clip/frame counts."""
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"resample.fps must be a finite positive number, got {fps}")
    summary = {"clips": 0, "frames_in": 0, "frames_out": 0, "fps": float(fps)}
    with ClipReader(in_path) as store:
        store_meta = dict(store.meta)
    store_meta = {k: v for k, v in store_meta.items() if k not in ("skeleton", "skeletons")}
    store_meta["fps"] = float(fps)
    write_motions(out_path, resample_clips(read_motions(in_path), fps, summary), meta=store_meta)
    return summary


def main(params: Mapping) -> int:
    cfg = section(params, "resample")
    in_dir, out_dir = Path(section(params, "ingest.out_dir")), Path(cfg["out_dir"])
    for name in section(params, "data.sources"):
        s = resample_store(in_dir / f"{name}.npz", out_dir / f"{name}.npz", float(cfg["fps"]))
        print(f"resample {name}: {s['clips']} clips, {s['frames_in']} → {s['frames_out']} frames at {s['fps']:g} fps "
              f"→ {out_dir / (name + '.npz')}")
    return 0
