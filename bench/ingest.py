"""Benchmark: ingest (+ FK of every frame) on every BVH file of ../shared/mocap/cmu, against the floor
and peer libraries, in one run.

Timed, each over the same files, in CPU seconds of this process and wall seconds (best of ``--repeat``
rounds that interleave the methods; the machine may be shared, so the ratios use CPU time):
- floor (loadtxt): read each file and float-parse its MOTION block with ``np.loadtxt`` (numpy's C parser);
- floor (split):   the same with ``np.array(block.split(), float)``;
- walkvae read:    ``read_bvh`` (hierarchy, values, Euler → quaternions, metres);
- walkvae ingest:  the ingest library on the whole folder (every file selected, T-pose detection, clip
                   store written to a temporary folder; the previous round's store is deleted before the
                   clock starts, as ``dvc repro`` deletes a stage's outputs before running it: on a disk
                   mounted with ``discard`` freeing 100 MB costs the deleting process ~0.04 s);
- walkvae ingest + FK: the same with FK (global rotations and positions) of every stored frame in the pass;
- pybvh read (+ its joint positions), bvhio read.
Prints frames/s and the ratio to each floor, then peak memory of one ingest pass (tracemalloc, numpy
included) next to the largest file and the process's peak RSS. Figures only, no assertions.

    .venv/bin/python bench/ingest.py [--mocap ../shared/mocap] [--repeat 3] [--no-peers]
"""

from __future__ import annotations

import argparse
import io
import resource
import shutil
import sys
import tempfile
import time
import tracemalloc
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from walkvae.cli import FILES_SOURCE, project_params
from walkvae.config import PROJECT_ROOT
from walkvae.data.ingest import Source, ingest_source, tpose_settings
from walkvae.motion.bvh import read_bvh
from walkvae.motion.conventions import CMU_UNIT_M
from walkvae.motion.fk import motion_fk


def motion_block(data: bytes) -> bytes:
    """The frame lines of a BVH file (everything after the ``Frame Time`` line)."""
    start = data.find(b"Frame Time")
    return data[data.index(b"\n", start) + 1 :]


def floor_loadtxt(files: list[Path]) -> int:
    frames = 0
    for f in files:
        frames += len(np.loadtxt(io.BytesIO(motion_block(f.read_bytes())), comments=None, ndmin=2))
    return frames


def floor_split(files: list[Path]) -> int:
    frames = 0
    for f in files:
        block = motion_block(f.read_bytes())
        np.array(block.split(), dtype=np.float64)
        frames += sum(1 for line in block.splitlines() if line.strip())
    return frames


def walkvae_read(files: list[Path]) -> int:
    return sum(read_bvh(f, CMU_UNIT_M).num_frames for f in files)


def all_files_source(root: Path) -> Source:
    return Source.from_config("bench", {**FILES_SOURCE, "root": str(root), "rig": "cmu_motionbuilder",
                                        "unit_scale": CMU_UNIT_M})


def walkvae_ingest(root: Path, out: Path, visit=None) -> int:
    tpose = tpose_settings(project_params()["ingest"])  # the ingest stage's T-pose settings
    section = ingest_source(all_files_source(root), out, tpose, log=io.StringIO(), visit=visit)
    return section["frames"] + sum(e["tpose_dropped"] for e in section["files"] if e["status"] == "ok")


def walkvae_ingest_fk(root: Path, out: Path) -> int:
    """Ingest with the global positions of every stored frame computed in the same pass."""
    return walkvae_ingest(root, out, visit=motion_fk)


def pybvh_read(files: list[Path], with_fk: bool) -> int:
    import pybvh

    frames = 0
    for f in files:
        b = pybvh.read_bvh_file(f, world_up="+y")
        if with_fk:
            b.joint_positions()
        frames += b.frame_count
    return frames


def bvhio_read(files: list[Path]) -> int:
    import bvhio

    return sum(bvhio.readAsBvh(str(f)).FrameCount for f in files)


def timed(fn: Callable[[], int]) -> tuple[float, float, int]:
    """``(cpu seconds, wall seconds, frames)`` of one call (CPU time of this process: on a shared machine
    it leaves out the time spent waiting for a core)."""
    c0, w0 = time.process_time(), time.perf_counter()
    frames = fn()
    return time.process_time() - c0, time.perf_counter() - w0, frames


