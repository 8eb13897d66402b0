"""Benchmark: clips/s and frames/s of retarget + features on the walking clips of ../shared/mocap.

For every walking clip of the CMU (INDEX.tsv categories of conf/data/cmu.yaml) and Bandai (glob of
conf/data/bandai.yaml) sources: read the BVH, drop a T-pose first frame, resample to 60 fps (untimed
preparation), then time ``walkvae.motion.retarget.retarget`` onto the common skeleton and the features
(global positions, body-local features, gait factors, windows). Without a usable retarget, only the
CMU clips are featurised straight from their FK positions (the 21 joints picked by name) and the output
says so. One run, figures printed; no assertions.

    .venv/bin/python bench/features.py [--limit N]
"""

from __future__ import annotations

import argparse
import csv
import fnmatch
import resource
import time
from pathlib import Path

from walkvae.config import PROJECT_ROOT, compose
from walkvae.features.windows import ClipInput, ClipSkipped, FeatureConfig, WindowSet, clip_windows
from walkvae.motion.bvh import read_bvh
from walkvae.motion.fk import global_positions
from walkvae.motion.resample import resample


def _cmu_files(src: dict) -> list[tuple[Path, str, bool]]:
    root = PROJECT_ROOT / src["root"]
    with open(PROJECT_ROOT / src["index"]) as fh:
        rows = [r for r in csv.DictReader(fh, delimiter="\t") if r["category"] in set(src["categories"])]
    return [(root / r["file"], r["subject"], r["origin"].startswith("cgspeed")) for r in rows]


def _glob_files(src: dict) -> list[tuple[Path, str, bool]]:
    root = PROJECT_ROOT / src["root"]
    return [(p, p.stem, False) for p in sorted(root.iterdir()) if fnmatch.fnmatch(p.name, src["glob"])]


def _retargeter(params: dict):
    """``(source rig name) -> callable(motion, clip) -> Motion`` or ``None`` with the reason."""
    try:
        from walkvae.motion import retarget as rt

        common = rt.common_skeleton(params["skeleton"])
        settings = rt.RetargetSettings.from_config(params["retarget"])
        rigs = params.get("retarget", {}).get("rigs")
        cache: dict = {}

        def run(rig_name: str, motion, clip: str):
            if rig_name not in cache:
                cache[rig_name] = rt.load_rig(rig_name, common, rigs)
            return rt.retarget(motion, cache[rig_name], common, settings, clip)[0]

        return run, ""
    except Exception as exc:  # noqa: BLE001 - the bench reports whatever keeps retarget from running
        return None, f"{type(exc).__name__}: {exc}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--limit", type=int, default=0, help="at most this many clips per source (0 = all)")
    args = parser.parse_args()
    params = compose(["data=cmu_bandai"])
    cfg = FeatureConfig.from_config(params["features"])
    retarget, why = _retargeter(params)
    sources = params["data"]["sources"]
    if retarget is None:
        print(f"retarget unavailable ({why}): timing features alone, CMU FK positions (21 joints by name)")
        sources = {k: v for k, v in sources.items() if k == "cmu"}

    totals = {"clips": 0, "frames": 0, "windows": 0, "retarget_s": 0.0, "features_s": 0.0, "skipped": 0}
    for name, src in sources.items():
        files = _cmu_files(src) if src.get("index") else _glob_files(src)
        files = files[: args.limit] if args.limit else files
        stats = {"clips": 0, "frames": 0, "windows": 0, "retarget_s": 0.0, "features_s": 0.0, "skipped": 0}
        for path, subject, tpose in files:
            motion = read_bvh(path, unit_scale=float(src["unit_scale"]))
            motion = resample(motion.frames(1) if tpose else motion, cfg.fps)
            t0 = time.perf_counter()
            if retarget is not None:
                try:
                    motion = retarget(src["rig"], motion, path.stem)
                except ValueError as exc:
                    print(f"  {name}/{path.stem}: retarget failed: {exc}")
                    stats["skipped"] += 1
                    continue
            t1 = time.perf_counter()
            item = ClipInput(name, path.stem, subject, global_positions(motion), motion.fps, motion.skeleton.names)
            windows = WindowSet(cfg.length)
            try:
                X, starts, factors = clip_windows(item, cfg)
                windows.add(item, "train", X, starts, factors)
            except ClipSkipped:
                stats["skipped"] += 1
            t2 = time.perf_counter()
            stats["clips"] += 1
            stats["frames"] += motion.num_frames
            stats["windows"] += len(windows)
            stats["retarget_s"] += t1 - t0
            stats["features_s"] += t2 - t1
        _report(name, stats, retarget is not None)
        for key in totals:
            totals[key] += stats[key]
    _report("all", totals, retarget is not None)
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


def _report(name: str, s: dict, with_retarget: bool) -> None:
    total = s["retarget_s"] + s["features_s"]
    if not s["clips"]:
        print(f"{name}: no clips")
        return
    line = (
        f"{name}: {s['clips']} clips, {s['frames']} frames at 60 fps, {s['windows']} windows, {s['skipped']} skipped | "
        f"features {s['clips'] / s['features_s']:.1f} clips/s {s['frames'] / s['features_s']:.0f} frames/s"
    )
    if with_retarget:
        line += (
            f" | retarget {s['clips'] / s['retarget_s']:.1f} clips/s {s['frames'] / s['retarget_s']:.0f} frames/s"
            f" | retarget + features {s['clips'] / total:.1f} clips/s {s['frames'] / total:.0f} frames/s"
            f" (features {100 * s['features_s'] / total:.0f}% of the time)"
        )
    print(line)


if __name__ == "__main__":
    main()
