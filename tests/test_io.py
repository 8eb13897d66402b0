"""Clip stores and atomic outputs."""

from __future__ import annotations

import os

import numpy as np
import pytest

from walkvae.files import atomic_path
from walkvae.io import ClipReader, read_motions, write_motions
from walkvae.motion import quat
from walkvae.motion.skeleton import Motion, Skeleton


def motion(offset_y: float, frames: int = 4, fps: float = 60.0) -> Motion:
    sk = Skeleton(("root", "a"), np.array([-1, 0]), np.array([[0, 0, 0], [0, offset_y, 0]]),
                  (("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"), ("Zrotation",)),
                  {1: np.array([0, 0.5, 0])})
    rot = quat.from_euler(np.random.default_rng(0).normal(size=(frames, 2, 3)), "ZYX")
    pos = np.broadcast_to(sk.offsets, (frames, 2, 3)).copy()
    return Motion(sk, rot, pos, fps=fps, source=f"/data/clip_{offset_y}.bvh")


def test_store_round_trip_keeps_each_clips_skeleton_and_meta(tmp_path):
    clips = [("a", motion(1.0), {"subject": "s1"}), ("b", motion(2.0), {"subject": "s2"}),
             ("c", motion(1.0, frames=6), {"subject": "s1", "fps": 999.0, "frames": 1})]  # stale meta
    write_motions(tmp_path / "s.npz", iter(clips), meta={"source": "x"})
    back = {name: (m, meta) for name, m, meta in read_motions(tmp_path / "s.npz")}
    assert list(back) == ["a", "b", "c"]
    for name, m, meta in clips:
        got, got_meta = back[name]
        assert got.skeleton.same_as(m.skeleton, atol=1e-6) and got_meta["subject"] == meta["subject"]
        np.testing.assert_allclose(got.rotations, m.rotations, atol=1e-6)
        assert got.source == m.source
    assert back["c"][1]["fps"] == 60.0 and back["c"][1]["frames"] == 6 and back["c"][0].num_frames == 6
    assert back["a"][1]["skeleton_key"] == back["c"][1]["skeleton_key"] != back["b"][1]["skeleton_key"]
    with ClipReader(tmp_path / "s.npz") as store:
        assert len(store.meta["skeletons"]) == 2 and store.meta["source"] == "x"


def test_failed_write_leaves_nothing(tmp_path):
    def clips():
        yield "a", motion(1.0), {}
        raise RuntimeError("reader broke")

    with pytest.raises(RuntimeError):
        write_motions(tmp_path / "s.npz", clips())
    assert list(tmp_path.iterdir()) == []


def test_atomic_path_gives_a_normal_file_mode(tmp_path):
    with atomic_path(tmp_path / "out.txt") as tmp:
        tmp.write_text("x")
    umask = os.umask(0)
    os.umask(umask)
    assert (tmp_path / "out.txt").stat().st_mode & 0o777 == 0o666 & ~umask


@pytest.mark.parametrize("array", [
    np.arange(12, dtype=np.float32).reshape(3, 4), np.arange(6, dtype=">f8"), np.float64(2.5), np.zeros((0, 3)),
    np.array([True, False]), np.array(["ab", "c"]), np.arange(6.0).reshape(2, 3).T, np.arange(8)[::2],
    np.zeros(2, dtype=[("a", "<i4"), ("b", "<f4")]),
], ids=["f32", "big-endian", "scalar", "empty", "bool", "str", "fortran", "strided", "structured"])
def test_npy_members_are_what_numpy_writes(array):
    import io
    import zipfile

    from walkvae.files import write_npy_member

    buffer, expected = io.BytesIO(), io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as zf:
        write_npy_member(zf, "k", array)
    np.lib.format.write_array(expected, array, allow_pickle=False)
    assert zipfile.ZipFile(buffer).read("k.npy") == expected.getvalue()