def peak_traced_mb(fn: Callable[[], object]) -> float:
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mocap", type=Path, default=PROJECT_ROOT.parent / "shared" / "mocap")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-peers", action="store_true", help="skip pybvh and bvhio (bvhio takes ~20 s)")
    args = parser.parse_args()
    root = args.mocap / "cmu"
    files = sorted(root.glob("*.bvh"))
    if not files:
        print(f"no BVH files in {root}", file=sys.stderr)
        return 1
    total_mb = sum(f.stat().st_size for f in files) / 2**20
    largest = max(files, key=lambda f: f.stat().st_size)
    tmp = Path(tempfile.mkdtemp(prefix="walkvae-bench-ingest-"))
    out = tmp / "cmu.npz"
    warnings.simplefilter("ignore")
    for f in files:  # warm the page cache so the first method does not pay for the disk
        f.read_bytes()

    runs: list[tuple[str, Callable[[], int]]] = [
        ("floor: np.loadtxt of MOTION", lambda: floor_loadtxt(files)),
        ("floor: np.array(split) of MOTION", lambda: floor_split(files)),
        ("walkvae read_bvh", lambda: walkvae_read(files)),
        ("walkvae ingest (store written)", lambda: walkvae_ingest(root, out)),
        ("walkvae ingest + FK every frame", lambda: walkvae_ingest_fk(root, out)),
    ]
    if not args.no_peers:
        runs += [
            ("pybvh 0.9 read", lambda: pybvh_read(files, with_fk=False)),
            ("pybvh 0.9 read + joint_positions", lambda: pybvh_read(files, with_fk=True)),
            ("bvhio readAsBvh", lambda: bvhio_read(files)),
        ]
    print(f"{len(files)} files, {total_mb:.1f} MiB in {root}")
    results: dict[str, tuple[float, float, int]] = {}
    for _ in range(args.repeat):  # rounds interleave the methods, so a busy spell hits them all alike
        for name, fn in runs:
            if name.startswith("bvhio") and name in results:
                continue  # slow: once is enough
            out.unlink(missing_ok=True)  # as dvc repro removes a stage's outputs before running it
            cpu, wall, frames = timed(fn)
            best = results.get(name, (float("inf"), float("inf"), 0))
            results[name] = (min(cpu, best[0]), min(wall, best[1]), frames)
    print(f"  {'':36s} {'CPU s':>7s} {'wall s':>7s} {'frames':>7s}  {'frames/CPU s':>12s}")
    for name, (cpu, wall, frames) in results.items():
        print(f"  {name:36s} {cpu:7.3f} {wall:7.3f} {frames:7d}  {frames / cpu:12.0f}")
    floors = {k: v[0] for k, v in results.items() if k.startswith("floor")}
    print("\nratio of CPU time to each floor (1.0 = as fast as numpy parsing the numbers alone; target <= 1.5)")
    print(f"  {'':36s} " + "  ".join(f"{k.split(': ')[1][:18]:>18s}" for k in floors))
    for name, (seconds, _, _) in results.items():
        if not name.startswith("floor"):
            print(f"  {name:36s} " + "  ".join(f"{seconds / f:18.2f}" for f in floors.values()))

    ingest_peak = peak_traced_mb(lambda: walkvae_ingest(root, out))
    alone = tmp / "largest"
    alone.mkdir()
    (alone / largest.name).symlink_to(largest)
    largest_peak = peak_traced_mb(lambda: walkvae_ingest(alone, tmp / "largest.npz"))
    biggest = read_bvh(largest, CMU_UNIT_M)
    arrays_mb = (biggest.rotations.nbytes + biggest.positions.nbytes) / 2**20
    print(f"\npeak memory of one ingest pass (tracemalloc, numpy included): {ingest_peak:.1f} MiB over all "
          f"{len(files)} files, {largest_peak:.1f} MiB ingesting the largest file alone")
    print(f"largest file {largest.name}: {largest.stat().st_size / 2**20:.2f} MiB on disk, {biggest.num_frames} "
          f"frames, {arrays_mb:.1f} MiB as float64 rotations + positions; all files together {total_mb:.1f} MiB")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"process peak RSS (whole run, peers included): {rss:.0f} MiB")
    shutil.rmtree(tmp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
