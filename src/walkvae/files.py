"""Atomic, reproducible file outputs: the leaf every module that writes a file uses (it imports nothing
else of walkvae).

Nothing a stage writes is ever half-written: outputs go to a temporary path beside the target and are
renamed into place only once complete.

Every output is a pure function of what it is written from: the same arrays, metadata, weights or figure
give the same bytes, whenever and wherever they are written (DVC compares outputs by hash). Zip members
(``.npz``) carry the zip epoch as their date and fixed Unix attributes (:func:`zip_member`), torch files
are serialised in memory so their inner folder name is not the temporary file's (:func:`atomic_torch_save`),
and figures are saved without the drawing library's version or a creation date (:func:`save_figure`).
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
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=False, default=json_default) + "\n")


def json_default(value):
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


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes (which sliders file an evaluation measured)."""
    import hashlib

    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
