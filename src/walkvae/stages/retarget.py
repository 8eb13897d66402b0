"""DVC stage retarget: every clip of each source's resampled clip store onto the common skeleton, its
report, and its figure (one retargeted clip per source as stick figures, side by side).

Reads ``<retarget.in_dir>/<source>.npz`` for every source in ``data.sources`` (rig named by
``data.sources.<source>.rig``), writes ``<retarget.out_dir>/<source>.npz`` (common-skeleton Motions,
clip meta + ``retarget`` residuals), ``<retarget.report>`` (every clip: ok with its residuals, the rig
checks' figures and warnings (``retarget.checks``), or failed and why; a summary per source) and the
figure ``<retarget.plot.out>``. Each warning is also a line on stderr.

The retargeting itself is :mod:`walkvae.motion.retarget` (pure: motions in, motions out); this module
streams the clip stores and writes the stage's outputs.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from walkvae.config import section
from walkvae.data.ingest import drop_tpose
from walkvae.files import atomic_write_json
from walkvae.io import read_motions, write_motions
from walkvae.motion.bvh import BVHError, read_bvh
from walkvae.motion.fk import global_positions
from walkvae.motion.resample import resample
from walkvae.motion.retarget import (
    CommonSkeleton,
    RetargetError,
    RetargetSettings,
    RigCache,
    check_source_rigs,
    common_skeleton,
    retarget,
    retarget_trace,
)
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


# ------------------------------------------------------------------------------------------------ stage

def _mm(value) -> str:
    return "n/a" if value is None else f"{1000 * value:.1f}"


def main(params: Mapping) -> int:
    cfg = section(params, "retarget")
    sources = section(params, "data.sources")
    common = common_skeleton(section(params, "skeleton"))
    settings = RetargetSettings.from_config(cfg)
    rigs = RigCache(common, cfg["rigs"], Path(cfg["rig_dir"]))
    checks = CheckSettings.from_config(cfg["checks"])  # ParamsError or ValueError: one line, exit 2 (run_stage also=)
    check_source_rigs(sources, rigs)  # RetargetError: one line, exit 2 (run_stage)
    in_dir, out_dir = Path(cfg["in_dir"]), Path(cfg["out_dir"])
    entries = []
    for source, source_cfg in sources.items():
        entries += retarget_store(
            in_dir / f"{source}.npz", out_dir / f"{source}.npz", source, source_cfg["rig"], rigs, settings, checks
        )
    summary = summarize(entries)
    atomic_write_json(cfg["report"], {"sources": list(sources), "summary": summary, "clips": entries})
    write_figure(cfg["plot"], out_dir, list(sources), common, rigs, settings, float(section(params, "resample.fps")))
    for source, row in summary.items():
        figures = ", ".join(
            f"{key} mean {_mm(row[key + '_mean_m'])} max {_mm(row[key + '_max_m'])} mm"
            for key in ("feet_residual", "hands_residual", "contact_toe_height")
        )
        warned = f"; rig check warnings in {row['warned']} clip(s)" if row["warned"] else ""
        print(f"retarget {source}: {row['ok']}/{row['clips']} clips; {figures}{warned}")
    for e in entries:
        if e["status"] != "ok":
            print(f"retarget: failed {e['error']}", file=sys.stderr)
        for warning in e.get("warnings") or ():
            print(f"retarget: warning {e['source']}/{e['clip']}: {warning}", file=sys.stderr)
    empty = [source for source, row in summary.items() if row["ok"] == 0]
    for source in empty:
        print(f"retarget: source {source!r}: all {summary[source]['clips']} clip(s) failed (see {cfg['report']})",
              file=sys.stderr)
    return 1 if empty else 0

