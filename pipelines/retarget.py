"""DVC stage retarget: resampled clips of any rig → the common 21-joint skeleton.

Reads ``<retarget.in_dir>/<source>.npz`` for every source in ``data.sources`` (rig named by
``data.sources.<source>.rig``), writes ``<retarget.out_dir>/<source>.npz`` (common-skeleton Motions,
clip meta + ``retarget`` residuals), ``<retarget.report>`` (every clip: ok with its residuals, or failed
and why; a summary per source) and the figure ``<retarget.plot.out>``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from walkvae.config import load_params, section
from walkvae.io import atomic_path, atomic_write_json, read_motions
from walkvae.motion.bvh import read_bvh
from walkvae.motion.fk import global_positions
from walkvae.motion.resample import resample
from walkvae.motion.retarget import RetargetSettings, RigCache, common_skeleton, retarget, retarget_store, summarize
from walkvae.motion.stickfig import retarget_figure


def extra_panel(source: str, spec: dict, common, rigs: RigCache, settings, fps: float):
    """A figure panel for a source the pipeline leaves out: one BVH file, resampled and retargeted."""
    motion = read_bvh(spec["file"], float(spec["unit_scale"])).frames(int(spec.get("skip_frames", 0)))
    motion, _ = retarget(resample(motion, fps), rigs.get(spec["rig"]), common, settings, Path(spec["file"]).stem)
    return (
        f"{source}: {Path(spec['file']).stem} (retargeted, BVH outside this run's data)",
        global_positions(motion),
        motion.fps,
    )


def figure_panels(out_dir: Path, sources: list[str], preferred: dict) -> list[tuple[str, object, float]]:
    """One retargeted clip per source: the preferred one if present, else the first."""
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


def _mm(value) -> str:
    return "n/a" if value is None else f"{1000 * value:.1f}"


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    params = load_params(*args[:1])  # optional: another params file (tests)
    cfg = section(params, "retarget")
    sources = section(params, "data.sources")
    common = common_skeleton(section(params, "skeleton"))
    settings = RetargetSettings.from_config(cfg)
    rigs = RigCache(common, cfg.get("rigs"), Path(cfg["rig_dir"]))
    in_dir, out_dir = Path(cfg["in_dir"]), Path(cfg["out_dir"])
    entries = []
    for source, source_cfg in sources.items():
        entries += retarget_store(
            in_dir / f"{source}.npz", out_dir / f"{source}.npz", source, source_cfg["rig"], rigs, settings
        )
    summary = summarize(entries)
    atomic_write_json(cfg["report"], {"sources": list(sources), "summary": summary, "clips": entries})
    plot = cfg["plot"]
    panels = figure_panels(out_dir, list(sources), plot.get("clips") or {})
    fps = float(section(params, "resample.fps"))
    for name, spec in (plot.get("extra") or {}).items():
        if name in sources:
            continue
        if not Path(spec["file"]).is_file():
            print(f"retarget: figure leaves out {name}: {spec['file']} not found")
            continue
        panels.append(extra_panel(name, spec, common, rigs, settings, fps))
    if panels:
        with atomic_path(plot["out"], suffix=".png") as tmp:
            retarget_figure(
                panels, common.skeleton.names, common.skeleton.parents, int(plot["frames"]), float(plot["seconds"]), tmp
            )
    for source, row in summary.items():
        figures = ", ".join(
            f"{key} mean {_mm(row[key + '_mean_m'])} max {_mm(row[key + '_max_m'])} mm"
            for key in ("feet_residual", "hands_residual", "contact_toe_height")
        )
        print(f"retarget {source}: {row['ok']}/{row['clips']} clips; {figures}")
    for e in entries:
        if e["status"] != "ok":
            print(f"retarget: failed {e['error']}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
