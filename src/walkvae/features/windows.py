"""Windows of feature frames with their clip, subject, source, split and gait proxy factors.

:func:`build_windows` streams clips (global joint positions + fps) one at a time: features per frame
(``walkvae.features.local_frame``), gait per clip (``walkvae.features.factors``), then windows of
``window.length`` frames every ``window.stride`` frames. Only the windows are kept, so memory grows with
the output, not with the clips read.

Splits are **by subject**, never by window: ``features.splits.sources.<source>.{train,val,test}`` name
the subjects of each split. A subject named nowhere (any subject of a source not listed, or a new one of
a listed source) follows ``features.splits.unlisted``: ``hash`` puts it in val / test / train by a stable
hash of ``"<source>/<subject>"`` (CRC-32, so the same on every machine and run) with the probabilities
``features.splits.hash_fractions``; ``train`` / ``val`` / ``test`` puts every such subject in that split.
"""

from __future__ import annotations

import os
import zlib
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from walkvae.common_skeleton import common_skeleton
from walkvae.features import factors as fac
from walkvae.features import local_frame as lf
from walkvae.io import read_motions
from walkvae.motion.fk import global_positions
from walkvae.sections import strict_section

SPLITS = ("train", "val", "test")
STRING_KEYS = ("clip", "subject", "source", "split")
FLOAT_KEYS = ("step_left", "step_right", "turning_deg", "speed", "cadence")
INT_KEYS = ("phase", "start")
TRUE_KEYS = tuple(fac.TRUE_OF_PROXY.values())  # NaN for a window whose clip has no true factors


class ClipSkipped(ValueError):
    """A clip that cannot give windows (too short, wrong frame rate, missing joints ...)."""


@dataclass(frozen=True)
class SplitRule:
    """Subject -> split (see the module docstring)."""

    named: dict[tuple[str, str], str]
    unlisted: str
    hash_fractions: tuple[float, float]  # val, test

    @classmethod
    def from_config(cls, cfg: Mapping) -> SplitRule:
        cfg = strict_section(cfg, ("sources", "unlisted", "hash_fractions"), "features.splits")
        named: dict[tuple[str, str], str] = {}
        for source, lists in (cfg["sources"] or {}).items():
            for split, subjects in (lists or {}).items():
                if split not in SPLITS:
                    raise KeyError(f"features.splits.sources.{source}: unknown split {split!r} (use {SPLITS})")
                for subject in subjects or []:
                    key = (str(source), str(subject))
                    if key in named and named[key] != split:
                        raise ValueError(
                            f"features.splits.sources.{source}: subject {subject!r} is in both {named[key]} and {split}"
                        )
                    named[key] = split
        unlisted = cfg["unlisted"]
        if unlisted not in (*SPLITS, "hash"):
            raise ValueError(f"features.splits.unlisted must be hash, train, val or test, not {unlisted!r}")
        fractions = strict_section(cfg["hash_fractions"], ("val", "test"), "features.splits.hash_fractions")
        val, test = float(fractions["val"]), float(fractions["test"])
        if val < 0 or test < 0 or val + test > 1:
            raise ValueError(f"features.splits.hash_fractions: val {val} and test {test} must be >= 0 and sum to <= 1")
        return cls(named=named, unlisted=unlisted, hash_fractions=(val, test))

    def split(self, source: str, subject: str) -> str:
        key = (str(source), str(subject))
        if key in self.named:
            return self.named[key]
        if self.unlisted != "hash":
            return self.unlisted
        u = zlib.crc32(f"{key[0]}/{key[1]}".encode()) / 2**32
        val, test = self.hash_fractions
        return "val" if u < val else "test" if u < val + test else "train"


@dataclass(frozen=True)
class FeatureConfig:
    """The ``features`` section of the params that the library needs."""

    fps: float
    facing_sigma_s: float
    ground_percentile: float
    roles: Mapping[str, object]
    contacts: fac.ContactParams
    length: int
    stride: int
    splits: SplitRule

    @classmethod
    def from_config(cls, cfg: Mapping) -> FeatureConfig:
        cfg = strict_section(cfg, FEATURES_KEYS, "features")
        window = strict_section(cfg["window"], ("length", "stride"), "features.window")
        length, stride = int(window["length"]), int(window["stride"])
        if length < 2 or stride < 1:
            raise ValueError(f"features.window: length {length} must be >= 2 and stride {stride} >= 1")
        return cls(
            fps=float(cfg["fps"]),
            facing_sigma_s=float(cfg["facing_sigma_s"]),
            ground_percentile=float(cfg["ground_percentile"]),
            roles=dict(cfg["joints"]),
            contacts=fac.ContactParams.from_config(cfg["contacts"]),
            length=length,
            stride=stride,
            splits=SplitRule.from_config(cfg["splits"]),
        )


