"""BVH reading and writing: round trips, mixed rotation orders, 6-channel joints, text variants and
every kind of broken file in tests/data/bad_bvh (each must raise BVHError naming the file and line)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conf_sections import conf_section
from walkvae.config import ParamsError
from walkvae.motion import bvh, quat
from walkvae.motion.bvh import (
    DEFAULT_LIMITS,
    BVHError,
    BVHLimits,
    format_bvh,
    parse_bvh,
    parse_bvh_bytes,
    read_bvh,
    write_bvh,
)
from walkvae.motion.conventions import CM_M, CMU_UNIT_M
from walkvae.motion.fk import motion_fk

BAD_DIR = Path(__file__).parent / "data" / "bad_bvh"

# A small rig whose joints use different rotation orders (XYZ, ZXY, YZX), one with only two rotation
# channels, and a non-root joint with 6 channels (positions animated, as in the Bandai rig).
MIXED = """HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation
\tJOINT Chest
\t{
\t\tOFFSET 0 2 0.5
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tJOINT Neck
\t\t{
\t\t\tOFFSET 0 1.5 0
\t\t\tCHANNELS 6 Xposition Yposition Zposition Yrotation Zrotation Xrotation
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 0 0.7 0.1
\t\t\t}
\t\t}
\t}
\tJOINT Leg
\t{
\t\tOFFSET 1 -1 0
\t\tCHANNELS 2 Xrotation Zrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 -3 0
\t\t}
\t}
}
MOTION
Frames: 3
Frame Time: 0.01
"""
MIXED_ORDERS = {"Hips": "XYZ", "Chest": "ZXY", "Neck": "YZX", "Leg": "XZ"}
MIXED_OFFSETS = {"Hips": [0, 0, 0], "Chest": [0, 2, 0.5], "Neck": [0, 1.5, 0], "Leg": [1, -1, 0]}
MIXED_PARENTS = {"Hips": None, "Chest": "Hips", "Neck": "Chest", "Leg": "Hips"}
MIXED_END_SITES = {"Neck": [0, 0.7, 0.1], "Leg": [0, -3, 0]}


def mixed_frames(seed: int = 0, frames: int = 3) -> np.ndarray:
    """Frame values ``[F, 17]`` for MIXED: root position + XYZ (0:6), Chest ZXY (6:9), Neck position +
    YZX (9:15), Leg XZ (15:17)."""
    rng = np.random.default_rng(seed)
    data = rng.uniform(-170, 170, size=(frames, 17))
    data[:, 0:3] = rng.normal(size=(frames, 3)) * 10
    data[:, 9:12] = rng.normal(size=(frames, 3))
    for middle in (4, 7, 13, 16):  # middle Euler angles away from gimbal lock, so angles re-read exactly
        data[:, middle] = rng.uniform(-80, 80, size=frames)
    return np.round(data, 6)  # what the text holds


def mixed_text(data: np.ndarray) -> str:
    return MIXED.replace("Frames: 3", f"Frames: {len(data)}") + "".join(
        " ".join(f"{v:.6f}" for v in row) + "\n" for row in data
    )


def oracle_fk(data: np.ndarray, unit: float = 1.0) -> dict[str, np.ndarray]:
    """Global positions per joint/End Site of MIXED computed with scipy only (the independent oracle)."""
    out = {}
    for f, row in enumerate(data):
        rot, pos = {}, {}
        col = 0
        for name in ("Hips", "Chest", "Neck", "Leg"):
            order = MIXED_ORDERS[name]
            has_pos = name in ("Hips", "Neck")
            local_pos = row[col : col + 3] * unit if has_pos else np.array(MIXED_OFFSETS[name]) * unit
            col += 3 if has_pos else 0
            angles = row[col : col + len(order)]
            col += len(order)
            local = Rotation.from_euler(order, angles, degrees=True)  # upper case = intrinsic
            parent = MIXED_PARENTS[name]
            if parent is None:
                rot[name], pos[name] = local, local_pos
            else:
                rot[name] = rot[parent] * local
                pos[name] = pos[parent] + rot[parent].apply(local_pos)
            out.setdefault(name, np.zeros((len(data), 3)))[f] = pos[name]
        for name, offset in MIXED_END_SITES.items():
            end = pos[name] + rot[name].apply(np.array(offset) * unit)
            out.setdefault(f"{name}_end", np.zeros((len(data), 3)))[f] = end
    return out


def test_mixed_orders_fk_matches_scipy_oracle():
    data = mixed_frames(seed=1, frames=5)
    motion, frame_time = parse_bvh(mixed_text(data), "mixed.bvh", unit_scale=0.5)
    assert frame_time == pytest.approx(0.01) and motion.fps == 100.0
    sk = motion.skeleton
    assert [sk.rotation_order(j) for j in range(sk.num_joints)] == [MIXED_ORDERS[n] for n in sk.names]
    g_rot, g_pos = motion_fk(motion)
    expected = oracle_fk(data, unit=0.5)
    for j, name in enumerate(sk.names):
        np.testing.assert_allclose(g_pos[:, j], expected[name], atol=1e-9, err_msg=name)
    from walkvae.motion.fk import end_site_positions

    ends = end_site_positions(motion, g_rot, g_pos)
    for name in MIXED_END_SITES:
        np.testing.assert_allclose(ends[sk.index(name)], expected[f"{name}_end"], atol=1e-9, err_msg=name)


def test_local_rotations_match_scipy_per_joint():
    data = mixed_frames(seed=2, frames=4)
    motion, _ = parse_bvh(mixed_text(data), "mixed.bvh")
    chest = Rotation.from_euler("ZXY", data[:, 6:9], degrees=True).as_matrix()
    np.testing.assert_allclose(quat.to_matrix(motion.rotations[:, 1]), chest, atol=1e-12)
    neck_pos = motion.positions[:, 2]
    np.testing.assert_allclose(neck_pos, data[:, 9:12], atol=1e-12)  # 6-channel joint: channels replace OFFSET
    np.testing.assert_allclose(motion.positions[:, 1], np.tile([0, 2, 0.5], (4, 1)))


def assert_same_motion(a, b, atol=1e-6):
    assert a.skeleton.same_as(b.skeleton, atol=atol)
    np.testing.assert_allclose(quat.to_matrix(a.rotations), quat.to_matrix(b.rotations), atol=atol)
    np.testing.assert_allclose(a.positions, b.positions, atol=atol)
    assert a.fps == pytest.approx(b.fps)


def test_round_trip_mixed_rig(tmp_path):
    data = mixed_frames(seed=3, frames=6)
    motion, _ = parse_bvh(mixed_text(data), "mixed.bvh", unit_scale=0.01)
    write_bvh(motion, tmp_path / "a.bvh", unit_scale=0.01)
    again = read_bvh(tmp_path / "a.bvh", unit_scale=0.01)
    assert_same_motion(motion, again)
    assert format_bvh(again, 0.01) == (tmp_path / "a.bvh").read_text()


@pytest.mark.mocap
@pytest.mark.parametrize("name, unit", [("cmu/02_01.bvh", CMU_UNIT_M), ("cmu/03_01.bvh", CMU_UNIT_M),
                                        ("bandai/dataset-1_walk_normal_001.bvh", CM_M)])
def test_round_trip_real_files(mocap_root, tmp_path, name, unit):
    motion = read_bvh(mocap_root / name, unit)
    write_bvh(motion, tmp_path / "out.bvh", unit)
    again = read_bvh(tmp_path / "out.bvh", unit)
    assert_same_motion(motion, again, atol=1e-6)
    assert again.num_frames == motion.num_frames and again.skeleton.names == motion.skeleton.names
    text = (tmp_path / "out.bvh").read_text()
    assert format_bvh(again, unit) == text  # the writer is a fixed point of read + write
    assert text.startswith("HIERARCHY\nROOT ") and "\nMOTION\nFrames: " in text and "\tEnd Site\n" in text


def test_text_variants_parse_identically():
    """CRLF, lone CR, tabs, blank lines, scientific notation, trailing spaces, a byte-order mark."""
    data = mixed_frames(seed=4, frames=3)
    clean = mixed_text(data)
    reference, _ = parse_bvh(clean, "clean.bvh")
    lines = clean.split("\n")
    first = lines.index("Frame Time: 0.01") + 1  # the first data line
    variants = {
        "crlf": clean.replace("\n", "\r\n"),
        "cr": clean.replace("\n", "\r"),
        "spaces_for_tabs": clean.replace("\t", "    "),
        "tabs_between_values": "\n".join(lines[:first] + [ln.replace(" ", "\t") for ln in lines[first:]]),
        "trailing_spaces": "\n".join(ln + " \t " for ln in lines),
        "blank_lines": "\n\n".join(lines[: first - 3]) + "\n\n" + "\n\n".join(lines[first - 3 : first]) + "\n\n"
        + "\n\n".join(lines[first:]),
        "scientific": "\n".join(lines[:first]) + "\n" + "".join(
            " ".join(f"{v:.12e}" for v in row) + "\n" for row in data),
        "header_tabs": clean.replace("Frames: 3", "Frames:\t3").replace("Frame Time: 0.01", "Frame Time:\t0.01"),
        "lowercase_keywords": clean.replace("End Site", "end site").replace("OFFSET", "offset"),
        "no_final_newline": clean.rstrip("\n"),
    }
    for name, text in variants.items():
        motion, frame_time = parse_bvh(text, f"{name}.bvh")
        assert frame_time == pytest.approx(0.01), name
        np.testing.assert_allclose(motion.rotations, reference.rotations, atol=1e-9, err_msg=name)
        np.testing.assert_allclose(motion.positions, reference.positions, atol=1e-9, err_msg=name)
        assert motion.skeleton.same_as(reference.skeleton), name



def test_byte_order_mark_is_ignored(tmp_path):
    clean = mixed_text(mixed_frames(seed=4, frames=3))
    (tmp_path / "bom.bvh").write_bytes(b"\xef\xbb\xbf" + clean.encode())
    np.testing.assert_array_equal(read_bvh(tmp_path / "bom.bvh").rotations, parse_bvh(clean)[0].rotations)


@pytest.mark.mocap
def test_crlf_cmu_file_reads_like_its_lf_version(mocap_root, tmp_path):
    import csv

    with open(mocap_root / "cmu" / "INDEX.tsv") as fh:
        rows = [r for r in csv.DictReader(fh, delimiter="\t") if r["origin"].startswith("cgspeed")]
    paths = [mocap_root / "cmu" / r["file"] for r in rows]
    crlf = next(p for p in paths if b"\r\n" in p.read_bytes())
    lf = tmp_path / "lf.bvh"
    lf.write_bytes(crlf.read_bytes().replace(b"\r\n", b"\n"))
    a, b = read_bvh(crlf, CMU_UNIT_M), read_bvh(lf, CMU_UNIT_M)
    np.testing.assert_array_equal(a.rotations, b.rotations)
    np.testing.assert_array_equal(a.positions, b.positions)


@pytest.mark.mocap
def test_bandai_six_channel_joints(mocap_root):
    """Every Bandai joint has 6 channels (positions + ZXY): positions come from the channels, and FK
    agrees with a scipy oracle built from the raw numbers of the file."""
    path = mocap_root / "bandai" / "dataset-1_walk_normal_001.bvh"
    motion = read_bvh(path, CM_M)
    sk = motion.skeleton
    assert all(len(c) == 6 for c in sk.channels) and {sk.rotation_order(j) for j in range(sk.num_joints)} == {"ZXY"}
    assert motion.fps == 30.0
    text = path.read_text()
    raw = np.array(text.split("Frame Time:")[1].split("\n", 1)[1].split(), dtype=float).reshape(motion.num_frames, -1)
    raw = raw[:5]
    g_rot, g_pos = motion_fk(motion.frames(0, 5))
    for f in range(5):
        rots, poss = [], []
        for j in range(sk.num_joints):
            vals = raw[f, 6 * j : 6 * j + 6]
            local = Rotation.from_euler("ZXY", vals[3:], degrees=True)
            p = sk.parents[j]
            if p < 0:
                rots.append(local)
                poss.append(vals[:3] * CM_M)
            else:
                rots.append(rots[p] * local)
                poss.append(poss[p] + rots[p].apply(vals[:3] * CM_M))
        np.testing.assert_allclose(g_pos[f], np.array(poss), atol=1e-9)


def test_fps_override_and_header_snapping(tmp_path):
    data = mixed_frames(frames=2)
    text = mixed_text(data).replace("Frame Time: 0.01", "Frame Time: .0083333")
    (tmp_path / "a.bvh").write_text(text)
    assert read_bvh(tmp_path / "a.bvh").fps == 120.0
    assert read_bvh(tmp_path / "a.bvh", fps=100).fps == 100.0
    (tmp_path / "b.bvh").write_text(text.replace(".0083333", "0.0125"))
    assert read_bvh(tmp_path / "b.bvh").fps == 80.0


def test_write_is_atomic_and_leaves_no_temp_files(tmp_path):
    motion, _ = parse_bvh(mixed_text(mixed_frames(frames=2)), "m.bvh")
    write_bvh(motion, tmp_path / "out.bvh")
    assert [p.name for p in tmp_path.iterdir()] == ["out.bvh"]


def test_missing_file_is_a_bvh_error(tmp_path):
    with pytest.raises(BVHError, match=r"nope\.bvh:0: cannot open"):
        read_bvh(tmp_path / "nope.bvh")


# file -> (line, message fragment): each broken file, the line at fault and what must be said.
BAD_FILES = {
    "empty.bvh": (1, "empty file"),
    "whitespace_only.bvh": (1, "empty file"),
    "binary_garbage.bvh": (1, "binary data"),
    "not_utf8.bvh": (6, "not UTF-8"),
    "no_hierarchy_keyword.bvh": (1, "expected 'HIERARCHY'"),
    "truncated_hierarchy.bvh": (9, "unexpected end of hierarchy"),
    "hierarchy_only.bvh": (15, "no 'MOTION' section"),
    "missing_motion.bvh": (16, "expected 'MOTION' after the hierarchy"),
    "frame_count_too_high.bvh": (20, "file ends after 2 frames, header says 'Frames: 3'"),
    "frame_count_too_low.bvh": (20, "more frame lines than 'Frames: 1'"),
    "too_few_values.bvh": (20, "frame 1 has 8 values, expected 9"),
    "too_many_values.bvh": (19, "frame 0 has 10 values, expected 9"),
    "nan_value.bvh": (19, "'nan' is not finite"),
    "inf_value.bvh": (20, "'1e999' is not finite"),
    "non_numeric_token.bvh": (20, "'abc' is not a number"),
    "comma_decimal.bvh": (19, "'10,5' is not a number"),
    "unknown_channel.bvh": (9, "unknown channel 'Wrotation'"),
    "channel_listed_twice.bvh": (9, "channel Zrotation listed twice"),
    "duplicate_joint_name.bvh": (10, "duplicate joint name 'Spine'"),
    "zero_frames.bvh": (17, "zero frames"),
    "negative_frame_count.bvh": (17, "frame count '-2' is not a non-negative integer"),
    "fractional_frame_count.bvh": (17, "frame count '2.5'"),
    "zero_frame_time.bvh": (18, "frame time must be positive"),
    "negative_frame_time.bvh": (18, "frame time must be positive"),
    "non_numeric_frame_time.bvh": (18, "frame time 'fast' is not a number"),
    "missing_frames_line.bvh": (17, "expected 'Frames:'"),
    "missing_frame_time_line.bvh": (18, "expected 'Frame Time:'"),
    "unbalanced_open_brace.bvh": (15, "expected '}' closing joint 'Hips'"),
    "unbalanced_close_brace.bvh": (16, "unexpected '}' after the root joint"),
    "text_after_root.bvh": (16, "unexpected 'garbage' after the root joint"),
    "second_root.bvh": (16, "unexpected 'ROOT' after the root joint"),
    "root_6_channels_without_positions.bvh": (5, "channel Zrotation listed twice"),
    "root_without_positions.bvh": (5, "root joint 'Hips' lacks position channels"),
    "missing_offset.bvh": (8, "expected 'OFFSET', found 'CHANNELS'"),
    "short_offset.bvh": (8, "OFFSET of 'Spine' has 2 numbers, expected 3"),
    "non_numeric_offset.bvh": (8, "'one' is not a number"),
    "bad_channel_count.bvh": (9, "channel count 'x' is not a non-negative integer"),
    "channel_count_too_high.bvh": (9, "CHANNELS 4 but 3 channel names follow"),
    "zero_channels.bvh": (9, "no channels"),
    "end_site_without_offset.bvh": (12, "expected 'OFFSET', found '}'"),
    "two_end_sites.bvh": (14, "two End Sites"),
    # inputs that once escaped as other exceptions or loaded although impossible
    "superscript_channel_count.bvh": (9, "channel count '³' is not a non-negative integer"),
    "superscript_frame_count.bvh": (17, "frame count '¹' is not a non-negative integer"),
    "huge_frame_count.bvh": (17, "frame count 9999999999999999999999999999999999999999... is too large"),
    "huge_channel_count.bvh": (9, "channel count 3333333333333333333333333333333333333333 is more than the 6"),
    "frame_time_underflow.bvh": (18, "frame time 1e-310 s is inf fps, outside 1 to 1000 fps"),
    "frame_time_too_long.bvh": (18, "frame time 1000 s is 0.001 fps, outside 1 to 1000 fps"),
    "huge_rotation.bvh": (20, "frame 1: Xrotation of joint 'Hips' is 1e308, beyond ±100000 degrees"),
    "huge_offset.bvh": (8, "OFFSET of 'Spine': 1e+300 is beyond ±1e+06 file units"),
    "deep_hierarchy.bvh": (258, "joint 'J64' is nested deeper than 64 joints"),
    "too_many_joints.bvh": (5001, "more than 1000 joints"),
}


def test_corpus_is_complete():
    assert {p.name for p in BAD_DIR.glob("*.bvh")} == set(BAD_FILES)
    assert len(BAD_FILES) >= 20


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_bad_file_raises_bvh_error_naming_file_and_line(name):
    line, fragment = BAD_FILES[name]
    path = BAD_DIR / name
    with pytest.raises(BVHError) as info:
        read_bvh(path)
    err = info.value
    assert err.path == str(path) and err.line == line and fragment in err.message, str(err)
    assert str(err).startswith(f"{path}:{line}: ")


def test_bad_files_are_one_edit_from_a_good_one():
    """The corpus's base file reads: each bad file fails for its own reason, not a shared one."""
    good = (BAD_DIR / "frame_count_too_low.bvh").read_text().replace("Frames: 1", "Frames: 2")
    motion, _ = parse_bvh(good, "good.bvh")
    assert motion.num_frames == 2 and motion.skeleton.names == ("Hips", "Spine")


