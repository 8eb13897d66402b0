"""Ingest: read every declared BVH source into one clip store per source, plus a manifest.

A *source* (``data.sources.<name>`` in conf/) is a folder and a glob, the unit scale (metres per file
unit), an optional frame-rate override, whether frame 0 is a T-pose (``auto`` detects it), which
clips to take (by category from an index TSV, or an explicit list) and how to find the subject id.

Every file in the source folder is accounted for in the manifest: ``ok``, ``skipped`` (the BVH error,
``file:line: what``) or ``excluded`` (not selected by glob, category or clip list). Each file is read in
isolation: whatever goes wrong with one (a BVH error, a file beyond ``ingest.bvh``'s limits, any other
failure) skips that file with its reason, and the others are still read and the manifest written. Clips
are read, converted and written one at a time, so memory grows with the largest file, not the set.
The stage (every source, then the manifest file) is :mod:`walkvae.stages.ingest`.
"""

from __future__ import annotations

import csv
import fnmatch
import math
import re
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np

from walkvae.data.tpose import blend_end, blend_window, lead_in_end, leading_positions
from walkvae.errors import WalkvaeError
from walkvae.io import write_motions
from walkvae.motion.bvh import DEFAULT_LIMITS, BVHError, BVHLimits, read_bvh
from walkvae.motion.skeleton import Motion
from walkvae.sections import ParamsError, field_names, strict_section

RESERVED_META = ("fps", "source", "frames", "skeleton_key", "path")  # set by the store or by ingest


class SourceConfigError(WalkvaeError, ValueError):
    """A source declaration in conf/ that cannot be used (names the key)."""


@dataclass(frozen=True)
class Source:
    """One declared data source (``data.sources.<name>``)."""

    name: str
    root: Path
    glob: str
    rig: str
    unit_scale: float
    fps: float | None
    tpose: str  # "auto" | "true" | "false"
    index: Path | None
    categories: tuple[str, ...] | None
    clips: tuple[str, ...] | None
    subject_pattern: str | None
    category_pattern: str | None

    @classmethod
    def from_config(cls, name: str, cfg: dict, base: Path = Path(".")) -> Source:
        """A source from its conf/ mapping; relative paths are relative to ``base``."""
        where = f"data.sources.{name}"
        if not isinstance(cfg, dict):
            raise SourceConfigError(f"{where}: expected a mapping, got {type(cfg).__name__}")
        if not cfg.get("root"):
            raise SourceConfigError(f"{where}.root: missing (the folder holding the BVH files)")
        cfg = strict_section(cfg, field_names(cls, "name"), where)
        unit_scale = _positive_number(cfg["unit_scale"], f"{where}.unit_scale", "metres per file unit")
        fps = cfg.get("fps")
        if fps is not None:
            fps = _positive_number(fps, f"{where}.fps", "frames per second or null")
        tpose = str(cfg["tpose"]).lower()
        if tpose not in ("auto", "true", "false"):
            raise SourceConfigError(f"{where}.tpose: must be auto, true or false, got {cfg.get('tpose')!r}")
        for key in ("subject_pattern", "category_pattern"):
            if cfg.get(key):
                try:
                    re.compile(cfg[key])
                except re.error as err:
                    raise SourceConfigError(f"{where}.{key}: bad regex {cfg[key]!r}: {err}") from None

        def resolve(p):
            return None if p in (None, "") else (Path(p) if Path(p).is_absolute() else base / p)

        def names(value, key):
            if value is None:
                return None
            if isinstance(value, str) or not all(isinstance(v, str) for v in value):
                raise SourceConfigError(f"{where}.{key}: expected a list of names, got {value!r}")
            return tuple(value)

        return cls(
            name=name,
            root=resolve(cfg["root"]),
            glob=str(cfg.get("glob") or "*.bvh"),
            rig=str(cfg.get("rig") or ""),
            unit_scale=unit_scale,
            fps=fps,
            tpose=tpose,
            index=resolve(cfg.get("index")),
            categories=names(cfg.get("categories"), "categories"),
            clips=names(cfg.get("clips"), "clips"),
            subject_pattern=cfg.get("subject_pattern") or None,
            category_pattern=cfg.get("category_pattern") or None,
        )


