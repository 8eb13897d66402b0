"""BVH reading and writing: the file boundary where units and angles are converted.

Reading accepts any hierarchy depth up to ``BVHLimits.max_depth``, End Sites, any subset of position and
rotation channels per joint (so 6-channel joints such as the Bandai rig's), any rotation order per joint
(rigs that mix orders included), tabs, CRLF, lone CR, blank lines, scientific notation and trailing
spaces. Every problem with a file, whatever its bytes, is a :class:`BVHError` that names the file, the
line and what is wrong; a file beyond the :class:`BVHLimits` (depth, joints, frame rate, magnitude of
rotations and lengths) is refused the same way. The MOTION block is read from the file in chunks and
converted chunk by chunk, so peak memory is the clip's arrays plus one chunk.

Writing produces the standard layout (tabs, ``HIERARCHY`` / ``MOTION``) that Blender's importer reads.
"""

from __future__ import annotations

import functools
import io
import math
import os
import re
import stat
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import BinaryIO, NamedTuple

import numpy as np

from walkvae.errors import WalkvaeError
from walkvae.motion import quat
from walkvae.motion.skeleton import Motion, Skeleton
from walkvae.sections import field_names, strict_section

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
_CHANNEL_CASE = {c.lower(): c for c in POSITION_CHANNELS + ROTATION_CHANNELS}
CHUNK_BYTES = 1 << 18  # the MOTION block is parsed and converted this many bytes at a time
_HEADER_LINES = 8  # lines after MOTION read with the hierarchy: Frames, Frame Time and a few blank ones
_MAX_COUNT_DIGITS = 18  # a frame or channel count longer than this is refused before int() sees it
_TOO_MANY = 10**_MAX_COUNT_DIGITS


class BVHError(WalkvaeError, ValueError):
    """A BVH file that cannot be read: ``str(err)`` is ``"<file>:<line>: <what is wrong>"``."""

    def __init__(self, path: str, line: int, message: str):
        self.path, self.line, self.message = str(path), line, message
        super().__init__(f"{path}:{line}: {message}")


@dataclass(frozen=True)
class BVHLimits:
    """What a readable file may hold (``ingest.bvh`` in conf/config.yaml); beyond any limit, a file is
    a :class:`BVHError`. Lengths are in file units, before ``unit_scale``."""

    max_depth: int  # joints from the root to the deepest joint, root included
    max_joints: int
    min_fps: float  # the header's Frame Time (or an fps override) must give a rate in this range
    max_fps: float
    max_abs_rotation_deg: float  # |rotation channel|
    max_abs_length: float  # |OFFSET| and |position channel|

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            integral = f.type == "int"
            if isinstance(value, bool) or not isinstance(value, int if integral else int | float):
                raise ValueError(f"{f.name}: expected {'an integer' if integral else 'a number'}, got {value!r}")
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{f.name}: must be a finite positive number, got {value!r}")
        if self.min_fps > self.max_fps:
            raise ValueError(f"min_fps {self.min_fps:g} is above max_fps {self.max_fps:g}")

    @classmethod
    def from_config(cls, cfg: Mapping, where: str = "ingest.bvh") -> BVHLimits:
        """Limits from a conf/ mapping that sets every one of them (``ingest.bvh``)."""
        return cls(**strict_section(cfg, field_names(cls), where))

    def check_fps(self, fps: float) -> bool:
        return self.min_fps <= fps <= self.max_fps

    def fps_range(self) -> str:
        return f"{self.min_fps:g} to {self.max_fps:g} fps"


#: The limits of a file read outside the pipeline (``walkvae`` commands, benchmarks, tests): the same as
#: conf/'s ``ingest.bvh``, which the ingest stage reads (tests/test_ingest.py holds them equal).
DEFAULT_LIMITS = BVHLimits(max_depth=64, max_joints=1000, min_fps=1.0, max_fps=1000.0, max_abs_rotation_deg=1.0e5,
                           max_abs_length=1.0e6)  # fmt: skip


class _Token(NamedTuple):
    text: str
    line: int


_MOTION_LINE = re.compile(r"^[ \t]*MOTION[ \t]*\r?$", re.MULTILINE | re.IGNORECASE | re.ASCII)
_MOTION_LINE_BYTES = re.compile(rb"^[ \t]*MOTION[ \t]*\r?$", re.MULTILINE | re.IGNORECASE)
_MOTION_WORD = re.compile(r"MOTION", re.IGNORECASE | re.ASCII)
_MOTION_WORD_BYTES = re.compile(rb"MOTION", re.IGNORECASE)
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|[+-]?(nan|inf|infinity)", re.IGNORECASE | re.ASCII)
_COUNT = re.compile(r"\d+", re.ASCII)
_WORD = re.compile(r"\S+")