TEXT_BAD = sorted(set(BAD_FILES) - {"binary_garbage.bvh", "not_utf8.bvh"})


@pytest.mark.parametrize("ending", ["\r\n", "\r"])
def test_bad_files_report_the_same_line_with_crlf_or_cr(tmp_path, ending):
    for name in TEXT_BAD:
        line, fragment = BAD_FILES[name]
        path = tmp_path / name
        path.write_bytes((BAD_DIR / name).read_bytes().replace(b"\n", ending.encode()))
        with pytest.raises(BVHError) as info:
            read_bvh(path)
        assert (info.value.line, fragment in info.value.message) == (line, True), (name, str(info.value))


def test_writer_never_writes_negative_zero():
    data = mixed_frames(seed=5, frames=2)
    data[:, 6:9] = [-1e-9, 0.0, -0.0]
    motion, _ = parse_bvh(mixed_text(data), "m.bvh")
    text = format_bvh(motion)
    assert "-0.000000" not in text
    assert format_bvh(parse_bvh(text, "again.bvh")[0]) == text


def test_channel_order_within_a_joint_is_respected():
    """Rotation channels listed before position channels, and a joint's own order, are read as listed."""
    data = mixed_frames(seed=6, frames=3)
    text = mixed_text(data)
    swapped = text.replace("CHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation",
                           "CHANNELS 6 Xrotation Yrotation Zrotation Xposition Yposition Zposition")
    head, rows = swapped.split("Frame Time: 0.01\n")
    permuted = data[:, [3, 4, 5, 0, 1, 2, *range(6, 17)]]
    body = "".join(" ".join(f"{v:.6f}" for v in r) + "\n" for r in permuted)
    moved, _ = parse_bvh(head + "Frame Time: 0.01\n" + body)
    reference, _ = parse_bvh(text)
    np.testing.assert_allclose(moved.rotations, reference.rotations, atol=1e-12)
    np.testing.assert_allclose(moved.positions, reference.positions, atol=1e-12)


