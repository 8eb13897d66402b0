"""The clip store every stage reads and writes (written atomically and byte-reproducibly, with the
helpers of :mod:`walkvae.files`).

A *clip store* (``.npz``) is one consolidated artifact holding many clips: each clip's arrays under
``<clip>/<array>`` keys plus one JSON index of per-clip metadata. ``np.load`` reads npz members
lazily, so readers stream clip by clip and memory grows with the largest clip, not the set.
"""

from __future__ import annotations

import json
import os
import zipfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from walkvae.files import atomic_path, json_default, write_npy_member, zip_member
from walkvae.motion.skeleton import Motion, Skeleton

INDEX_KEY = "__index__.json"


class ClipWriter:
    """Write clips one at a time into a store; the file appears only when the writer closes cleanly.

    >>> with ClipWriter("data/ingest/cmu.npz", meta={"source": "cmu"}) as out:
    ...     out.add("02_01", {"rotations": r, "positions": p}, {"fps": 60.0})
    """

    def __init__(self, path: str | os.PathLike, meta: dict | None = None):
        self.path = Path(path)
        self.meta = dict(meta or {})
        self.clips: dict[str, dict] = {}

    def __enter__(self) -> ClipWriter:
        self._atomic = atomic_path(self.path, suffix=".npz")
        self._tmp = self._atomic.__enter__()
        # opened without truncating: the temporary file is new and empty, and ext4 flushes a file that was
        # truncated to zero when it is closed (the zip's own "w" mode would), at the writer's CPU expense
        self._file = open(self._tmp, "r+b")  # noqa: SIM115 - closed in __exit__
        self._zip = zipfile.ZipFile(self._file, "w", compression=zipfile.ZIP_STORED, allowZip64=True)
        return self

    def add(self, name: str, arrays: dict[str, np.ndarray], meta: dict | None = None) -> None:
        if "/" in name or name in self.clips:
            raise ValueError(f"{self.path}: clip name {name!r} is not unique or contains '/'")
        for key, array in arrays.items():
            self.add_array(f"{name}/{key}", array)
        self.clips[name] = dict(meta or {})

    def add_array(self, key: str, array: np.ndarray) -> None:
        write_npy_member(self._zip, key, array)

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            index = {"meta": self.meta, "clips": self.clips}
            self._zip.writestr(zip_member(INDEX_KEY), json.dumps(index, default=json_default))
        try:
            self._zip.close()
        finally:
            self._file.close()
        self._atomic.__exit__(exc_type, exc, tb)