def _find_motion_line(data: str | bytes | bytearray, start: int = 0) -> re.Match | None:
    """``_MOTION_LINE.search(data, start)`` (its bytes twin for bytes; ``start`` at a line start): the
    line pattern tried only on the lines holding the word, which a plain search finds three times as
    fast as the line pattern scans the hierarchy before it."""
    text = isinstance(data, str)
    line, word = (_MOTION_LINE, _MOTION_WORD) if text else (_MOTION_LINE_BYTES, _MOTION_WORD_BYTES)
    for found in word.finditer(data, start):
        line_start = max(data.rfind("\n" if text else b"\n", start, found.start()) + 1, start)
        match = line.match(data, line_start)
        if match is not None:
            return match
    return None


def _parse_float(text: str) -> float | None:
    """The number a token spells in the BVH syntax (ASCII decimal or scientific notation, nan, inf),
    or ``None``; Python's ``float`` alone also takes ``1_0`` and non-ASCII digits."""
    return float(text) if _NUMBER.fullmatch(text) else None


def _parse_count(text: str) -> int | None:
    """A count written in ASCII digits, or ``None`` (``str.isdigit`` also takes ``³``, which ``int``
    refuses); a count of more digits than ``_MAX_COUNT_DIGITS`` is ``_TOO_MANY``, beyond every limit
    (``int`` refuses 4,300 digits)."""
    if not _COUNT.fullmatch(text):
        return None
    digits = text.lstrip("0") or "0"
    return int(digits) if len(digits) <= _MAX_COUNT_DIGITS else _TOO_MANY


class _Tokens:
    """The words of the hierarchy lines, produced lazily, with one word of lookahead."""

    def __init__(self, lines: list[str], stop: int, path: str, last_line: int):
        self.path, self.last_line = path, last_line
        self._words = (_Token(m.group(), i + 1) for i in range(stop) for m in _WORD.finditer(lines[i]))
        self.ahead: _Token | None = next(self._words, None)

    def error(self, message: str, line: int | None = None) -> BVHError:
        if line is None:
            line = self.ahead.line if self.ahead is not None else self.last_line
        return BVHError(self.path, line, message)

    def next(self, what: str) -> _Token:
        token = self.ahead
        if token is None:
            raise self.error(f"unexpected end of hierarchy, expected {what}")
        self.ahead = next(self._words, None)
        return token

    def expect(self, text: str) -> _Token:
        token = self.next(repr(text))
        if token.text.upper() != text.upper():
            raise self.error(f"expected {text!r}, found {token.text[:40]!r}", token.line)
        return token

    def number(self, what: str) -> float:
        token = self.next(what)
        value = _parse_float(token.text)
        if value is None:
            raise self.error(f"{what}: {token.text[:40]!r} is not a number", token.line)
        if not math.isfinite(value):
            raise self.error(f"{what}: {token.text!r} is not finite", token.line)
        return value


@dataclass
class _Joint:
    name: str
    parent: int
    offset: list[float]
    channels: tuple[str, ...]
    end_site: list[float] | None = None


def _decode(data: bytes, path: str, first_line: int = 1) -> str:
    """Text of ``data`` (whose first line is line ``first_line`` of the file): UTF-8 without NUL bytes."""
    nul = data.find(b"\x00")
    if nul >= 0:
        line = first_line + data.count(b"\n", 0, nul)
        raise BVHError(path, line, "binary data (NUL bytes), not a text BVH file")
    try:
        return data.decode("utf-8-sig") if first_line == 1 else data.decode("utf-8")  # a BOM is not text
    except UnicodeDecodeError as err:
        line = first_line + data.count(b"\n", 0, err.start)
        raise BVHError(path, line, "not UTF-8/ASCII text (binary data?)") from None


def _split_sections(text: str, path: str) -> tuple[list[str], int, str | None]:
    """Lines of the hierarchy part, the 0-based index of the ``MOTION`` line (``len(lines)``) and
    the text after the ``MOTION`` line (``None`` when there is no such line). Lines end at ``\\n``
    (a CR before it is whitespace)."""
    if not text.strip():
        raise BVHError(path, 1, "empty file")
    match = _find_motion_line(text)
    head = text if match is None else text[: match.start()]
    lines = head.split("\n")
    if match is not None:
        lines.pop()  # the empty rest of the line before MOTION
    for i, line in enumerate(lines):
        if line.strip():
            if line.split()[0].upper() != "HIERARCHY":
                raise BVHError(path, i + 1, f"expected 'HIERARCHY', found {line.strip()[:40]!r}")
            break
    if match is None:
        if lines and not lines[-1]:
            lines.pop()  # the empty rest after a final newline
        return lines, len(lines), None
    rest = text[match.end():]
    return lines, len(lines), rest[1:] if rest.startswith("\n") else rest


