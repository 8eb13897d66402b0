"""BVH reading and writing: the file boundary where units and angles are converted.

Reading accepts any hierarchy depth, End Sites, any subset of position and rotation channels per
joint (so 6-channel joints such as the Bandai rig's), any rotation order per joint (rigs that mix
orders included), tabs, CRLF, blank lines, scientific notation and trailing spaces. Every problem is a
:class:`BVHError` that names the file, the line and what is wrong.

Writing produces the standard layout (tabs, ``HIERARCHY`` / ``MOTION``) that Blender's importer reads.
"""

from __future__ import annotations

import functools
import io
import os
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from walkvae.motion import quat
from walkvae.motion.skeleton import Motion, Skeleton

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
_CHANNEL_CASE = {c.lower(): c for c in POSITION_CHANNELS + ROTATION_CHANNELS}


class BVHError(ValueError):
    """A BVH file that cannot be read: ``str(err)`` is ``"<file>:<line>: <what is wrong>"``."""

    def __init__(self, path: str, line: int, message: str):
        self.path, self.line, self.message = str(path), line, message
        super().__init__(f"{path}:{line}: {message}")


class _Token(NamedTuple):
    text: str
    line: int


_MOTION_LINE = re.compile(r"^[ \t]*MOTION[ \t]*\r?$", re.MULTILINE | re.IGNORECASE)
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|[+-]?(nan|inf|infinity)", re.IGNORECASE)


class _Tokens:
    def __init__(self, tokens: list[_Token], path: str, last_line: int):
        self.tokens, self.pos, self.path, self.last_line = tokens, 0, path, last_line

    def error(self, message: str, line: int | None = None) -> BVHError:
        if line is None:
            line = self.tokens[self.pos].line if self.pos < len(self.tokens) else self.last_line
        return BVHError(self.path, line, message)

    def next(self, what: str) -> _Token:
        if self.pos >= len(self.tokens):
            raise self.error(f"unexpected end of hierarchy, expected {what}")
        token = self.tokens[self.pos]
        self.pos += 1
        return token

    def peek(self) -> str | None:
        return self.tokens[self.pos].text if self.pos < len(self.tokens) else None

    def expect(self, text: str) -> _Token:
        token = self.next(repr(text))
        if token.text.upper() != text.upper():
            raise self.error(f"expected {text!r}, found {token.text!r}", token.line)
        return token

    def number(self, what: str) -> float:
        token = self.next(what)
        try:
            value = float(token.text)
        except ValueError:
            raise self.error(f"{what}: {token.text!r} is not a number", token.line) from None
        if not np.isfinite(value):
            raise self.error(f"{what}: {token.text!r} is not finite", token.line)
        return value


@dataclass
class _Joint:
    name: str
    parent: int
    offset: list[float]
    channels: tuple[str, ...]
    end_site: list[float] | None = None


def _decode(data: bytes, path: str) -> str:
    nul = data.find(b"\x00")
    if nul >= 0:
        raise BVHError(path, data.count(b"\n", 0, nul) + 1, "binary data (NUL bytes), not a text BVH file")
    try:
        return data.decode("utf-8-sig")  # a byte-order mark is not part of the text
    except UnicodeDecodeError as err:
        line = data[: err.start].count(b"\n") + 1
        raise BVHError(path, line, "not UTF-8/ASCII text (binary data?)") from None


def _normalize_newlines(text: str) -> str:
    """Lone-CR line ends (old Mac files) as ``\\n``, so that line numbers are counts of ``\\n``. CRLF
    stays: a trailing ``\\r`` is whitespace to every step of the parser (and copying the frames of a
    large file only to drop it would cost as much as parsing them)."""
    return text.replace("\r", "\n") if "\r" in text and "\n" not in text else text


def _split_sections(text: str, path: str) -> tuple[list[str], int, str | None]:
    """Lines of the hierarchy part, the 0-based index of the ``MOTION`` line (``len(lines)``) and
    the text after the ``MOTION`` line (``None`` when there is no such line). Lines end at ``\\n``
    (a CR before it is whitespace)."""
    if not text.strip():
        raise BVHError(path, 1, "empty file")
    match = _MOTION_LINE.search(text)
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


