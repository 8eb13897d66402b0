"""The retarget stage's figure: one retargeted clip per source as stick figures, side by side."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from walkvae.io import read_motions
from walkvae.motion.bvh import read_bvh
from walkvae.motion.fk import global_positions
from walkvae.motion.resample import resample
from walkvae.motion.retarget import CommonSkeleton, RetargetSettings, RigCache, retarget
from walkvae.motion.stickfig import retarget_figure

Panel = tuple[str, object, float]  # title, global positions [F, 21, 3], fps


def extra_panel(source: str, spec: Mapping, common: CommonSkeleton, rigs: RigCache, settings, fps: float) -> Panel:
    """A panel for a source the run leaves out: one BVH file (``spec``: file, rig, unit_scale,
    skip_frames), resampled to ``fps`` and retargeted."""
    motion = read_bvh(spec["file"], float(spec["unit_scale"])).frames(int(spec.get("skip_frames", 0)))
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
    panels = store_panels(out_dir, sources, plot.get("clips") or {})
    for name, spec in (plot.get("extra") or {}).items():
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
