"""DVC stage features: retargeted clips → body-local 66-dof windows with gait factors and subject splits.

Reads ``<features.in_dir>/<source>.npz`` for every source in ``data.sources``, writes
``<features.out_dir>/windows.npz`` and ``manifest.json`` (every clip: windows or why it was skipped,
including the clips the retarget stage left out, from ``retarget.report``; plus counts per split and the
factor ranges).
"""

from __future__ import annotations

import itertools
import json
import resource
import sys
from collections.abc import Mapping
from pathlib import Path

from walkvae.config import section
from walkvae.features.windows import FeatureConfig, build_windows, retarget_left_out, store_clips, summarize
from walkvae.files import atomic_write_json, write_npz


def main(params: Mapping) -> int:
    cfg = section(params, "features")
    sources = list(section(params, "data.sources"))
    in_dir, out_dir = Path(cfg["in_dir"]), Path(cfg["out_dir"])
    clips = itertools.chain.from_iterable(store_clips(in_dir / f"{s}.npz", s) for s in sources)
    arrays, manifest = build_windows(clips, FeatureConfig.from_config(cfg))
    report = Path(str((params.get("retarget") or {}).get("report") or ""))
    if report.name and report.is_file():
        manifest += retarget_left_out(json.loads(report.read_text()), sources)
    write_npz(out_dir / "windows.npz", arrays)
    summary = summarize(arrays, manifest)
    atomic_write_json(out_dir / "manifest.json", {"sources": sources, "summary": summary, "clips": manifest})
    peak_rss_mb = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)  # printed, never hashed
    per_split = ", ".join(f"{k} {v}" for k, v in summary["windows_per_split"].items())
    print(
        f"features: {summary['windows']} windows ({per_split}) from {summary['clips']} clips, "
        f"{summary['clips_skipped']} skipped → {out_dir}; peak RSS {peak_rss_mb} MB"
    )
    for entry in manifest:
        if entry["status"] != "ok":
            print(f"features: skipped {entry['reason']}", file=sys.stderr)
    return 0