def _tokenize(lines: list[str], start: int, stop: int) -> list[_Token]:
    return [_Token(t, i + 1) for i in range(start, stop) if lines[i] for t in lines[i].split()]


def _parse_channels(tokens: _Tokens, joint_name: str) -> tuple[str, ...]:
    keyword = tokens.expect("CHANNELS")
    count_token = tokens.next("channel count")
    if not count_token.text.isdigit():
        message = f"joint {joint_name!r}: channel count {count_token.text!r} is not a non-negative integer"
        raise tokens.error(message, count_token.line)
    channels = []
    for listed in range(int(count_token.text)):
        token = tokens.next(f"channel name of joint {joint_name!r}")
        if token.text in ("{", "}") or token.text.upper() in ("JOINT", "END", "OFFSET", "CHANNELS"):
            message = f"joint {joint_name!r}: CHANNELS {count_token.text} but {listed} channel names follow"
            raise tokens.error(message, count_token.line)
        name = _CHANNEL_CASE.get(token.text.lower())
        if name is None:
            raise tokens.error(f"joint {joint_name!r}: unknown channel {token.text!r}", token.line)
        if name in channels:
            raise tokens.error(f"joint {joint_name!r}: channel {name} listed twice", token.line)
        channels.append(name)
    if not channels:
        raise tokens.error(f"joint {joint_name!r}: no channels", keyword.line)
    return tuple(channels)


def _parse_offset(tokens: _Tokens, owner: str) -> list[float]:
    keyword = tokens.expect("OFFSET")
    values = []
    for k in range(3):
        if tokens.pos < len(tokens.tokens) and tokens.tokens[tokens.pos].line != keyword.line:
            raise tokens.error(f"OFFSET of {owner!r} has {k} numbers, expected 3", keyword.line)
        values.append(tokens.number(f"OFFSET of {owner!r}"))
    return values


def _parse_joint(tokens: _Tokens, joints: list[_Joint], parent: int, name_token: _Token) -> None:
    name = name_token.text
    if any(j.name == name for j in joints):
        raise tokens.error(f"duplicate joint name {name!r}", name_token.line)
    tokens.expect("{")
    offset = _parse_offset(tokens, name)
    channels = _parse_channels(tokens, name)
    index = len(joints)
    joints.append(_Joint(name, parent, offset, channels))
    while True:
        token = tokens.next(f"'}}' closing joint {name!r}")
        keyword = token.text.upper()
        if keyword == "}":
            return
        if keyword == "JOINT":
            _parse_joint(tokens, joints, index, tokens.next("joint name"))
        elif keyword == "END":
            tokens.expect("Site")
            tokens.expect("{")
            if joints[index].end_site is not None:
                raise tokens.error(f"joint {name!r} has two End Sites", token.line)
            joints[index].end_site = _parse_offset(tokens, f"End Site of {name}")
            tokens.expect("}")
        else:
            raise tokens.error(f"unexpected {token.text!r} in joint {name!r} (unbalanced braces?)", token.line)


def _parse_hierarchy(lines: list[str], motion_line: int, path: str, has_motion: bool = True) -> list[_Joint]:
    """Joints of the hierarchy in ``lines[:motion_line]``; ``has_motion`` says whether a ``MOTION``
    line follows (without one, a complete hierarchy is reported as missing its motion)."""
    end_line = motion_line + 1 if has_motion else max(motion_line, 1)  # where the hierarchy stops
    tokens = _Tokens(_tokenize(lines, 0, motion_line), path, end_line)
    tokens.expect("HIERARCHY")
    tokens.expect("ROOT")
    joints: list[_Joint] = []
    _parse_joint(tokens, joints, -1, tokens.next("root joint name"))
    extra = tokens.peek()
    if not has_motion:
        if extra is None:
            raise BVHError(path, max(motion_line, 1), "no 'MOTION' section after the hierarchy")
        token = tokens.next("")
        raise tokens.error(f"expected 'MOTION' after the hierarchy, found {token.text[:40]!r}", token.line)
    if extra is not None:
        token = tokens.next("")
        message = f"unexpected {token.text!r} after the root joint (unbalanced braces or a second ROOT)"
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