@pytest.mark.parametrize("name, limits", [
    ("deep_hierarchy.bvh", replace(DEFAULT_LIMITS, max_depth=1000, max_joints=1000)),
    ("too_many_joints.bvh", replace(DEFAULT_LIMITS, max_joints=1001)),
    ("frame_time_too_long.bvh", replace(DEFAULT_LIMITS, min_fps=0.001)),
    ("huge_rotation.bvh", replace(DEFAULT_LIMITS, max_abs_rotation_deg=1e308)),
    ("huge_offset.bvh", replace(DEFAULT_LIMITS, max_abs_length=1e300)),
])
def test_limits_are_settings_not_parser_limits(name, limits):
    """Each limit is the only reason its file is refused: raised, the file reads (1,000 levels deep
    included: the hierarchy is parsed without recursion)."""
    motion = read_bvh(BAD_DIR / name, limits=limits)
    assert motion.num_frames == 2 and np.isfinite(motion.rotations).all() and np.isfinite(motion.positions).all()
    if name == "deep_hierarchy.bvh":
        assert motion.skeleton.num_joints == 1000 and list(motion.skeleton.parents[1:]) == list(range(999))


def sibling_rig(joints: int) -> str:
    """A root with ``joints - 1`` sibling children and one frame of zeros."""
    joint = "JOINT J{}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n}}\n"
    body = "".join(joint.format(k) for k in range(1, joints))
    zeros = " ".join(["0"] * (6 + 3 * (joints - 1)))
    return (f"HIERARCHY\nROOT Hips\n{{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation "
            f"Xrotation\n{body}}}\nMOTION\nFrames: 1\nFrame Time: 0.01\n{zeros}\n")


