"""Fuzzing the BVH reader, and its cost on hostile inputs, in one run.

1. ``--inputs`` mutated files (fixed ``--seed``) built from the files of ``tests/data/bad_bvh`` (each
   one edit from a good file) and a good file with mixed rotation orders: bytes flipped, spans deleted
   or repeated, lines swapped, and tokens that once broke the reader (``³``, 5,000 digits, ``1e-310``,
   ``1e308``, NaN, deep nesting ...) inserted or swapped for numbers. Every input must either load as
   a Motion with finite values within the limits or raise a ``BVHError``. Prints the counts: ``loaded``,
   ``rejected`` (BVHError), ``backstop`` (a BVHError the reader's last-resort catch made from another
   exception: a bug) and ``crash`` (any other exception: a bug); target 0 backstops and 0 crashes.
2. Cost: 20,000 sibling joints (the duplicate-name scan once took 11 s), a hierarchy 1,000 deep, and a
   valid 50 MB file (peak memory of reading it, traced and as RSS growth of a fresh process; target
   <= 3x the file size).

    .venv/bin/python bench/fuzz.py [--inputs 100000] [--seed 0] [--no-cost]

``tests/test_bvh_fuzz.py`` runs part 1 on a few thousand inputs in CI.
"""

from __future__ import annotations

import argparse
import collections
import math
import subprocess
import sys
import tempfile
import time
import tracemalloc
from dataclasses import replace
from pathlib import Path

import numpy as np

from walkvae.motion.bvh import DEFAULT_LIMITS, BVHError, BVHLimits, parse_bvh_bytes, read_bvh

CORPUS = Path(__file__).resolve().parents[1] / "tests" / "data" / "bad_bvh"
MAX_SEED_BYTES = 20_000  # the large reproducers (deep hierarchy, many joints) are left out of the seeds
GOOD_SHARE = 0.75  # of the inputs mutated from a readable file (the rest from a broken one)

#: A readable seed: joints with different rotation orders, a joint with 2 channels, one with 6.
MIXED_ORDERS = (Path(__file__).resolve().parents[1] / "tests" / "data" / "good_bvh" / "mixed_orders.bvh").read_bytes()

# Tokens that broke the reader once, or sit on an edge of its grammar or limits.
TOKENS = [
    "³", "¹", "٣", "½", "1_0", "0x10", "1d5", "9" * 5000, "99999999999999999999", "1e-310", "1e308", "-1e308",
    "1e999", "nan", "-inf", "Infinity", "1000", "0.001", "0.0009", "1e5", "100001", "-0", "+.5", "5.",
    "{", "}", "JOINT", "ROOT", "End", "Site", "End Site", "OFFSET", "CHANNELS", "CHANNELS 7", "CHANNELS 0",
    "Xposition", "Zrotation", "MOTION", "Frames:", "Frame Time:", "HIERARCHY", "\x00", "\xff", "\ufeff",
    "\r", "\r\n", "\n", "\t", " ", "\u00a0", "\u2003", "\x0b", "\x1c", ",", ";", "#",
]


NUMBERS = ["0", "-0", "+.5", "5.", "1e5", "-1e5", "100001", "99999.9", "1e-300", "1e6", "1000001", "0.001",
           "0.0009999", "1.0e+01", "-2.5E-3", "360", "-720"]


def seed_inputs() -> tuple[list[bytes], list[bytes]]:
    """``(good, bad)``: readable files (a mixed-order rig, the corpus's base file, each also with CRLF line
    ends) and the small files of the broken-file corpus."""
    base = (CORPUS / "frame_count_too_low.bvh").read_bytes().replace(b"Frames: 1", b"Frames: 2")
    good = [MIXED_ORDERS, base]
    good += [g.replace(b"\n", b"\r\n") for g in good]
    bad = [p.read_bytes() for p in sorted(CORPUS.glob("*.bvh")) if p.stat().st_size <= MAX_SEED_BYTES]
    return good, bad


def _nested_joints(rng: np.random.Generator) -> bytes:
    depth = int(rng.choice([10, 65, 300, 1200]))
    joint = b"JOINT n%d { OFFSET 0 1 0 CHANNELS 1 Xrotation\n"
    return b"".join(joint % k for k in range(depth)) + b"}\n" * int(rng.integers(0, depth + 2))


