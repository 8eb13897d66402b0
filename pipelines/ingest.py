"""DVC stage ingest: every source in ``data.sources`` → ``<ingest.out_dir>/<source>.npz`` + manifest.

Each unreadable file gets one line on stderr (``file:line: what is wrong``) and a ``skipped`` entry in
the manifest; the stage exits non-zero only when no clip at all could be read.
"""

from __future__ import annotations

import resource
import sys
from pathlib import Path

from walkvae.config import load_params, section
from walkvae.data.ingest import bvh_limits, ingest, sources_from_params, tpose_settings
from walkvae.errors import run_stage
from walkvae.motion.retarget import RigCache, check_source_rigs, common_skeleton


def check_rigs(params: dict) -> None:
    """Every source names a rig that loads (the retarget stage needs it): checked before reading a file
    (params without a retarget stage have nothing to check)."""
    if "retarget" not in params or "skeleton" not in params:
        return
    retarget = section(params, "retarget")
    common = common_skeleton(section(params, "skeleton"))
    rigs = RigCache(common, retarget.get("rigs"), Path(retarget["rig_dir"]))
    check_source_rigs(section(params, "data.sources"), rigs)


def main() -> int:
    params = load_params()
    cfg = section(params, "ingest")
    sources = sources_from_params(params)  # a bad source or rig: SourceConfigError / RetargetError
    check_rigs(params)
    manifest = ingest(sources, Path(cfg["out_dir"]), Path(cfg["manifest"]), tpose_settings(cfg),
                      limits=bvh_limits(cfg))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    for name, s in manifest["sources"].items():
        c = s["counts"]
        print(f"ingest {name}: {c['ok']} ok, {c['skipped']} skipped, {c['excluded']} excluded; "
              f"{s['frames']} frames ({s['seconds']:.0f} s) → {s['store']}")
    print(f"ingest: manifest {cfg['manifest']}; peak RSS {peak:.0f} MB")
    if manifest["totals"]["ok"] == 0:
        print("ingest: no clip could be read from any source", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    run_stage(main)