def test_twenty_thousand_sibling_joints_read_and_a_late_duplicate_is_named():
    """The duplicate-name check is one set lookup per joint (it once compared every pair: 11 s here;
    bench/fuzz.py prints the time)."""
    text = sibling_rig(20_000)
    motion, _ = parse_bvh(text, "wide.bvh", limits=replace(DEFAULT_LIMITS, max_joints=20_000))
    assert motion.skeleton.num_joints == 20_000 and set(motion.skeleton.parents[1:]) == {0}
    twin = text.replace("JOINT J19999\n", "JOINT J3\n")
    with pytest.raises(BVHError, match=r"wide\.bvh:\d+: duplicate joint name 'J3'"):
        parse_bvh(twin, "wide.bvh", limits=replace(DEFAULT_LIMITS, max_joints=20_000))


@pytest.mark.parametrize("change, key", [({"max_depth": 0}, "max_depth"), ({"max_joints": 2.5}, "max_joints"),
                                         ({"min_fps": float("nan")}, "min_fps"), ({"max_fps": float("inf")}, "max_fps"),
                                         ({"max_abs_length": True}, "max_abs_length"),
                                         ({"min_fps": 10, "max_fps": 5}, "min_fps"), ({"max_fsp": 5}, "max_fsp")])
def test_bad_limits_name_the_setting(change, key):
    limits = conf_section("ingest.bvh")
    with pytest.raises(ValueError, match=rf"^(ingest\.bvh\.)?{key}"):
        BVHLimits.from_config({**limits, **change})
    with pytest.raises(ParamsError, match=r"^ingest\.bvh\.max_fps: missing"):
        BVHLimits.from_config({k: v for k, v in limits.items() if k != "max_fps"})