def _positive_number(value, key: str, what: str) -> float:
    """A finite positive number from conf/, or a :class:`SourceConfigError` naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise SourceConfigError(f"{key}: {value!r} is not a number")
    try:
        number = float(value)
    except ValueError:
        raise SourceConfigError(f"{key}: {value!r} is not a number") from None
    if not (math.isfinite(number) and number > 0):
        raise SourceConfigError(f"{key}: must be finite positive {what}, got {value!r}")
    return number


@dataclass(frozen=True)
class TposeSettings:
    """``ingest.tpose_*``: frame 0 is a T-pose when both arms are within ``max_elevation_deg`` of
    horizontal and some joint turns by more than ``jump_deg`` between frames 0 and 1. The blend out of
    it lasts while the pose moves away from the T-pose by more than ``blend_growth`` (a fraction of its
    distance) per frame, at most ``blend_max_s`` seconds. Within those seconds, every frame up to a
    jump of the root faster than ``lead_in_root_speed_mps`` is no motion either
    (``walkvae.data.tpose``)."""

    max_elevation_deg: float
    jump_deg: float
    blend_growth: float
    blend_max_s: float
    lead_in_root_speed_mps: float


@dataclass
class Selection:
    """Which files of a source folder to read, and each one's index row (if any)."""

    selected: list[Path] = field(default_factory=list)
    excluded: dict[str, str] = field(default_factory=dict)  # file name -> why
    missing: dict[str, str] = field(default_factory=dict)  # selected but not on disk -> why
    rows: dict[str, dict[str, str]] = field(default_factory=dict)


def read_index(path: Path) -> dict[str, dict[str, str]]:
    """Rows of an index TSV keyed by its ``file`` column (needs ``file``; ``subject``, ``category``
    are used when present)."""
    try:
        with open(path, newline="") as fh:
            reader = csv.DictReader(fh, delimiter="\t")
            if reader.fieldnames is None or "file" not in reader.fieldnames:
                raise SourceConfigError(f"{path}:1: index needs a 'file' column, has {reader.fieldnames}")
            rows = {}
            for line, row in enumerate(reader, start=2):
                name = (row.get("file") or "").strip()
                if not name:
                    raise SourceConfigError(f"{path}:{line}: empty 'file' column")
                rows[name] = {k: (v or "").strip() for k, v in row.items() if k is not None}
            return rows
    except OSError as err:
        raise SourceConfigError(f"{path}: cannot read the index: {err.strerror}") from None


def select_files(source: Source) -> Selection:
    """Apply glob, clip list and index categories to the ``.bvh`` files of the source folder
    (categories need an index: without one they are ignored)."""
    if not source.root.is_dir():
        raise SourceConfigError(f"data.sources.{source.name}.root: {source.root} is not a folder")
    on_disk = sorted(p for p in source.root.iterdir() if p.is_file() and p.suffix.lower() == ".bvh")
    sel = Selection()
    rows = read_index(source.index) if source.index is not None else {}
    sel.rows = rows
    categories = source.categories if source.index is not None else None
    wanted_clips = None
    if source.clips is not None:
        wanted_clips = {c if c.lower().endswith(".bvh") else f"{c}.bvh" for c in source.clips}
    for path in on_disk:
        name = path.name
        if not fnmatch.fnmatchcase(name, source.glob):
            sel.excluded[name] = f"not matched by glob {source.glob!r}"
        elif wanted_clips is not None and name not in wanted_clips:
            sel.excluded[name] = "not in the clips list"
        elif categories is not None and name not in rows:
            sel.excluded[name] = f"not in the index {source.index.name}"
        elif categories is not None and rows[name].get("category") not in categories:
            sel.excluded[name] = f"category {rows[name].get('category')!r} not selected"
        else:
            sel.selected.append(path)
    present = {p.name for p in on_disk}
    for name in sorted(wanted_clips or ()):
        if name not in present:
            sel.missing[name] = f"{source.root / name}:0: listed in clips but not found"
    if categories is not None and wanted_clips is None:
        for name, row in rows.items():
            wanted = row.get("category") in categories and fnmatch.fnmatchcase(name, source.glob)
            if wanted and name not in present:
                sel.missing[name] = f"{source.root / name}:0: listed in the index but not found"
    return sel