def _parse_channels(tokens: _Tokens, joint_name: str) -> tuple[str, ...]:
    keyword = tokens.expect("CHANNELS")
    count_token = tokens.next("channel count")
    count = _parse_count(count_token.text)
    if count is None:
        message = f"joint {joint_name!r}: channel count {count_token.text[:40]!r} is not a non-negative integer"
        raise tokens.error(message, count_token.line)
    if count > len(_CHANNEL_CASE):
        message = f"joint {joint_name!r}: channel count {count_token.text[:40]} is more than the 6 there are"
        raise tokens.error(message, count_token.line)
    channels = []
    for listed in range(count):
        token = tokens.next(f"channel name of joint {joint_name!r}")
        if token.text in ("{", "}") or token.text.upper() in ("JOINT", "END", "OFFSET", "CHANNELS"):
            message = f"joint {joint_name!r}: CHANNELS {count_token.text} but {listed} channel names follow"
            raise tokens.error(message, count_token.line)
        name = _CHANNEL_CASE.get(token.text.lower())
        if name is None:
            raise tokens.error(f"joint {joint_name!r}: unknown channel {token.text[:40]!r}", token.line)
        if name in channels:
            raise tokens.error(f"joint {joint_name!r}: channel {name} listed twice", token.line)
        channels.append(name)
    if not channels:
        raise tokens.error(f"joint {joint_name!r}: no channels", keyword.line)
    return tuple(channels)


def _parse_offset(tokens: _Tokens, owner: str, limits: BVHLimits) -> list[float]:
    keyword = tokens.expect("OFFSET")
    values = []
    for k in range(3):
        if tokens.ahead is not None and tokens.ahead.line != keyword.line:
            raise tokens.error(f"OFFSET of {owner!r} has {k} numbers, expected 3", keyword.line)
        value = tokens.number(f"OFFSET of {owner!r}")
        if abs(value) > limits.max_abs_length:
            message = f"OFFSET of {owner!r}: {value:g} is beyond ±{limits.max_abs_length:g} file units"
            raise tokens.error(message, keyword.line)
        values.append(value)
    return values


def _parse_joints(tokens: _Tokens, root_name: _Token, limits: BVHLimits) -> list[_Joint]:
    """Every joint below ``ROOT <root_name>``, depth first (an explicit stack: no recursion, so depth
    is a limit with a message, never a RecursionError)."""
    joints: list[_Joint] = []
    names: set[str] = set()
    open_joints: list[int] = []  # the joints whose '{' is not closed yet, outermost first

    def open_joint(name_token: _Token, parent: int) -> None:
        name = name_token.text
        if name in names:
            raise tokens.error(f"duplicate joint name {name!r}", name_token.line)
        if len(joints) == limits.max_joints:
            raise tokens.error(f"more than {limits.max_joints} joints", name_token.line)
        if len(open_joints) == limits.max_depth:
            raise tokens.error(f"joint {name[:40]!r} is nested deeper than {limits.max_depth} joints", name_token.line)
        tokens.expect("{")
        offset = _parse_offset(tokens, name, limits)
        channels = _parse_channels(tokens, name)
        names.add(name)
        open_joints.append(len(joints))
        joints.append(_Joint(name, parent, offset, channels))

    open_joint(root_name, -1)
    while open_joints:
        joint = joints[open_joints[-1]]
        token = tokens.next(f"'}}' closing joint {joint.name!r}")
        keyword = token.text.upper()
        if keyword == "}":
            open_joints.pop()
        elif keyword == "JOINT":
            open_joint(tokens.next("joint name"), open_joints[-1])
        elif keyword == "END":
            tokens.expect("Site")
            tokens.expect("{")
            if joint.end_site is not None:
                raise tokens.error(f"joint {joint.name!r} has two End Sites", token.line)
            joint.end_site = _parse_offset(tokens, f"End Site of {joint.name}", limits)
            tokens.expect("}")
        else:
            message = f"unexpected {token.text[:40]!r} in joint {joint.name!r} (unbalanced braces?)"
            raise tokens.error(message, token.line)
    return joints


def _parse_hierarchy(lines: list[str], motion_line: int, path: str, has_motion: bool,
                     limits: BVHLimits) -> list[_Joint]:
    """Joints of the hierarchy in ``lines[:motion_line]``; ``has_motion`` says whether a ``MOTION``
    line follows (without one, a complete hierarchy is reported as missing its motion)."""
    end_line = motion_line + 1 if has_motion else max(motion_line, 1)  # where the hierarchy stops
    tokens = _Tokens(lines, motion_line, path, end_line)
    tokens.expect("HIERARCHY")
    tokens.expect("ROOT")
    joints = _parse_joints(tokens, tokens.next("root joint name"), limits)
    if not has_motion:
        if tokens.ahead is None:
            raise BVHError(path, max(motion_line, 1), "no 'MOTION' section after the hierarchy")
        token = tokens.next("")
        raise tokens.error(f"expected 'MOTION' after the hierarchy, found {token.text[:40]!r}", token.line)
    if tokens.ahead is not None:
        token = tokens.next("")
        message = f"unexpected {token.text[:40]!r} after the root joint (unbalanced braces or a second ROOT)"
        raise tokens.error(message, token.line)
    root = joints[0]
    if not all(c in root.channels for c in POSITION_CHANNELS):
        message = f"root joint {root.name!r} lacks position channels (needs Xposition Yposition Zposition)"
        raise BVHError(path, _channels_line(lines, root.name), message)
    return joints