def test_bad_arguments_are_refused():
    good = (BAD_DIR / "frame_count_too_low.bvh")
    for kwargs in ({"fps": 1e-9}, {"fps": float("nan")}, {"unit_scale": float("inf")}, {"unit_scale": 0}):
        with pytest.raises(ValueError, match="fps|unit_scale"):
            read_bvh(good, **kwargs)


def test_every_chunk_boundary_reads_the_same_and_reports_the_right_line(monkeypatch):
    """The MOTION block is parsed in pieces: tiny pieces give the same motion and the same error lines."""
    data = mixed_frames(seed=7, frames=40)
    text = mixed_text(data)
    reference, _ = parse_bvh(text, "whole.bvh")
    lines = text.split("\n")
    first = lines.index("Frame Time: 0.01") + 1
    bad = lines.copy()
    bad[first + 33] = bad[first + 33].replace(" ", " x ", 1)
    for variant in (text, text.replace("\n", "\r\n"), text.replace("\n", "\r")):
        for size in (1, 7, 64, 1000):
            monkeypatch.setattr(bvh, "CHUNK_BYTES", size)
            motion, _ = parse_bvh(variant, "pieces.bvh")
            np.testing.assert_array_equal(motion.rotations, reference.rotations)
            np.testing.assert_array_equal(motion.positions, reference.positions)
    for size in (1, 64, 1000):
        monkeypatch.setattr(bvh, "CHUNK_BYTES", size)
        with pytest.raises(BVHError, match=rf"^bad\.bvh:{first + 34}: frame 33 has 18 values, expected 17$"):
            parse_bvh("\n".join(bad), "bad.bvh")