def mutate(data: bytes, rng: np.random.Generator) -> bytes:
    """One to four random edits of ``data`` (one, most often)."""
    out = bytearray(data)
    for _ in range(int(rng.choice([1, 1, 1, 2, 2, 3, 4]))):
        kind = int(rng.integers(0, 9))
        at = int(rng.integers(0, len(out) + 1))
        if kind == 0 and out:  # flip a byte
            out[min(at, len(out) - 1)] = int(rng.integers(0, 256))
        elif kind == 1:  # delete a span
            del out[at : at + int(rng.integers(1, 64))]
        elif kind == 2:  # repeat a span
            span = bytes(out[at : at + int(rng.integers(1, 200))])
            out[at:at] = span * int(rng.integers(1, 4))
        elif kind == 3:  # insert a token
            out[at:at] = str(rng.choice(TOKENS)).encode("utf-8")
        elif kind == 4:  # swap a number (or word) for a token
            words = bytes(out).split(b" ")
            k = int(rng.integers(0, len(words)))
            words[k] = str(rng.choice(TOKENS)).encode("utf-8") + (b"\n" if words[k].endswith(b"\n") else b"")
            out = bytearray(b" ".join(words))
        elif kind == 5:  # swap two lines
            lines = bytes(out).split(b"\n")
            i, j = rng.integers(0, len(lines), size=2)
            lines[i], lines[j] = lines[j], lines[i]
            out = bytearray(b"\n".join(lines))
        elif kind == 6:  # nest joints deeply
            out[at:at] = _nested_joints(rng)
        elif kind == 7:  # cut the file short
            del out[at:]
        else:  # swap a number for another
            words = bytes(out).split(b" ")
            k = int(rng.integers(0, len(words)))
            words[k] = str(rng.choice(NUMBERS)).encode() + (b"\n" if words[k].endswith(b"\n") else b"")
            out = bytearray(b" ".join(words))
    return bytes(out)


def check(data: bytes, limits: BVHLimits = DEFAULT_LIMITS) -> tuple[str, str]:
    """``(outcome, detail)`` of reading ``data``: loaded, rejected (detail: the message), backstop or crash."""
    try:
        motion, frame_time = parse_bvh_bytes(data, "fuzz.bvh", limits=limits)
    except BVHError as err:
        if err.__cause__ is not None:  # the reader's last-resort catch turned another exception into this
            return "backstop", f"{type(err.__cause__).__name__}: {err}"
        if not str(err).startswith("fuzz.bvh:") or not err.message:
            return "crash", f"BVHError without file and message: {err!r}"
        return "rejected", err.message
    except Exception as err:  # noqa: BLE001 - the bug being looked for
        return "crash", f"{type(err).__name__}: {err}"
    finite = np.isfinite(motion.rotations).all() and np.isfinite(motion.positions).all()
    if not finite or not limits.check_fps(motion.fps) or not math.isfinite(frame_time) or motion.num_frames < 1:
        return "crash", f"loaded an impossible motion: finite {finite}, fps {motion.fps}, frames {motion.num_frames}"
    return "loaded", ""


def fuzz(inputs: int, seed: int) -> tuple[collections.Counter, dict[str, list[tuple[bytes, str]]]]:
    """Counts of each outcome over ``inputs`` mutated files, and up to 3 examples of the bad ones."""
    rng = np.random.default_rng(seed)
    good, bad = seed_inputs()
    counts: collections.Counter = collections.Counter()
    examples: dict[str, list[tuple[bytes, str]]] = collections.defaultdict(list)
    for _ in range(inputs):
        seeds = good if rng.random() < GOOD_SHARE else bad
        data = mutate(seeds[int(rng.integers(0, len(seeds)))], rng)
        outcome, detail = check(data)
        counts[outcome] += 1
        if outcome in ("backstop", "crash") and len(examples[outcome]) < 3:
            examples[outcome].append((data, detail))
    return counts, examples


def sibling_joints(count: int) -> bytes:
    joint = b"\tJOINT J%d\n\t{\n\t\tOFFSET 0 1 0\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t}\n"
    body = b"".join(joint % k for k in range(1, count))
    zeros = b" ".join([b"0"] * (6 + 3 * (count - 1)))
    return (b"HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation "
            b"Xrotation\n" + body + b"}\nMOTION\nFrames: 1\nFrame Time: 0.01\n" + zeros + b"\n")