def _channels_line(lines: list[str], joint_name: str) -> int:
    """Line number of the first CHANNELS line after the joint's declaration (for messages)."""
    seen = False
    for i, line in enumerate(lines):
        words = line.split()
        if len(words) >= 2 and words[0].upper() in ("ROOT", "JOINT") and words[1] == joint_name:
            seen = True
        elif seen and words and words[0].upper() == "CHANNELS":
            return i + 1
    return 1


def _header_value(lines: list[str], index: int, key: str, path: str) -> str:
    if index >= len(lines):
        raise BVHError(path, len(lines), f"missing '{key}:' line after MOTION")
    line = " ".join(lines[index].split())  # any whitespace between words ("Frame\tTime:")
    if not line.lower().startswith(key.lower()):
        raise BVHError(path, index + 1, f"expected '{key}:', found {line[:40]!r}")
    value = line[len(key):].lstrip(" \t:").strip()
    if not value:
        raise BVHError(path, index + 1, f"'{key}:' has no value")
    return value


def _parse_motion_header(rest: str, motion_line: int, path: str, limits: BVHLimits) -> tuple[int, float, int]:
    """``Frames`` and ``Frame Time`` from the text after the ``MOTION`` line (1-based line
    ``motion_line + 1``). Returns frames, frame time and the 0-based line index of the first data line."""
    head = rest.split("\n", _HEADER_LINES)  # the two header lines, allowing a few blank lines between
    lines = [""] * (motion_line + 1) + (head[:-1] if len(head) > _HEADER_LINES else head)
    i = motion_line + 1
    while i < len(lines) and not lines[i].strip():
        i += 1
    frames_text = _header_value(lines, i, "Frames", path)
    frames = _parse_count(frames_text)
    if frames is None:
        raise BVHError(path, i + 1, f"frame count {frames_text[:40]!r} is not a non-negative integer")
    if frames == _TOO_MANY:
        raise BVHError(path, i + 1, f"frame count {frames_text[:40]}... is too large")
    if frames == 0:
        raise BVHError(path, i + 1, "zero frames")
    j = i + 1
    while j < len(lines) and not lines[j].strip():
        j += 1
    time_text = _header_value(lines, j, "Frame Time", path)
    frame_time = _parse_float(time_text)
    if frame_time is None:
        raise BVHError(path, j + 1, f"frame time {time_text[:40]!r} is not a number")
    if not (math.isfinite(frame_time) and frame_time > 0):
        raise BVHError(path, j + 1, f"frame time must be positive, got {time_text[:40]}")
    fps = fps_from_frame_time(frame_time)
    if not limits.check_fps(fps):
        raise BVHError(path, j + 1, f"frame time {time_text[:40]} s is {fps:.4g} fps, outside {limits.fps_range()}")
    return frames, frame_time, j + 1


@functools.lru_cache(maxsize=256)
def _columns(channels: tuple[tuple[str, ...], ...]) -> tuple[tuple[int, str], ...]:
    """``(joint, channel)`` of each value of a frame line."""
    return tuple((j, c) for j, names in enumerate(channels) for c in names)


@functools.lru_cache(maxsize=256)
def _column_bounds(channels: tuple[tuple[str, ...], ...], limits: BVHLimits) -> np.ndarray:
    """The largest magnitude each value of a frame line may have ``[C]`` (degrees or file units)."""
    bounds = [limits.max_abs_length if c in POSITION_CHANNELS else limits.max_abs_rotation_deg
              for _, c in _columns(channels)]
    return np.array(bounds)


def _value_error(path: str, line: int, frame: int, text: str, column: int, bound: float,
                 skeleton: Skeleton) -> BVHError | None:
    """What is wrong with one value of a frame line (``None`` if nothing)."""
    value = _parse_float(text)
    if value is None:
        return BVHError(path, line, f"frame {frame}: {text[:40]!r} is not a number")
    if not math.isfinite(value):
        return BVHError(path, line, f"frame {frame}: value {text[:40]!r} is not finite")
    if abs(value) > bound:
        joint, channel = _columns(skeleton.channels)[column]
        unit = "file units" if channel in POSITION_CHANNELS else "degrees"
        message = (f"frame {frame}: {channel} of joint {skeleton.names[joint]!r} is {text[:40]}, "
                   f"beyond ±{bound:g} {unit}")
        return BVHError(path, line, message)
    return None