def _parse_motion_header(rest: str, motion_line: int, path: str) -> tuple[int, float, int, str]:
    """``Frames`` and ``Frame Time`` from the text after the ``MOTION`` line (1-based line
    ``motion_line + 1``). Returns frames, frame time, the 0-based line index of the first data line
    and the text from there on."""
    head = rest.split("\n", 8)  # the two header lines, allowing a few blank lines between
    lines = [""] * (motion_line + 1) + head[:-1] if len(head) > 8 else [""] * (motion_line + 1) + head
    i = motion_line + 1
    while i < len(lines) and not lines[i].strip():
        i += 1
    frames_text = _header_value(lines, i, "Frames", path)
    if not frames_text.isdigit():
        raise BVHError(path, i + 1, f"frame count {frames_text!r} is not a non-negative integer")
    frames = int(frames_text)
    if frames == 0:
        raise BVHError(path, i + 1, "zero frames")
    j = i + 1
    while j < len(lines) and not lines[j].strip():
        j += 1
    time_text = _header_value(lines, j, "Frame Time", path)
    try:
        frame_time = float(time_text)
    except ValueError:
        raise BVHError(path, j + 1, f"frame time {time_text!r} is not a number") from None
    if not np.isfinite(frame_time) or frame_time <= 0:
        raise BVHError(path, j + 1, f"frame time must be positive, got {time_text}")
    consumed = j - motion_line  # lines of ``rest`` up to and including Frame Time
    block = rest.split("\n", consumed)
    return frames, frame_time, j + 1, block[consumed] if len(block) > consumed else ""


def _locate_bad_line(block: str, first: int, num_channels: int, frames: int, path: str) -> BVHError:
    """Slow path: find the first data line that is wrong and say why (``first``: 0-based index of
    the block's first line in the file)."""
    frame = 0
    lines = block.split("\n")
    if lines and not lines[-1]:
        lines.pop()
    for k, line in enumerate(lines):
        values = line.split()
        if not values:
            continue
        number = first + k + 1
        if frame == frames:
            return BVHError(path, number, f"more frame lines than 'Frames: {frames}'")
        if len(values) != num_channels:
            return BVHError(path, number, f"frame {frame} has {len(values)} values, expected {num_channels}")
        for v in values:
            if not _NUMBER.fullmatch(v):
                return BVHError(path, number, f"frame {frame}: {v[:40]!r} is not a number")
            if not np.isfinite(float(v)):
                return BVHError(path, number, f"frame {frame}: value {v!r} is not finite")
        frame += 1
    return BVHError(path, first + len(lines), f"file ends after {frame} frames, header says 'Frames: {frames}'")


def _parse_frames(block: str, first: int, num_channels: int, frames: int, path: str) -> np.ndarray:
    """Frame values ``[F, C]`` of the data block (numpy's C text parser; blank lines, tabs and
    trailing spaces allowed); any problem is located by the slow path."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data"
            values = np.loadtxt(io.BytesIO(block.encode()), dtype=np.float64, comments=None, ndmin=2)
    except ValueError:
        raise _locate_bad_line(block, first, num_channels, frames, path) from None
    if values.shape != (frames, num_channels) or not np.isfinite(values).all():
        raise _locate_bad_line(block, first, num_channels, frames, path)
    return values


def _build_skeleton(joints: list[_Joint], unit_scale: float) -> Skeleton:
    return Skeleton(
        names=tuple(j.name for j in joints),
        parents=np.array([j.parent for j in joints]),
        offsets=np.array([j.offset for j in joints]) * unit_scale,
        channels=tuple(j.channels for j in joints),
        end_sites={i: np.array(j.end_site) * unit_scale for i, j in enumerate(joints) if j.end_site is not None},
    )


@functools.lru_cache(maxsize=256)
def _channel_layout(channels: tuple[tuple[str, ...], ...]):
    """Where each channel goes: position columns ``(joints, axes, columns)`` and, per rotation
    order, ``(joints, columns [Jo, len(order)])``."""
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
    rotations = tuple((order, np.array(js), np.array(cols)) for order, (js, cols) in groups.items())
    return positions, rotations


def _channels_to_pose(skeleton: Skeleton, data: np.ndarray, unit_scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Frame values ``[F, C]`` (file units, degrees) to local rotations ``[F, J, 4]`` and
    translations ``[F, J, 3]`` (position channels replace the offset's component)."""
    frames, num_joints = data.shape[0], skeleton.num_joints
    (pos_joint, pos_axis, pos_col), groups = _channel_layout(skeleton.channels)
    positions = np.broadcast_to(skeleton.offsets, (frames, num_joints, 3)).copy()
    positions[:, pos_joint, pos_axis] = data[:, pos_col] * unit_scale
    if len(groups) == 1 and len(groups[0][1]) == num_joints:  # one order on every joint (CMU)
        order, _, cols = groups[0]
        return quat.from_euler(np.deg2rad(data[:, cols]), order), positions
    rotations = quat.identity((frames, num_joints))
    for order, joint_ids, cols in groups:
        rotations[:, joint_ids] = quat.from_euler(np.deg2rad(data[:, cols]), order)  # [F, Jo, len(order)]
    return rotations, positions


