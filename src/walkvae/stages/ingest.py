"""DVC stage ingest: every source in ``data.sources`` → ``<ingest.out_dir>/<source>.npz`` + manifest.

Each unreadable file gets one line on stderr (``file:line: what is wrong``) and a ``skipped`` entry in
the manifest; the stage exits non-zero only when no clip at all could be read.
"""

from __future__ import annotations

import resource
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TextIO

from walkvae.config import section
from walkvae.data.ingest import (
    Source,
    TposeSettings,
    bvh_limits,
    check_source_limits,
    ingest_source,
    sources_from_params,
    tpose_settings,
)
from walkvae.files import atomic_write_json
from walkvae.motion.bvh import DEFAULT_LIMITS, BVHLimits
from walkvae.motion.retarget import RigCache, check_source_rigs, common_skeleton


def check_rigs(params: Mapping) -> None:
    """Every source names a rig that loads (the retarget stage needs it): checked before reading a file
    (params without a retarget stage have nothing to check)."""
    if "retarget" not in params or "skeleton" not in params:
        return
    retarget = section(params, "retarget")
    common = common_skeleton(section(params, "skeleton"))
    rigs = RigCache(common, retarget.get("rigs"), Path(retarget["rig_dir"]))
    check_source_rigs(section(params, "data.sources"), rigs)


def ingest(sources: list[Source], out_dir: Path, manifest_path: Path, settings: TposeSettings,
           log: TextIO | None = None, progress: Callable[[str], None] | None = None,
           limits: BVHLimits = DEFAULT_LIMITS) -> dict:
    """Ingest every source into ``out_dir/<source>.npz`` and write the manifest; returns it."""
    for source in sources:  # every config error before any file is read
        check_source_limits(source, limits)
    manifest = {"sources": {}}
    for source in sources:
        if progress:
            progress(source.name)
        out_path = Path(out_dir) / f"{source.name}.npz"
        manifest["sources"][source.name] = ingest_source(source, out_path, settings, log, limits=limits)
    totals = {k: sum(s["counts"][k] for s in manifest["sources"].values()) for k in ("ok", "skipped", "excluded")}
    manifest["totals"] = totals
    atomic_write_json(manifest_path, manifest)
    return manifest


def main(params: Mapping) -> int:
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