def _locate_bad_line(piece: bytes, first: int, frame: int, frames: int, skeleton: Skeleton, limits: BVHLimits,
                     path: str) -> BVHError:
    """Slow path: the first line of a piece of the MOTION block that is wrong and why (``first``: 0-based
    index of its first line in the file; ``frame``: frames read before it)."""
    bounds = _column_bounds(skeleton.channels, limits)
    lines = piece.split(b"\n")
    if lines and not lines[-1]:
        lines.pop()
    for k, raw in enumerate(lines):
        number = first + k + 1
        text = _decode(raw, path, number)
        values = text.split()
        if not values:
            continue
        if frame == frames:
            return BVHError(path, number, f"more frame lines than 'Frames: {frames}'")
        if not text.isascii():
            bad = next(c for c in text if not c.isascii())
            return BVHError(path, number, f"frame {frame}: non-ASCII character {bad!r}")
        if "\r" in (text[:-1] if text.endswith("\r") else text):
            return BVHError(path, number, f"frame {frame}: a carriage return inside the line")
        if len(values) != len(bounds):
            return BVHError(path, number, f"frame {frame} has {len(values)} values, expected {len(bounds)}")
        for column, value in enumerate(values):
            error = _value_error(path, number, frame, value, column, bounds[column], skeleton)
            if error is not None:
                return error
        frame += 1
    return BVHError(path, first + 1, "frame values that numpy could not read")  # not expected: a backstop


def _parse_values(piece: bytes) -> np.ndarray | None:
    """Frame values ``[n, C]`` of ASCII frame lines (numpy's C parser; blank lines, tabs and trailing
    spaces allowed), or ``None`` when there is anything else."""
    if not piece.isascii():
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data"
            return np.loadtxt(io.BytesIO(piece), dtype=np.float64, comments=None, ndmin=2)
    except ValueError:
        return None


def _within(values: np.ndarray, bounds: np.ndarray) -> bool:
    """Whether every column of ``values [n, C]`` is within its ``bounds [C]`` in magnitude (NaN is not):
    first against the tightest bound over all columns, which real files pass in one reduction."""
    tightest = bounds.min()
    return bool((values.max() <= tightest and values.min() >= -tightest)  # no copy of the values
                or (np.abs(values).max(axis=0) <= bounds).all())


def _count_newlines(data: bytes) -> int:
    return int(np.count_nonzero(np.frombuffer(data, dtype=np.uint8) == ord("\n")))  # SIMD: 4x bytes.count


def _line_pieces(start: bytes | memoryview, stream: BinaryIO, size: int) -> Iterator[bytes]:
    """``start`` and then the rest of ``stream``, in pieces of about ``size`` bytes that end at a line end
    (the last one at the end of the file). Each piece is joined from views of the bytes read: one copy."""
    pending = [start]  # the bytes after the last line end seen
    while True:
        more = stream.read(size)
        if not more:
            if any(pending):
                yield b"".join(pending)
            return
        cut = more.rfind(b"\n") + 1
        if not cut:
            pending.append(more)
            continue
        read = memoryview(more)
        yield b"".join([*pending, read[:cut]])
        pending = [read[cut:]]


@functools.lru_cache(maxsize=256)
def _channel_layout(channels: tuple[tuple[str, ...], ...]):
    """Where each channel goes: position columns ``(joints, axes, columns)`` and, per rotation
    order, ``(order, joints, columns [Jo, len(order)])``, the columns as a slice when they are one run
    in order (every joint of a CMU file: the angles are then a view of the values, not a gathered copy)."""
    pos_joint, pos_axis, pos_col = [], [], []
    groups: dict[str, tuple[list[int], list[list[int]]]] = {}
    column = 0
    for j, names in enumerate(channels):
        rot_cols, order = [], ""
        for c in names:
            if c in POSITION_CHANNELS:
                pos_joint.append(j)
                pos_axis.append(POSITION_CHANNELS.index(c))
                pos_col.append(column)
            else:
                rot_cols.append(column)
                order += c[0]
            column += 1
        if order:
            joints_of_order, cols = groups.setdefault(order, ([], []))
            joints_of_order.append(j)
            cols.append(rot_cols)
    positions = tuple(np.array(a, dtype=np.int64) for a in (pos_joint, pos_axis, pos_col))
    rotations = tuple((order, np.array(js), _as_run(np.array(cols))) for order, (js, cols) in groups.items())
    return positions, rotations


def _as_run(cols: np.ndarray) -> np.ndarray | slice:
    """``cols [Jo, K]`` as the slice of the columns they are, when they are consecutive in order."""
    first = int(cols.flat[0])
    run = np.arange(first, first + cols.size)
    return slice(first, first + cols.size) if np.array_equal(cols.ravel(), run) else cols