def _pattern_group(pattern: str | None, text: str) -> str | None:
    match = re.search(pattern, text) if pattern else None
    if match is None:
        return None
    return match.group(1) if match.groups() else match.group(0)


def clip_meta(source: Source, path: Path, row: dict[str, str] | None) -> dict:
    """Per-clip metadata: subject, category, file, source (the source's name), rig, unit_scale, path
    (the file read, which becomes ``Motion.source`` when the store is read back) and every index column
    (index columns that clash with the store's own keys get an ``index_`` prefix)."""
    row = row or {}
    meta = {f"index_{k}" if k in RESERVED_META else k: v for k, v in row.items()}
    subject = row.get("subject") or _pattern_group(source.subject_pattern, path.name) or path.stem
    category = row.get("category") or _pattern_group(source.category_pattern, path.name)
    meta.update(subject=subject, category=category, file=path.name, source=source.name, rig=source.rig,
                unit_scale=source.unit_scale, path=str(path))
    return meta


def _rotation_jump_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in degrees between rotations ``a`` and ``b`` (``[..., 4]``)."""
    dot = np.abs(np.sum(a * b, axis=-1))
    return np.degrees(2.0 * np.arccos(np.clip(dot, 0.0, 1.0)))


def _branch_ancestor(parents: np.ndarray, joint: int) -> int:
    """The nearest ancestor of ``joint`` with more than one child (where its limb leaves the body)."""
    children = np.bincount(parents[1:], minlength=len(parents))
    a = parents[joint]
    while a > 0 and children[a] < 2:
        a = parents[a]
    return max(a, 0)


def arm_elevation_deg(motion: Motion, frame: int = 0, positions: np.ndarray | None = None) -> float:
    """How far from horizontal the two outstretched limbs of a frame are, in degrees (``inf`` when
    there are no two limbs reaching out on opposite sides).

    Rig-agnostic: the joint farthest out horizontally from the body's centroid and the farthest on the
    opposite side are the hands of a T-pose; each limb's elevation is measured from the joint where it
    leaves the body (the nearest ancestor with several children). ``positions``: the frame's global
    joint positions ``[J, 3]``, when already computed."""
    parents = motion.skeleton.parents
    pos = leading_positions(motion.frames(frame), 1)[0] if positions is None else positions
    rel = (pos - pos.mean(axis=0))[:, [0, 2]]
    reach = np.linalg.norm(rel, axis=1)
    order = np.argsort(-reach)
    first = order[0]
    opposite = [j for j in order[1:] if np.dot(rel[j], rel[first]) < 0]
    if not opposite or reach[first] < 1e-9:
        return float("inf")
    elevations = []
    for hand in (first, opposite[0]):
        v = pos[hand] - pos[_branch_ancestor(parents, hand)]
        elevations.append(np.degrees(np.arctan2(abs(v[1]), np.linalg.norm(v[[0, 2]]))))
    return float(max(elevations))


def _jumps_after_frame0(motion: Motion, settings: TposeSettings) -> bool:
    """Whether some joint turns by more than ``jump_deg`` between frames 0 and 1 (the cheap half of the
    T-pose test, needing no forward kinematics)."""
    if motion.num_frames < 2:
        return False
    return bool(_rotation_jump_deg(motion.rotations[0], motion.rotations[1]).max() > settings.jump_deg)


def detect_tpose(motion: Motion, settings: TposeSettings) -> bool:
    """Whether frame 0 is a T-pose to drop: arms near horizontal and a jump to frame 1."""
    return _jumps_after_frame0(motion, settings) and arm_elevation_deg(motion, 0) < settings.max_elevation_deg


def drop_tpose(motion: Motion, source: Source, settings: TposeSettings) -> tuple[Motion, int]:
    """The motion without its T-pose frame 0 (per ``source.tpose``) and, where frame 0 looks like one,
    the blend out of it, and without the frames before a jump of the root near the start
    (:func:`walkvae.data.tpose.lead_in_end`); and how many frames were dropped (0: none). A source with
    ``tpose: false`` keeps every frame.

    :func:`detect_tpose` and :func:`blend_end` share one forward kinematics of the few leading frames
    they look at, run only once the jump test has passed."""
    if source.tpose == "false":
        return motion, 0
    max_frames = round(settings.blend_max_s * motion.fps)
    lead_in = lead_in_end(motion, settings.lead_in_root_speed_mps, max_frames)
    looks_like_tpose = False
    if _jumps_after_frame0(motion, settings):
        positions = leading_positions(motion, blend_window(motion, max_frames))
        looks_like_tpose = arm_elevation_deg(motion, 0, positions[0]) < settings.max_elevation_deg
    tpose = 0
    if looks_like_tpose:
        tpose = blend_end(motion, settings.blend_growth, max_frames, positions)
    elif source.tpose == "true":
        tpose = 1
    frames = max(tpose, lead_in)
    return (motion.frames(frames), frames) if frames else (motion, 0)


def _entry(path: Path, status: str, **fields) -> dict:
    return {"file": path.name if isinstance(path, Path) else path, "status": status, **fields}


def _read_clip(path: Path, source: Source, settings: TposeSettings, limits: BVHLimits,
               visit: Callable[[Motion], None] | None) -> tuple[Motion, int, int]:
    """One file as a clip: ``(motion, frames in the file, T-pose frames dropped)``."""
    motion = read_bvh(path, source.unit_scale, fps=source.fps, limits=limits)
    frames_in_file = motion.num_frames
    motion, dropped = drop_tpose(motion, source, settings)
    if motion.num_frames < 2:
        raise BVHError(str(path), 0, f"only {frames_in_file} frame(s){' with the T-pose' if dropped else ''}; "
                       "a clip needs at least 2")
    if visit is not None:
        visit(motion)
    return motion, frames_in_file, dropped


def skip_reason(path: Path, err: Exception) -> str:
    """``file:line: what``: a BVH error as the reader wrote it; any other failure with the file and its type."""
    return str(err) if isinstance(err, BVHError) else f"{path}:0: {type(err).__name__}: {err}"


def _iter_clips(source: Source, selection: Selection, settings: TposeSettings, entries: list[dict],
                log: TextIO, visit: Callable[[Motion], None] | None = None,
                limits: BVHLimits = DEFAULT_LIMITS) -> Iterator[tuple[str, Motion, dict]]:
    """Read the selected files one by one, each in isolation (any failure skips that file only); every
    outcome is appended to ``entries``."""
    stored: dict[str, str] = {}  # clip name -> the file it came from
    for path in selection.selected:
        meta = clip_meta(source, path, selection.rows.get(path.name))
        try:
            if path.stem in stored:
                raise BVHError(str(path), 0, f"clip name {path.stem!r} is already taken by {stored[path.stem]}")
            motion, frames_in_file, dropped = _read_clip(path, source, settings, limits, visit)
        except Exception as err:  # noqa: BLE001 - one file's failure must not end the stage
            reason = skip_reason(path, err)
            print(reason, file=log)
            entries.append(_entry(path, "skipped", reason=reason, subject=meta["subject"], category=meta["category"]))
            continue
        meta["tpose_dropped"], meta["tpose_frames"] = dropped > 0, dropped
        entries.append(_entry(path, "ok", frames=motion.num_frames, frames_in_file=frames_in_file,
                              fps=motion.fps, duration=round(motion.duration, 6), tpose_dropped=dropped > 0,
                              tpose_frames=dropped,
                              subject=meta["subject"], category=meta["category"]))
        stored[path.stem] = path.name
        yield path.stem, motion, meta


def check_source_limits(source: Source, limits: BVHLimits) -> None:
    """A source's frame-rate override must lie within the reader's limits."""
    if source.fps is not None and not limits.check_fps(source.fps):
        raise SourceConfigError(f"data.sources.{source.name}.fps: {source.fps:g} is outside {limits.fps_range()} "
                                "(ingest.bvh.min_fps / max_fps)")


def ingest_source(source: Source, out_path: Path, settings: TposeSettings,
                  log: TextIO | None = None, visit: Callable[[Motion], None] | None = None,
                  limits: BVHLimits = DEFAULT_LIMITS) -> dict:
    """Read one source into the clip store ``out_path`` (written atomically); returns its manifest
    section: counts and one entry per file of the folder. Problems go to ``log`` (stderr); ``visit``
    is called with every clip that is stored (e.g. to run FK on it in the same pass); ``limits`` bound
    what a file may hold."""
    log = sys.stderr if log is None else log
    check_source_limits(source, limits)
    selection = select_files(source)
    entries: list[dict] = []
    write_motions(out_path, _iter_clips(source, selection, settings, entries, log, visit, limits),
                  meta={"source": source.name, "rig": source.rig, "unit_scale": source.unit_scale})
    for name, reason in selection.missing.items():
        print(reason, file=log)
        entries.append(_entry(name, "skipped", reason=reason))
    entries += [_entry(name, "excluded", reason=why) for name, why in selection.excluded.items()]
    entries.sort(key=lambda e: e["file"])
    counts = {status: sum(e["status"] == status for e in entries) for status in ("ok", "skipped", "excluded")}
    ok = [e for e in entries if e["status"] == "ok"]
    return {
        "root": str(source.root), "glob": source.glob, "rig": source.rig, "unit_scale": source.unit_scale,
        "store": str(out_path), "counts": counts,
        "frames": int(sum(e["frames"] for e in ok)), "seconds": round(sum(e["duration"] for e in ok), 3),
        "files": entries,
    }


def sources_from_params(params: dict, base: Path = Path(".")) -> list[Source]:
    """Every ``data.sources`` entry of the composed params."""
    sources = (params.get("data") or {}).get("sources")
    if not isinstance(sources, dict) or not sources:
        raise SourceConfigError("data.sources: no sources declared (see conf/data/*.yaml)")
    return [Source.from_config(name, cfg, base) for name, cfg in sources.items()]


#: The keys of ``ingest``: the stage's outputs, the T-pose settings and the BVH reader's limits.
INGEST_KEYS = ("out_dir", "manifest", "tpose_arm_max_elevation_deg", "tpose_jump_deg", "tpose_blend_growth",
               "tpose_blend_max_s", "lead_in_root_speed_mps", "bvh")  # fmt: skip


def tpose_settings(ingest_cfg: dict) -> TposeSettings:
    """``ingest.tpose_*`` (:class:`TposeSettings`)."""
    ingest_cfg = strict_section(ingest_cfg, INGEST_KEYS, "ingest")
    angles = (_positive_number(ingest_cfg[key], f"ingest.{key}", "degrees")
              for key in ("tpose_arm_max_elevation_deg", "tpose_jump_deg"))
    blend = (_positive_number(ingest_cfg[key], f"ingest.{key}", what)
             for key, what in (("tpose_blend_growth", "a fraction per frame"), ("tpose_blend_max_s", "seconds"),
                               ("lead_in_root_speed_mps", "metres per second")))
    return TposeSettings(*angles, *blend)


def bvh_limits(ingest_cfg: dict) -> BVHLimits:
    """``ingest.bvh``: what a BVH file may hold (every limit set there)."""
    try:
        return BVHLimits.from_config(ingest_cfg["bvh"], "ingest.bvh")
    except ParamsError as err:  # names the key already
        raise SourceConfigError(str(err)) from None
    except (TypeError, ValueError) as err:
        raise SourceConfigError(f"ingest.bvh.{err}") from None