#: The keys of ``features``: :class:`FeatureConfig`'s, the stage's folders and ``normalize`` (the next stage's).
FEATURES_KEYS = ("splits", "in_dir", "out_dir", "fps", "facing_sigma_s", "ground_percentile", "joints", "contacts",
                 "window", "normalize")  # fmt: skip


@dataclass(frozen=True)
class ClipInput:
    """One clip to cut: global positions ``[F, J, 3]`` (metres) of joints ``names`` (``None``: the common
    skeleton's, in its order) at ``fps``."""

    source: str
    clip: str
    subject: str
    positions: np.ndarray
    fps: float
    names: Sequence[str] | None = None
    truth: Mapping[str, float] = field(default_factory=dict)  # true factors (synthetic set), by index column


def window_starts(num_frames: int, length: int, stride: int) -> np.ndarray:
    """First frames ``[W]`` of the windows of a clip (none when it is shorter than a window)."""
    return np.arange(0, max(num_frames - length + 1, 0), stride)


def clip_windows(item: ClipInput, cfg: FeatureConfig) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Windows ``[W, length, 66]`` (float32), their starts ``[W]`` and factors (``FACTOR_KEYS`` -> ``[W]``)."""
    if not str(item.subject):
        raise ClipSkipped("no subject in the clip's metadata (needed for the split)")
    if abs(item.fps - cfg.fps) > 1e-6:
        raise ClipSkipped(f"frame rate {item.fps:g} fps, the windows expect {cfg.fps:g}")
    frames = len(item.positions)
    if frames < cfg.length:
        raise ClipSkipped(f"clip shorter than a window: {frames} frames < {cfg.length}")
    if not np.all(np.isfinite(item.positions)):
        bad = np.flatnonzero(~np.all(np.isfinite(np.asarray(item.positions).reshape(frames, -1)), axis=1))
        raise ClipSkipped(f"non-finite joint positions in {len(bad)} frame(s), first at frame {bad[0]}")
    try:
        names = common_skeleton().names
        positions = lf.reorder_joints(np.asarray(item.positions, dtype=np.float64),
                                      names if item.names is None else item.names, names)
        roles = lf.JointRoles.from_names(names, cfg.roles)
        feats, frame = lf.features(positions, item.fps, roles, cfg.facing_sigma_s, cfg.ground_percentile)
    except KeyError as exc:
        raise ClipSkipped(str(exc.args[0])) from exc
    except ValueError as exc:
        raise ClipSkipped(str(exc)) from exc
    gait = fac.clip_gait(positions, feats, frame, roles, cfg.contacts, item.fps)
    starts = window_starts(frames, cfg.length, cfg.stride)
    X = np.stack([feats[s : s + cfg.length] for s in starts]).astype(np.float32)
    rows = [fac.window_factors(gait, int(s), cfg.length) for s in starts]
    factors = {k: np.array([r[k] for r in rows]) for k in fac.FACTOR_KEYS}
    return X, starts, factors


class WindowSet:
    """Accumulates windows clip by clip; :meth:`arrays` gives the ``windows.npz`` contract's arrays."""

    def __init__(self, length: int):
        self.length = length
        self._X: list[np.ndarray] = []
        self._columns: dict[str, list] = {k: [] for k in (*STRING_KEYS, *FLOAT_KEYS, *INT_KEYS, *TRUE_KEYS)}

    def add(self, item: ClipInput, split: str, X: np.ndarray, starts: np.ndarray, factors: Mapping) -> None:
        n = len(X)
        self._X.append(X)
        for key, value in (("clip", item.clip), ("subject", item.subject), ("source", item.source), ("split", split)):
            self._columns[key].extend([str(value)] * n)
        for key in (*FLOAT_KEYS, "phase"):
            self._columns[key].extend(np.asarray(factors[key]).tolist())
        self._columns["start"].extend(np.asarray(starts).tolist())
        for key in TRUE_KEYS:
            self._columns[key].extend([item.truth.get(key, np.nan)] * n)

    def __len__(self) -> int:
        return sum(len(x) for x in self._X)

    def arrays(self) -> dict[str, np.ndarray]:
        X = np.concatenate(self._X) if self._X else np.zeros((0, self.length, lf.num_channels()), np.float32)
        out: dict[str, np.ndarray] = {"X": X.astype(np.float32, copy=False)}
        for key in STRING_KEYS:
            out[key] = np.array(self._columns[key], dtype=str)
        for key in FLOAT_KEYS:
            out[key] = np.array(self._columns[key], dtype=np.float32)
        for key in INT_KEYS:
            out[key] = np.array(self._columns[key], dtype=np.int64)
        for key in TRUE_KEYS:  # only where some clip has them (the synthetic set)
            values = np.array(self._columns[key], dtype=np.float64)
            if np.isfinite(values).any():
                out[key] = values
        return out


