"""Atomic file outputs and the clip store every stage reads and writes.

Nothing a stage writes is ever half-written: outputs go to a temporary path beside the target and are
renamed into place only once complete.

Every output is a pure function of what it is written from: the same arrays, metadata, weights or figure
give the same bytes, whenever and wherever they are written (DVC compares outputs by hash). Zip members
(``.npz``) carry the zip epoch as their date and fixed Unix attributes (:func:`zip_member`), torch files
are serialised in memory so their inner folder name is not the temporary file's (:func:`atomic_torch_save`),
and figures are saved without the drawing library's version or a creation date (:func:`save_figure`).

A *clip store* (``.npz``) is one consolidated artifact holding many clips: each clip's arrays under
``<clip>/<array>`` keys plus one JSON index of per-clip metadata. ``np.load`` reads npz members
lazily, so readers stream clip by clip and memory grows with the largest clip, not the set.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import tempfile
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np

from walkvae.motion.skeleton import Motion, Skeleton

INDEX_KEY = "__index__.json"


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or ".tmp", dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; outputs get the usual file mode
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


@contextlib.contextmanager
def staged_files(folder: str | os.PathLike) -> Iterator[Path]:
    """Yield an empty staging folder beside ``folder``; only if the block succeeds are the files written
    there renamed into ``folder`` (each atomically; other files of ``folder`` stay), so a failure part way
    leaves ``folder`` as it was."""
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    try:
        yield staging
        folder.mkdir(exist_ok=True)
        for item in sorted(staging.iterdir()):
            os.replace(item, folder / item.name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_json(path: str | os.PathLike, data) -> None:
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=False, default=_json_default) + "\n")


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot write {type(value).__name__} as JSON")


#: Date of every zip member: the earliest a zip header can hold (zipfile's own default for ``open(name, "w")``).
ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)


def zip_member(name: str) -> zipfile.ZipInfo:
    """The header of an uncompressed zip member that depends on its name only: the zip epoch as its date,
    Unix as the creating system, no file attributes. That is the header ``np.savez`` writes on Linux
    (``ZipFile.writestr(name)`` would stamp the current time, and the creating system is the platform's)."""
    info = zipfile.ZipInfo(name, date_time=ZIP_EPOCH)
    info.create_system = 3
    info.external_attr = 0
    info.compress_type = zipfile.ZIP_STORED
    return info


def write_npy_member(zf: zipfile.ZipFile, key: str, array: np.ndarray) -> None:
    """``<key>.npy`` into an open zip, as ``np.load`` reads it from an ``.npz`` (no pickles)."""
    array = np.asanyarray(array)
    with zf.open(zip_member(f"{key}.npy"), "w", force_zip64=True) as member:
        if array.flags.c_contiguous and array.dtype.names is None and not array.dtype.hasobject and array.itemsize:
            # what write_array writes (a version 1.0 header: a plain dtype's always fits), without the copy
            # of the whole array that its chunked write of a stream makes
            np.lib.format.write_array_header_1_0(member, np.lib.format.header_data_from_array_1_0(array))
            member.write(array.reshape(-1).view(np.uint8))
        else:
            np.lib.format.write_array(member, array, allow_pickle=False)


def write_npz(path: str | os.PathLike, arrays: Mapping[str, np.ndarray]) -> None:
    """``np.savez(path, **arrays)``, atomically and byte-reproducibly (members in the order given)."""
    with atomic_path(path, suffix=".npz") as tmp, zipfile.ZipFile(tmp, "w", allowZip64=True) as zf:
        for key, array in arrays.items():
            write_npy_member(zf, key, array)


def atomic_torch_save(obj, path: str | os.PathLike) -> None:
    """``torch.save(obj, path)``, atomically and byte-reproducibly: torch names the archive's inner folder
    after the file it writes to, so it is serialised in memory (inner folder ``archive``) and then written."""
    import torch

    buffer = io.BytesIO()
    torch.save(obj, buffer)
    atomic_write_bytes(path, buffer.getvalue())


#: Figure metadata that would record when or with what a figure was drawn, per format (None = leave out).
#: Only formats whose bytes then depend on the drawing alone (SVG gets random element ids, for one).
UNDATED_FIGURE_METADATA = {
    "png": {"Software": None},
    "pdf": {"CreationDate": None, "Creator": None, "Producer": None},
}


def save_figure(fig, path: str | os.PathLike, **savefig_kwargs) -> Path:
    """Save a matplotlib figure atomically, in the format of the path's suffix (``.png`` or ``.pdf``),
    without a creation date or the library's version in its metadata (so an unchanged figure keeps its
    hash), and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in UNDATED_FIGURE_METADATA:
        raise ValueError(f"{path}: figures are saved as {' or '.join(UNDATED_FIGURE_METADATA)}, not {fmt!r}")
    metadata = {**UNDATED_FIGURE_METADATA[fmt], **savefig_kwargs.pop("metadata", {})}
    try:
        with atomic_path(path, suffix=path.suffix) as tmp:
            fig.savefig(tmp, format=fmt, metadata=metadata, **savefig_kwargs)
    finally:
        plt.close(fig)
    return path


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
            self._zip.writestr(zip_member(INDEX_KEY), json.dumps(index, default=_json_default))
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


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes (which sliders file an evaluation measured)."""
    import hashlib

    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