def _channels_to_pose(skeleton: Skeleton, data: np.ndarray, unit_scale: float, rotations: np.ndarray,
                      positions: np.ndarray) -> None:
    """Frame values ``[F, C]`` (file units, degrees) into local rotations ``[F, J, 4]`` and translations
    ``[F, J, 3]`` (position channels replace the offset's component)."""
    (pos_joint, pos_axis, pos_col), groups = _channel_layout(skeleton.channels)
    positions[:] = skeleton.offsets
    positions[:, pos_joint, pos_axis] = data[:, pos_col] * unit_scale
    if len(groups) == 1 and len(groups[0][1]) == skeleton.num_joints:  # one order on every joint (CMU)
        order, _, cols = groups[0]
        quat.from_euler(_angles(data, cols, len(order)), order, degrees=True, out=rotations)
        return
    rotations[:] = quat.identity()
    for order, joint_ids, cols in groups:
        rotations[:, joint_ids] = quat.from_euler(_angles(data, cols, len(order)), order, degrees=True)


def _angles(data: np.ndarray, cols: np.ndarray | slice, per_joint: int) -> np.ndarray:
    """The angle columns of frame values ``data [F, C]`` as ``[F, Jo, per_joint]`` (a view for a run)."""
    return data[:, cols].reshape(len(data), -1, per_joint) if isinstance(cols, slice) else data[:, cols]


def _read_frames(pieces: Iterator[bytes], first: int, frames: int, capacity: int, skeleton: Skeleton,
                 unit_scale: float, limits: BVHLimits, path: str) -> tuple[np.ndarray, np.ndarray]:
    """Rotations and positions of the MOTION block, parsed and converted piece by piece (``first``:
    0-based index of its first line; ``capacity``: the most frames the rest of the file can hold)."""
    bounds = _column_bounds(skeleton.channels, limits)
    rotations = np.empty((capacity, skeleton.num_joints, 4))
    positions = np.empty((capacity, skeleton.num_joints, 3))
    filled, line, ends_with_newline = 0, first, True
    for piece in pieces:
        values = _parse_values(piece)
        count = 0 if values is None or values.size == 0 else len(values)
        if (values is None or (count and values.shape[1] != len(bounds)) or filled + count > frames
                or (count and not _within(values, bounds))):
            raise _locate_bad_line(piece, line, filled, frames, skeleton, limits, path)
        if filled + count > capacity:
            raise BVHError(path, line + 1, "the file grew while it was read")
        if count:
            _channels_to_pose(skeleton, values, unit_scale, rotations[filled : filled + count],
                              positions[filled : filled + count])
        filled += count
        line += _count_newlines(piece)
        ends_with_newline = piece.endswith(b"\n")
    if filled < frames:
        last = line if ends_with_newline else line + 1
        raise BVHError(path, last, f"file ends after {filled} frames, header says 'Frames: {frames}'")
    return rotations, positions


def _build_skeleton(joints: list[_Joint], unit_scale: float) -> Skeleton:
    return Skeleton(
        names=tuple(j.name for j in joints),
        parents=np.array([j.parent for j in joints]),
        offsets=np.array([j.offset for j in joints]) * unit_scale,
        channels=tuple(j.channels for j in joints),
        end_sites={i: np.array(j.end_site) * unit_scale for i, j in enumerate(joints) if j.end_site is not None},
    )


_HIERARCHY_CACHE: dict[tuple[BVHLimits, str], list[_Joint]] = {}
_HIERARCHY_CACHE_SIZE = 256


def _skeleton_of(lines: list[str], motion_line: int, path: str, has_motion: bool, unit_scale: float,
                 limits: BVHLimits) -> Skeleton:
    """The skeleton of a hierarchy; the text is parsed once per distinct hierarchy and limits (a corpus
    shares a few rigs). Only successful parses are cached, so every error still names its own file, and
    each call builds its own Skeleton arrays."""
    key = (limits, "\n".join(lines))
    joints = _HIERARCHY_CACHE.get(key) if has_motion else None
    if joints is None:
        joints = _parse_hierarchy(lines, motion_line, path, has_motion, limits)
        if len(_HIERARCHY_CACHE) >= _HIERARCHY_CACHE_SIZE:
            _HIERARCHY_CACHE.pop(next(iter(_HIERARCHY_CACHE)))
        _HIERARCHY_CACHE[key] = joints
    return _build_skeleton(joints, unit_scale)


def _read_head(stream: BinaryIO, start: bytes) -> tuple[bytes, int]:
    """``(data, end)``: the bytes read (``start``, and more of ``stream`` where the head goes on past
    it) and where in them the head ends: after the ``MOTION`` line and the header lines after it (or
    at the end of the file when it has no such line). Searched in ``start`` itself, which holds the
    head of every real file: only a longer head is copied into a growing buffer."""
    buf: bytes | bytearray = start
    searched, more = 0, start
    while True:
        match = _find_motion_line(buf, searched)
        if match is not None and (match.end() < len(buf) or not more):
            end = match.end()
            for _ in range(_HEADER_LINES + 1):  # the MOTION line's end, then the header lines
                end = buf.find(b"\n", end) + 1
                if not end:
                    break
            else:
                return bytes(buf), end
            searched = match.start()
        elif match is None:
            searched = buf.rfind(b"\n") + 1  # a MOTION line can only start on the last, unfinished line
        if not more:
            return bytes(buf), len(buf)
        more = stream.read(CHUNK_BYTES)
        if isinstance(buf, bytes):
            buf = bytearray(buf)  # grown in place from here on: appending to bytes would copy it each time
        buf += more