def store_clips(path: str | os.PathLike, source: str) -> Iterator[ClipInput]:
    """Stream the clips of a clip store (``data/retarget/<source>.npz``) as global joint positions."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: clip store of source {source!r} missing (run `dvc repro retarget`)")
    for name, motion, meta in read_motions(path):
        yield ClipInput(
            source=source,
            clip=name,
            subject=str(meta.get("subject", "")),
            positions=global_positions(motion),
            fps=motion.fps,
            names=motion.skeleton.names,
            truth=fac.true_factors(meta, f"{path}: clip {name}"),
        )


def build_windows(clips: Iterable[ClipInput], cfg: FeatureConfig) -> tuple[dict[str, np.ndarray], list[dict]]:
    """Windows of every clip (``windows.npz`` arrays) and one manifest entry per clip (ok or skipped + why)."""
    windows = WindowSet(cfg.length)
    manifest: list[dict] = []
    for item in clips:
        split = cfg.splits.split(item.source, item.subject)
        entry = {"source": item.source, "clip": item.clip, "subject": item.subject, "split": split,
                 "frames": int(len(item.positions))}  # fmt: skip
        try:
            X, starts, factors = clip_windows(item, cfg)
        except ClipSkipped as exc:
            manifest.append({**entry, "status": "skipped", "windows": 0, "reason": f"{item.source}/{item.clip}: {exc}"})
            continue
        windows.add(item, split, X, starts, factors)
        manifest.append({**entry, "status": "ok", "windows": int(len(X))})
    return windows.arrays(), manifest


def retarget_left_out(report: Mapping, sources: Sequence[str]) -> list[dict]:
    """Manifest entries (status ``skipped``) for the clips of ``sources`` that the retarget stage left
    out, from its ``report.json``: they never reach the features, but the manifest accounts for them."""
    return [
        {"source": e["source"], "clip": e["clip"], "subject": str(e.get("subject") or ""), "split": None,
         "frames": 0, "status": "skipped", "windows": 0, "stage": "retarget", "reason": e.get("error", "failed")}
        for e in report.get("clips", [])
        if e.get("status") != "ok" and e.get("source") in sources
    ]  # fmt: skip


def summarize(arrays: Mapping[str, np.ndarray], manifest: Sequence[Mapping]) -> dict:
    """Counts per split and source, and the range of every factor (for the manifest and the report)."""
    split = arrays["split"]
    summary: dict = {
        "windows": int(len(split)),
        "windows_per_split": {s: int(np.sum(split == s)) for s in SPLITS},
        "subjects_per_split": {s: sorted(set(arrays["subject"][split == s].tolist())) for s in SPLITS},
        "windows_per_source": {s: int(np.sum(arrays["source"] == s)) for s in sorted(set(arrays["source"].tolist()))},
        "clips": len(manifest),
        "clips_skipped": sum(1 for m in manifest if m["status"] != "ok"),
        "factor_ranges": {},
    }
    for key in (*FLOAT_KEYS, "phase"):
        values = np.asarray(arrays[key], dtype=np.float64)
        if len(values):
            p = np.percentile(values, [0, 5, 50, 95, 100])
            summary["factor_ranges"][key] = dict(
                zip(("min", "p5", "median", "p95", "max"), p.round(4).tolist(), strict=True)
            )
    return summary
