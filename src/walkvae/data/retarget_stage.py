"""The retarget stage: every clip of each source's resampled clip store onto the common skeleton, its
report, and its figure (one retargeted clip per source as stick figures, side by side).

The retargeting itself is :mod:`walkvae.motion.retarget` (pure: motions in, motions out); this module
streams the clip stores and writes the stage's outputs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from walkvae.data.ingest import drop_tpose
from walkvae.io import read_motions, write_motions
from walkvae.motion.bvh import BVHError, read_bvh
from walkvae.motion.fk import global_positions
from walkvae.motion.resample import resample
from walkvae.motion.retarget import CommonSkeleton, RetargetError, RetargetSettings, RigCache, retarget, retarget_trace
from walkvae.motion.rig_check import CheckSettings, ClipCheck, check_trace
from walkvae.motion.stickfig import retarget_figure
from walkvae.sections import strict_section


def retarget_store(
    in_path: str | Path,
    out_path: str | Path,
    source: str,
    default_rig: str,
    rig_cache: RigCache,
    settings: RetargetSettings,
    checks: CheckSettings,
) -> list[dict]:
    """Retarget every clip of a clip store into ``out_path`` (streamed clip by clip).

    A clip's rig is its meta ``rig`` or ``default_rig``. A clip that cannot be retargeted is left out
    of the output and reported with its error; the others go on. Each retargeted clip is also checked
    for an implausible rig map (``walkvae.motion.rig_check``, thresholds ``checks``: a
    :class:`~walkvae.motion.rig_check.CheckSettings`). Returns one entry per clip:
    ``{source, clip, rig, status: ok|failed, error?, **report, checks?, warnings?}``.
    """
    entries: list[dict] = []

    def items():
        for name, motion, meta in read_motions(in_path):
            rig_name = str(meta.get("rig") or default_rig)
            entry = {"source": source, "clip": name, "rig": rig_name, "subject": meta.get("subject")}
            try:
                trace = retarget_trace(motion, rig_cache.get(rig_name), rig_cache.common, settings, clip=name)
            except (RetargetError, KeyError, ValueError) as err:
                entries.append({**entry, "status": "failed", "error": f"{source}/{name}: {err}"})
                continue
            check = check_trace(trace, rig_cache.common, checks)
            entries.append({**entry, "status": "ok", **trace.report, "checks": check.figures,
                            "warnings": check.warnings})  # fmt: skip
            yield name, trace.motion, {**meta, "retarget": trace.report}

    write_motions(out_path, items(), meta={"source": source, "stage": "retarget"})
    return entries


def summarize(entries: list[dict]) -> dict:
    """Per source: clip counts and the mean / max of the per-clip residual figures."""
    summary: dict[str, dict] = {}
    for source in dict.fromkeys(e["source"] for e in entries):
        ok = [e for e in entries if e["source"] == source and e["status"] == "ok"]
        row = {"clips": sum(e["source"] == source for e in entries), "ok": len(ok)}
        row["failed"] = row["clips"] - row["ok"]
        row["warned"] = sum(bool(e.get("warnings")) for e in ok)
        for key in ("feet_residual", "hands_residual", "contact_toe_height"):
            means = [e[f"{key}_mean_m"] for e in ok if np.isfinite(e[f"{key}_mean_m"])]
            maxes = [e[f"{key}_max_m"] for e in ok if np.isfinite(e[f"{key}_max_m"])]
            row[f"{key}_mean_m"] = float(np.mean(means)) if means else None
            row[f"{key}_max_m"] = float(np.max(maxes)) if maxes else None
        for key in ("sliding_mps", "source_sliding_mps", "scale", "root_drop_max_m"):
            vals = [e[key] for e in ok if np.isfinite(e[key])]
            row[f"{key}_mean"] = float(np.mean(vals)) if vals else None
        summary[source] = row
    return summary


def check_files(paths, source, rig, common: CommonSkeleton, retarget_settings, tpose, fps: float,
                settings: CheckSettings) -> list[ClipCheck]:  # fmt: skip
    """Read, drop the T-pose, resample and retarget each BVH file of ``paths`` as the pipeline does
    (``source``: a :class:`walkvae.data.ingest.Source` for the unit scale, fps and T-pose handling),
    then check it. A file that cannot be read or retargeted gives a warning with the error."""
    out = []
    for path in paths:
        try:
            motion = read_bvh(path, source.unit_scale, fps=source.fps)
            motion = resample(drop_tpose(motion, source, tpose)[0], fps)
            trace = retarget_trace(motion, rig, common, retarget_settings, clip=path.stem)
        except (BVHError, RetargetError, KeyError, ValueError) as err:
            out.append(ClipCheck(path.stem, 0, None, [f"retarget failed: {err}"]))
            continue
        check = check_trace(trace, common, settings)
        out.append(ClipCheck(path.stem, check.frames, check.figures, check.warnings))
    return out


# ------------------------------------------------------------------------------------------------ figure

Panel = tuple[str, object, float]  # title, global positions [F, 21, 3], fps
#: ``retarget.plot.extra.<source>``: a BVH file, its rig and unit scale, and how many leading frames to drop
#: (none unless the entry says so, e.g. 1 for a T-pose frame).
EXTRA_KEYS, EXTRA_OPTIONAL = ("file", "rig", "unit_scale"), {"skip_frames": 0}


def extra_panel(source: str, spec: Mapping, common: CommonSkeleton, rigs: RigCache, settings, fps: float) -> Panel:
    """A panel for a source the run leaves out: one BVH file (``spec``: file, rig, unit_scale,
    skip_frames), resampled to ``fps`` and retargeted."""
    spec = strict_section(spec, EXTRA_KEYS, f"retarget.plot.extra.{source}", EXTRA_OPTIONAL)
    motion = read_bvh(spec["file"], float(spec["unit_scale"])).frames(int(spec["skip_frames"]))
    motion, _ = retarget(resample(motion, fps), rigs.get(spec["rig"]), common, settings, Path(spec["file"]).stem)
    return (
        f"{source}: {Path(spec['file']).stem} (retargeted, BVH outside this run's data)",
        global_positions(motion),
        motion.fps,
    )


def store_panels(out_dir: Path, sources: Sequence[str], preferred: Mapping[str, str]) -> list[Panel]:
    """One retargeted clip per source store in ``out_dir``: the preferred one if present, else the first."""
    panels = []
    for source in sources:
        path = out_dir / f"{source}.npz"
        if not path.exists():
            continue
        chosen = None
        for name, motion, _ in read_motions(path):
            if chosen is None or name == preferred.get(source):
                chosen = (name, motion)
            if name == preferred.get(source):
                break
        if chosen is not None:
            panels.append((f"{source}: {chosen[0]} (retargeted)", global_positions(chosen[1]), chosen[1].fps))
    return panels


def write_figure(
    plot: Mapping,
    out_dir: Path,
    sources: Sequence[str],
    common: CommonSkeleton,
    rigs: RigCache,
    settings: RetargetSettings,
    fps: float,
) -> int:
    """Draw the figure of config ``retarget.plot`` (out, clips, extra, frames, seconds) atomically; the
    number of panels. An ``extra`` source whose BVH is absent raises FileNotFoundError: leaving it out
    would make the figure depend on which files a machine has instead of on the stage's deps and params."""
    plot = strict_section(plot, ("out", "clips", "extra", "frames", "seconds"), "retarget.plot")
    panels = store_panels(out_dir, sources, plot["clips"] or {})
    for name, spec in (plot["extra"] or {}).items():
        if name in sources:
            continue
        if not Path(spec["file"]).is_file():
            raise FileNotFoundError(f"retarget.plot.extra.{name}.file: {spec['file']} not found "
                                    "(provide the file or drop the entry)")
        panels.append(extra_panel(name, spec, common, rigs, settings, fps))
    if panels:
        names, parents = common.skeleton.names, common.skeleton.parents
        retarget_figure(panels, names, parents, int(plot["frames"]), float(plot["seconds"]), plot["out"])
    return len(panels)