def test_frame_lines_beyond_ascii_or_with_inner_carriage_returns_are_refused():
    good = (BAD_DIR / "frame_count_too_low.bvh").read_text().replace("Frames: 1", "Frames: 2")
    cases = {"0 1 0.1 0 5 0 11 21 3\u0663": "non-ASCII character", "0 1 0.1 0 5 0 11 21\r31": "carriage return",
             "0 1 0.1 0 5 0 11 21 3\u00a01": "non-ASCII character", "0 1 0.1 0 5 0 11 21 1_0": "'1_0' is not a number"}
    for line, fragment in cases.items():
        with pytest.raises(BVHError, match=rf"^x\.bvh:20: frame 1: .*{fragment}"):
            parse_bvh(good.replace("0 1 0.1 0 5 0 11 21 31", line), "x.bvh")
    with pytest.raises(BVHError, match=r"^x\.bvh:20: binary data"):
        parse_bvh_bytes(good.replace("0 1 0.1 0 5 0 11 21 31", "0 1 0.1 0 5 0 11 21 3\x001").encode(), "x.bvh")


def test_peak_memory_is_within_three_times_the_file_size(tmp_path):
    """A 20 MB clip (30 joints of CMU-like values) reads with a peak of at most 3x its size: the
    MOTION block is parsed and converted in pieces (bench/fuzz.py prints the figures of a 50 MB file)."""
    import tracemalloc

    data = mixed_frames(seed=8, frames=1)
    rng = np.random.default_rng(8)
    rows = rng.uniform(-170, 170, size=(60_000, 17))
    rows[:, [4, 7, 13, 16]] = np.clip(rows[:, [4, 7, 13, 16]], -80, 80)
    path = tmp_path / "long.bvh"
    path.write_text(mixed_text(np.round(rows, 4)))
    size = path.stat().st_size
    assert size > 6e6 and data.shape == (1, 17)
    tracemalloc.start()
    try:
        motion = read_bvh(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert motion.num_frames == 60_000
    assert peak <= 3 * size, f"peak {peak / 2**20:.1f} MiB for a {size / 2**20:.1f} MiB file"