def write_long_file(path: Path, megabytes: float, joints: int = 31, seed: int = 0) -> int:
    """A valid BVH file of about ``megabytes`` MB: CMU-like (root 6 channels, ``joints - 1`` joints of 3
    rotations, values with 6 significant digits). Returns its frame count."""
    rng = np.random.default_rng(seed)
    joint = "JOINT J{}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Zrotation Yrotation Xrotation\n"
    chain = "".join(joint.format(k) for k in range(1, joints))
    head = ("HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation "
            "Xrotation\n" + chain + "End Site\n{\nOFFSET 0 1 0\n}\n" + "}\n" * joints)
    block = rng.uniform(-170, 170, size=(1000, 6 + 3 * (joints - 1)))
    rows = "".join(" ".join(f"{v:.4f}" for v in row) + "\n" for row in block)
    repeats = max(1, int(megabytes * 1e6 / len(rows)))
    with open(path, "w") as fh:
        fh.write(f"{head}MOTION\nFrames: {1000 * repeats}\nFrame Time: 0.0083333\n")
        for _ in range(repeats):
            fh.write(rows)
    return 1000 * repeats


# Peak RSS (Linux VmHWM) of a fresh process before and after reading a file; the high-water mark is reset
# first, since a child starts with its parent's.
RSS_PROBE = """
import sys
from walkvae.motion.bvh import read_bvh

def peak_rss():
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) * 1024 for line in fh if line.startswith("VmHWM:"))

with open("/proc/self/clear_refs", "w") as fh:
    fh.write("5")
before = peak_rss()
motion = read_bvh(sys.argv[1])
print(before, peak_rss(), motion.rotations.nbytes + motion.positions.nbytes)
"""


def cost_figures() -> None:
    limits = replace(DEFAULT_LIMITS, max_joints=20_000, max_depth=2_000)
    wide = sibling_joints(20_000)
    t0 = time.process_time()
    motion, _ = parse_bvh_bytes(wide, "wide.bvh", limits=limits)
    print(f"20,000 sibling joints ({len(wide) / 1e6:.1f} MB): {time.process_time() - t0:.2f} CPU s "
          f"({motion.skeleton.num_joints} joints read)")
    deep = (CORPUS / "deep_hierarchy.bvh").read_bytes()
    t0 = time.process_time()
    motion, _ = parse_bvh_bytes(deep, "deep.bvh", limits=limits)
    print(f"hierarchy 1,000 deep: {time.process_time() - t0:.3f} CPU s ({motion.skeleton.num_joints} joints read)")
    with tempfile.TemporaryDirectory(prefix="walkvae-bench-fuzz-") as tmp:
        path = Path(tmp) / "long.bvh"
        frames = write_long_file(path, 50)
        size = path.stat().st_size
        t0 = time.process_time()
        tracemalloc.start()
        motion = read_bvh(path)
        traced = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        seconds = time.process_time() - t0
        probe = subprocess.run([sys.executable, "-c", RSS_PROBE, str(path)], capture_output=True, text=True,
                               check=True)
        before, after, arrays = (int(v) for v in probe.stdout.split())
    print(f"valid file of {size / 2**20:.1f} MiB ({frames} frames, 31 joints): read in {seconds:.2f} CPU s "
          "(traced run)")
    print(f"  peak traced memory {traced / 2**20:.1f} MiB = {traced / size:.2f}x the file (target <= 3x); "
          f"the motion's float64 arrays alone are {arrays / 2**20:.1f} MiB = {arrays / size:.2f}x")
    print(f"  fresh process: peak RSS grows {(after - before) / 2**20:.1f} MiB while reading = "
          f"{(after - before) / size:.2f}x the file")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--inputs", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-cost", action="store_true", help="skip the hostile-input cost figures")
    args = parser.parse_args()
    t0 = time.perf_counter()
    counts, examples = fuzz(args.inputs, args.seed)
    seconds = time.perf_counter() - t0
    print(f"{args.inputs} mutated inputs (seed {args.seed}) in {seconds:.1f} s ({args.inputs / seconds:.0f}/s)")
    for outcome in ("loaded", "rejected", "backstop", "crash"):
        print(f"  {outcome:9s} {counts[outcome]:7d}")
    for outcome, cases in examples.items():
        for data, detail in cases:
            print(f"  {outcome}: {detail[:200]}\n    input: {data[:300]!r}")
    if not args.no_cost:
        print()
        cost_figures()
    return 1 if counts["backstop"] or counts["crash"] else 0


if __name__ == "__main__":
    sys.exit(main())