_HIERARCHY_CACHE: dict[str, list[_Joint]] = {}
_HIERARCHY_CACHE_SIZE = 256


def _skeleton_of(lines: list[str], motion_line: int, path: str, has_motion: bool, unit_scale: float) -> Skeleton:
    """The skeleton of a hierarchy; the text is parsed once per distinct hierarchy (a corpus shares a
    few rigs). Only successful parses are cached, so every error still names its own file, and each
    call builds its own Skeleton arrays."""
    key = "\n".join(lines)
    joints = _HIERARCHY_CACHE.get(key) if has_motion else None
    if joints is None:
        joints = _parse_hierarchy(lines, motion_line, path, has_motion)
        if len(_HIERARCHY_CACHE) >= _HIERARCHY_CACHE_SIZE:
            _HIERARCHY_CACHE.pop(next(iter(_HIERARCHY_CACHE)))
        _HIERARCHY_CACHE[key] = joints
    return _build_skeleton(joints, unit_scale)


def parse_bvh(text: str, path: str = "<string>", unit_scale: float = 1.0) -> tuple[Motion, float]:
    """Parse BVH text. Returns the motion (metres if ``unit_scale`` converts to metres) and the
    frame time written in the header, in seconds."""
    text = _normalize_newlines(text)
    lines, motion_line, rest = _split_sections(text, path)
    skeleton = _skeleton_of(lines, motion_line, path, rest is not None, unit_scale)
    frames, frame_time, first, block = _parse_motion_header(rest, motion_line, path)
    num_channels = sum(len(c) for c in skeleton.channels)
    data = _parse_frames(block, first, num_channels, frames, path)
    rotations, positions = _channels_to_pose(skeleton, data, unit_scale)
    return Motion(skeleton, rotations, positions, fps=fps_from_frame_time(frame_time), source=str(path)), frame_time


def fps_from_frame_time(frame_time: float) -> float:
    """Frames per second of a header's frame time, snapped to the nearest integer rate when the
    header was rounded (``.0083333`` s is 120 fps, not 120.00048)."""
    fps = 1.0 / frame_time
    nearest = round(fps)
    return float(nearest) if nearest > 0 and abs(fps - nearest) <= 1e-4 * fps else fps


def read_bvh(path: str | os.PathLike, unit_scale: float = 1.0, fps: float | None = None) -> Motion:
    """Read a BVH file into a :class:`Motion`.

    unit_scale  metres per file unit (CMU: ``conventions.CMU_UNIT_M``, centimetres: 0.01)
    fps         overrides the header's frame time when the header is known to be wrong
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise BVHError(str(path), 0, f"cannot open: {err.strerror}") from None
    motion, _ = parse_bvh(_decode(data, str(path)), str(path), unit_scale)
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
    from walkvae.io import atomic_write_text

    atomic_write_text(Path(path), format_bvh(motion, unit_scale))