class ClipReader:
    """Read a clip store lazily: ``names``, ``meta``, ``clip_meta(name)``, ``arrays(name)``."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        if not self.path.exists():
            raise FileNotFoundError(f"clip store {self.path} does not exist (run the stage that writes it)")
        self._npz = np.load(self.path, allow_pickle=False)
        with zipfile.ZipFile(self.path) as zf:
            index = json.loads(zf.read(INDEX_KEY))
        self.meta: dict = index["meta"]
        self._clips: dict[str, dict] = index["clips"]

    @property
    def names(self) -> list[str]:
        return list(self._clips)

    def clip_meta(self, name: str) -> dict:
        return self._clips[name]

    def array(self, key: str) -> np.ndarray:
        return self._npz[key]

    def arrays(self, name: str) -> dict[str, np.ndarray]:
        prefix = f"{name}/"
        return {k[len(prefix):]: self._npz[k] for k in self._npz.files if k.startswith(prefix)}

    def __len__(self) -> int:
        return len(self._clips)

    def close(self) -> None:
        self._npz.close()

    def __enter__(self) -> ClipReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def skeleton_to_arrays(skeleton: Skeleton, prefix: str = "skeleton") -> tuple[dict[str, np.ndarray], dict]:
    arrays = {
        f"{prefix}/parents": skeleton.parents,
        f"{prefix}/offsets": skeleton.offsets,
    }
    meta = {
        "names": list(skeleton.names),
        "channels": [list(c) for c in skeleton.channels],
        "end_sites": {str(j): o.tolist() for j, o in skeleton.end_sites.items()},
    }
    return arrays, meta


def skeleton_from_arrays(arrays: dict[str, np.ndarray], meta: dict, prefix: str = "skeleton") -> Skeleton:
    return Skeleton(
        names=tuple(meta["names"]),
        parents=arrays[f"{prefix}/parents"],
        offsets=arrays[f"{prefix}/offsets"],
        channels=tuple(tuple(c) for c in meta["channels"]),
        end_sites={int(j): np.array(o) for j, o in meta["end_sites"].items()},
    )


SKELETON_KEY = "skeleton_key"  # per-clip meta: which stored skeleton the clip uses


def write_motions(
    path: str | os.PathLike, motions: Iterator[tuple[str, Motion, dict]], meta: dict | None = None
) -> dict[str, dict]:
    """Write ``(name, motion, clip_meta)`` items into a clip store, one clip at a time.

    Each distinct skeleton (CMU subjects differ in bone lengths) is stored once, under the array
    prefix ``skeleton`` for the first and ``skeleton_1``, ``skeleton_2`` ... for the others; a clip's
    meta names its prefix in ``skeleton_key``. ``meta["skeletons"]`` maps prefix -> names, channels
    and end sites; ``meta["skeleton"]`` is the first skeleton's (kept for single-rig readers).
    """
    meta = dict(meta or {})
    with ClipWriter(path, meta) as out:
        stored: list[tuple[str, Skeleton]] = []
        exact: dict[tuple, str] = {}  # fingerprint -> key: clips of one rig have identical skeletons
        for name, motion, clip_meta in motions:
            fingerprint = _skeleton_fingerprint(motion.skeleton)
            key = exact.get(fingerprint)
            if key is None:
                key = next((k for k, sk in stored if sk.same_as(motion.skeleton, atol=1e-6)), None)
            if key is None:
                key = "skeleton" if not stored else f"skeleton_{len(stored)}"
                arrays, skel_meta = skeleton_to_arrays(motion.skeleton, prefix=key)
                for array_key, array in arrays.items():
                    out.add_array(array_key, array)
                out.meta.setdefault("skeletons", {})[key] = skel_meta
                out.meta.setdefault("skeleton", skel_meta)
                stored.append((key, motion.skeleton))
            exact[fingerprint] = key
            out.add(
                name,
                {"rotations": motion.rotations.astype(np.float32), "positions": motion.positions.astype(np.float32)},
                {"source": motion.source, **clip_meta, "fps": motion.fps, "frames": motion.num_frames,
                 SKELETON_KEY: key},  # a clip's own rate and length win over stale meta passed through
            )
        return out.clips


def _skeleton_fingerprint(skeleton: Skeleton) -> tuple:
    """Exact identity of a skeleton's contents (names, channels, parents, offsets, end sites)."""
    ends = tuple((j, np.asarray(o, dtype=np.float64).tobytes()) for j, o in sorted(skeleton.end_sites.items()))
    return (skeleton.names, skeleton.channels, skeleton.parents.tobytes(), skeleton.offsets.tobytes(), ends)


def read_motions(path: str | os.PathLike) -> Iterator[tuple[str, Motion, dict]]:
    """Stream ``(name, motion, clip_meta)`` from a store written by :func:`write_motions`."""
    with ClipReader(path) as store:
        skeleton_metas = store.meta.get("skeletons") or {}
        if not skeleton_metas and "skeleton" in store.meta:
            skeleton_metas = {"skeleton": store.meta["skeleton"]}
        skeletons: dict[str, Skeleton] = {}
        for name in store.names:
            clip_meta = store.clip_meta(name)
            key = clip_meta.get(SKELETON_KEY, "skeleton")
            if key not in skeletons:
                if key not in skeleton_metas:
                    raise ValueError(f"{path}: clip {name!r} refers to skeleton {key!r}, which the store does not hold")
                arrays = {k: store.array(k) for k in (f"{key}/parents", f"{key}/offsets")}
                skeletons[key] = skeleton_from_arrays(arrays, skeleton_metas[key], prefix=key)
            arrays = store.arrays(name)
            motion = Motion(
                skeletons[key],
                arrays["rotations"].astype(np.float64),
                arrays["positions"].astype(np.float64),
                fps=float(clip_meta["fps"]),
                source=clip_meta.get("path") or clip_meta.get("source", name),
            )
            yield name, motion, clip_meta