def _through_first_line_end(stream: BinaryIO, start: bytes) -> bytes:
    """``start`` and as much more of ``stream`` as it takes to see how the first line ends (LF, CRLF or a
    lone CR), or the whole file."""
    while True:
        cr = start.find(b"\r")
        if b"\n" in start or 0 <= cr < len(start) - 1:
            return start
        more = stream.read(CHUNK_BYTES)
        if not more:
            return start
        start += more


def _line_start(data: bytes, index: int) -> int:
    """Byte position where the 0-based line ``index`` of ``data`` starts (``len(data)`` past the end).
    Found back from the end, as the first frame line is among the last lines of the head it is looked
    for in (the hierarchy before it is hundreds of lines)."""
    later_line_ends = data.count(b"\n") - index  # line ends after the one that ends line index - 1
    if index == 0 or later_line_ends < 0:
        return 0 if index == 0 else len(data)
    position = len(data)
    for _ in range(later_line_ends + 1):
        position = data.rfind(b"\n", 0, position)
    return position + 1


def _read_stream(stream: BinaryIO, size: int, path: str, unit_scale: float,
                 limits: BVHLimits) -> tuple[Motion, float]:
    """The motion and header frame time of the BVH file in ``stream`` (``size`` bytes)."""
    start = _through_first_line_end(stream, stream.read(CHUNK_BYTES))
    if b"\r" in start and b"\n" not in start:  # lone-CR line ends (old Mac files): lines end at \n from here on
        data = (start + stream.read()).replace(b"\r", b"\n")
        stream, size = io.BytesIO(data), len(data)
        start = stream.read(CHUNK_BYTES)
    data, head_end = _read_head(stream, start)
    head = data[:head_end]
    text = _decode(head, path)
    lines, motion_line, after_motion = _split_sections(text, path)
    skeleton = _skeleton_of(lines, motion_line, path, after_motion is not None, unit_scale, limits)
    frames, frame_time, first = _parse_motion_header(after_motion, motion_line, path, limits)
    offset = _line_start(head, first)
    num_channels = sum(len(c) for c in skeleton.channels)
    capacity = min(frames, (size - offset + 1) // (2 * num_channels))  # a frame line is >= 2 bytes a value
    pieces = _line_pieces(memoryview(data)[offset:], stream, CHUNK_BYTES)
    rotations, positions = _read_frames(pieces, first, frames, capacity, skeleton, unit_scale, limits, path)
    motion = Motion(skeleton, rotations, positions, fps=fps_from_frame_time(frame_time), source=path)
    return motion, frame_time


def _read_guarded(stream: BinaryIO, size: int, path: str, unit_scale: float,
                  limits: BVHLimits) -> tuple[Motion, float]:
    """:func:`_read_stream`, where anything but a :class:`BVHError` is still reported as one naming the
    file (a backstop for reader bugs: such an error carries the original exception as ``__cause__``)."""
    try:
        return _read_stream(stream, size, path, unit_scale, limits)
    except BVHError:
        raise
    except OSError as err:
        raise BVHError(path, 0, f"cannot read: {err.strerror or err}") from None
    except Exception as err:  # noqa: BLE001 - the backstop
        raise BVHError(path, 0, f"unreadable ({type(err).__name__}: {err})") from err


def _check_arguments(unit_scale: float, fps: float | None, limits: BVHLimits) -> None:
    if not (isinstance(unit_scale, int | float) and math.isfinite(unit_scale) and unit_scale > 0):
        raise ValueError(f"unit_scale must be a finite positive number of metres per file unit, got {unit_scale!r}")
    if fps is not None and not (isinstance(fps, int | float) and limits.check_fps(fps)):
        raise ValueError(f"fps override {fps!r} is outside {limits.fps_range()}")


def parse_bvh_bytes(data: bytes, path: str = "<bytes>", unit_scale: float = 1.0,
                    limits: BVHLimits = DEFAULT_LIMITS) -> tuple[Motion, float]:
    """Parse the bytes of a BVH file. Returns the motion (metres if ``unit_scale`` converts to metres)
    and the frame time written in the header, in seconds."""
    _check_arguments(unit_scale, None, limits)
    return _read_guarded(io.BytesIO(data), len(data), str(path), unit_scale, limits)


def parse_bvh(text: str, path: str = "<string>", unit_scale: float = 1.0,
              limits: BVHLimits = DEFAULT_LIMITS) -> tuple[Motion, float]:
    """:func:`parse_bvh_bytes` of BVH text."""
    return parse_bvh_bytes(text.encode("utf-8", "surrogatepass"), path, unit_scale, limits)


def fps_from_frame_time(frame_time: float) -> float:
    """Frames per second of a header's frame time, snapped to the nearest integer rate when the
    header was rounded (``.0083333`` s is 120 fps, not 120.00048)."""
    fps = 1.0 / frame_time
    if not math.isfinite(fps):
        return fps
    nearest = round(fps)
    return float(nearest) if nearest > 0 and abs(fps - nearest) <= 1e-4 * fps else fps


def read_bvh(path: str | os.PathLike, unit_scale: float = 1.0, fps: float | None = None,
             limits: BVHLimits = DEFAULT_LIMITS) -> Motion:
    """Read a BVH file into a :class:`Motion`; every problem with the file is a :class:`BVHError`.

    unit_scale  metres per file unit (CMU: ``conventions.CMU_UNIT_M``, centimetres: 0.01)
    fps         overrides the header's frame time when the header is known to be wrong
    limits      what a readable file may hold (depth, joints, frame rate, magnitudes)
    """
    _check_arguments(unit_scale, fps, limits)
    path = Path(path)
    try:
        fh = open(path, "rb")  # noqa: SIM115 - closed below
    except OSError as err:
        raise BVHError(str(path), 0, f"cannot open: {err.strerror}") from None
    with fh:
        info = os.fstat(fh.fileno())
        if not stat.S_ISREG(info.st_mode):
            raise BVHError(str(path), 0, "not a regular file")
        motion, _ = _read_guarded(fh, info.st_size, str(path), unit_scale, limits)
    return motion if fps is None else motion.with_values(fps=float(fps))


def _format_numbers(values: np.ndarray) -> str:
    """Six decimals, never ``-0.000000`` (so that re-writing a re-read file gives the same text)."""
    return " ".join(f"{v:.6f}" for v in (np.round(np.asarray(values, dtype=np.float64), 6) + 0.0).tolist())


def _hierarchy_lines(skeleton: Skeleton, unit_scale: float) -> list[str]:
    lines = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        indent = "\t" * depth
        keyword = "ROOT" if j == 0 else "JOINT"
        lines.append(f"{indent}{keyword} {skeleton.names[j]}")
        lines.append(f"{indent}{{")
        lines.append(f"{indent}\tOFFSET {_format_numbers(skeleton.offsets[j] / unit_scale)}")
        channels = skeleton.channels[j]
        lines.append(f"{indent}\tCHANNELS {len(channels)} {' '.join(channels)}")
        for child in skeleton.children(j):
            emit(child, depth + 1)
        if j in skeleton.end_sites:
            lines.append(f"{indent}\tEnd Site")
            lines.append(f"{indent}\t{{")
            lines.append(f"{indent}\t\tOFFSET {_format_numbers(skeleton.end_sites[j] / unit_scale)}")
            lines.append(f"{indent}\t}}")
        lines.append(f"{indent}}}")

    emit(0, 0)
    return lines


def _pose_to_channels(motion: Motion, unit_scale: float) -> np.ndarray:
    skeleton = motion.skeleton
    columns = []
    for j, channels in enumerate(skeleton.channels):
        order = skeleton.rotation_order(j)
        eulers = np.rad2deg(quat.to_euler(motion.rotations[:, j], order.ljust(3, "X")[:3])) if len(order) == 3 else None
        if order and len(order) < 3:
            full = order + "".join(a for a in "XYZ" if a not in order)
            eulers = np.rad2deg(quat.to_euler(motion.rotations[:, j], full))
        rot_index = 0
        for c in channels:
            if c in POSITION_CHANNELS:
                columns.append(motion.positions[:, j, POSITION_CHANNELS.index(c)] / unit_scale)
            else:
                columns.append(eulers[:, rot_index])
                rot_index += 1
    return np.stack(columns, axis=1)


def format_bvh(motion: Motion, unit_scale: float = 1.0) -> str:
    """BVH text of a motion; ``unit_scale`` is metres per file unit, as in :func:`read_bvh`."""
    lines = _hierarchy_lines(motion.skeleton, unit_scale)
    lines += ["MOTION", f"Frames: {motion.num_frames}", f"Frame Time: {1.0 / motion.fps:.8f}"]
    data = _pose_to_channels(motion, unit_scale)
    lines += [_format_numbers(row) for row in data]
    return "\n".join(lines) + "\n"


def write_bvh(motion: Motion, path: str | os.PathLike, unit_scale: float = 1.0) -> None:
    """Write a motion as BVH atomically (temporary file, then rename)."""
    from walkvae.files import atomic_write_text

    atomic_write_text(Path(path), format_bvh(motion, unit_scale))
