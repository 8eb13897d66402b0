"""The ingest and resample stages as library calls on a few real CMU and Bandai files, bad-file handling,
T-pose detection, clip selection, and the stage script's exit status."""

from __future__ import annotations

import copy
import csv
import functools
import importlib.util
import io
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conf_sections import conf_section
from walkvae.cli import FILES_SOURCE
from walkvae.config import PROJECT_ROOT, compose
from walkvae.data.ingest import (
    Source,
    SourceConfigError,
    TposeSettings,
    bvh_limits,
    detect_tpose,
    drop_tpose,
    select_files,
    sources_from_params,
    tpose_settings,
)
from walkvae.data.tpose import blend_end
from walkvae.io import read_motions
from walkvae.motion.bvh import DEFAULT_LIMITS, read_bvh
from walkvae.motion.conventions import CMU_UNIT_M
from walkvae.stages.ingest import ingest
from walkvae.stages.resample import resample_store

CMU_PICK = ["02_01", "03_01", "16_15", "35_01"]  # cgspeed walks of three subjects, a converted uneven walk
BANDAI_PICK = ["dataset-1_walk_normal_001", "dataset-2_walk-turn-left_active_001", "dataset-1_run_normal_001"]
BAD = Path(__file__).parent / "data" / "bad_bvh"
TPOSE = tpose_settings(conf_section("ingest"))  # conf/'s T-pose settings


@functools.lru_cache
def _composed(overrides: tuple[str, ...]) -> dict:
    return compose(list(overrides))


def params_with(overrides: list[str]) -> dict:
    """The composed conf/ on the CMU source unless ``overrides`` picks the data (Hydra is slow to start:
    composed once per override set)."""
    if not any(o.startswith("data=") for o in overrides):
        overrides = ["data=cmu", *overrides]
    return copy.deepcopy(_composed(tuple(overrides)))


def files_source(name: str, **changes) -> Source:
    """A source of BVH files as ``walkvae rig check FILES`` reads them, with ``changes``."""
    return Source.from_config(name, {**FILES_SOURCE, **changes})


def cmu_source(mocap_root: Path, **changes) -> Source:
    p = params_with([])
    return Source.from_config("cmu", {**p["data"]["sources"]["cmu"], "root": str(mocap_root / "cmu"),
                                      "index": str(mocap_root / "cmu" / "INDEX.tsv"), **changes})


def index_rows(mocap_root: Path) -> dict[str, dict]:
    with open(mocap_root / "cmu" / "INDEX.tsv") as fh:
        return {r["file"]: r for r in csv.DictReader(fh, delimiter="\t")}


def test_params_yaml_is_fresh():
    result = subprocess.run([sys.executable, "-m", "walkvae.config", "--check"], cwd=PROJECT_ROOT,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_default_sources_compose():
    p = copy.deepcopy(_composed(()))  # the project's default: the synthetic set, no mocap files needed
    default = sources_from_params(p, base=PROJECT_ROOT)
    assert [s.name for s in default] == ["synthetic"] and default[0].unit_scale == pytest.approx(CMU_UNIT_M)
    sources = sources_from_params(params_with(["data=cmu"]), base=PROJECT_ROOT)
    assert [s.name for s in sources] == ["cmu"] and sources[0].unit_scale == pytest.approx(CMU_UNIT_M)
    both = sources_from_params(params_with(["data=cmu_bandai"]), base=PROJECT_ROOT)
    assert [s.name for s in both] == ["cmu", "bandai"] and both[1].unit_scale == 0.01 and both[1].tpose == "false"
    assert tpose_settings(p["ingest"]) == TposeSettings(20.0, 15.0, 0.05, 0.1, 20.0)
    assert bvh_limits(p["ingest"]) == DEFAULT_LIMITS  # conf/ spells out the limits of a file read outside it


@pytest.mark.parametrize("change, key", [({"unit_scale": -1}, "unit_scale"), ({"tpose": "maybe"}, "tpose"),
                                         ({"unit_scale": float("inf")}, "unit_scale"),
                                         ({"unit_scale": "nan"}, "unit_scale"), ({"unit_scale": True}, "unit_scale"),
                                         ({"fps": float("inf")}, "fps"),
                                         ({"fps": "nan"}, "fps"), ({"fps": [60]}, "fps"),
                                         ({"root": None}, "root"), ({"subject_pattern": "("}, "subject_pattern"),
                                         ({"clips": "02_01.bvh"}, "clips")])
def test_bad_source_config_names_the_key(change, key):
    cfg = {**params_with([])["data"]["sources"]["cmu"], **change}
    with pytest.raises(SourceConfigError, match=rf"data\.sources\.cmu\.{key}"):
        Source.from_config("cmu", cfg)


@pytest.mark.mocap
def test_selection_by_category_accounts_for_every_file(mocap_root):
    source = cmu_source(mocap_root)
    sel = select_files(source)
    on_disk = {p.name for p in (mocap_root / "cmu").glob("*.bvh")}
    assert {p.name for p in sel.selected} | set(sel.excluded) == on_disk
    rows = index_rows(mocap_root)
    assert {p.name for p in sel.selected} == {f for f, r in rows.items() if r["category"] in source.categories}
    assert len(sel.selected) == 82 and not sel.missing
    assert "category 'run' not selected" in sel.excluded["09_10.bvh"]


@pytest.mark.mocap
def test_plain_download_clip_list_selects_the_same_walking_set(mocap_root):
    """conf/data/cmu_download.yaml (no index) lists exactly the walking set that INDEX.tsv's categories pick;
    categories without an index are ignored, subjects come from the file names."""
    cfg = {**params_with(["data=cmu_download"])["data"]["sources"]["cmu"], "root": str(mocap_root / "cmu"),
           "categories": ["walk"]}
    download = Source.from_config("cmu", cfg)
    assert download.index is None
    sel = select_files(download)
    assert {p.name for p in sel.selected} == {p.name for p in select_files(cmu_source(mocap_root)).selected}
    assert not sel.missing and len(sel.selected) + len(sel.excluded) == len(list((mocap_root / "cmu").glob("*.bvh")))
    from walkvae.data.ingest import clip_meta

    meta = clip_meta(download, mocap_root / "cmu" / "127_07.bvh", None)
    assert meta["subject"] == "127" and meta["category"] is None


@pytest.mark.mocap
def test_ingest_and_resample_a_few_cmu_files(mocap_root, tmp_path):
    source = cmu_source(mocap_root, clips=[*CMU_PICK, "09_01", "no_such_clip"])
    log = io.StringIO()
    manifest = ingest([source], tmp_path / "ingest", tmp_path / "ingest" / "manifest.json", TPOSE, log)
    assert json.loads((tmp_path / "ingest" / "manifest.json").read_text()) == json.loads(json.dumps(manifest))
    section = manifest["sources"]["cmu"]
    entries = {e["file"]: e for e in section["files"]}
    rows = index_rows(mocap_root)
    # every file in the folder, plus the listed clip that does not exist, is accounted for
    assert set(entries) == {p.name for p in (mocap_root / "cmu").glob("*.bvh")} | {"no_such_clip.bvh"}
    assert section["counts"] == {"ok": 4, "skipped": 1, "excluded": len(entries) - 5}
    assert entries["09_01.bvh"]["status"] == "excluded" and "category 'run'" in entries["09_01.bvh"]["reason"]
    assert "no_such_clip.bvh:0: listed in clips but not found" in entries["no_such_clip.bvh"]["reason"]
    assert "no_such_clip.bvh:0:" in log.getvalue()
    for name in CMU_PICK:
        e, row = entries[f"{name}.bvh"], rows[f"{name}.bvh"]
        cgspeed = row["origin"].startswith("cgspeed")
        assert e["status"] == "ok" and e["tpose_dropped"] == cgspeed, name
        assert e["frames"] == int(row["frames"]) - cgspeed and e["fps"] == 120.0
        assert e["duration"] == pytest.approx((e["frames"] - 1) / 120.0)
    clips = {name: (m, meta) for name, m, meta in read_motions(tmp_path / "ingest" / "cmu.npz")}
    assert sorted(clips) == sorted(CMU_PICK)
    m, meta = clips["02_01"]
    assert meta["subject"] == "02" and meta["category"] == "walk" and meta["rig"] == "cmu_motionbuilder"
    assert meta["description"] == rows["02_01.bvh"]["description"] and meta["index_frames"] == "344"
    assert meta["origin"] == "cgspeed-motionbuilder" and meta["tpose_dropped"] is True
    assert meta["unit_scale"] == pytest.approx(CMU_UNIT_M) and meta["file"] == "02_01.bvh" and meta["source"] == "cmu"
    assert m.source == str(mocap_root / "cmu" / "02_01.bvh")  # messages downstream name the file
    original = read_bvh(mocap_root / "cmu" / "02_01.bvh", CMU_UNIT_M)
    np.testing.assert_allclose(m.rotations, original.rotations[1:], atol=1e-6)  # float32 store, T-pose gone
    assert clips["02_01"][0].skeleton.same_as(original.skeleton, atol=1e-6)
    assert not clips["02_01"][0].skeleton.same_as(clips["35_01"][0].skeleton, atol=1e-6)  # subjects differ

    summary = resample_store(tmp_path / "ingest" / "cmu.npz", tmp_path / "resample" / "cmu.npz", 60.0)
    assert summary["clips"] == 4
    out = {name: (mo, me) for name, mo, me in read_motions(tmp_path / "resample" / "cmu.npz")}
    r, rmeta = out["02_01"]
    assert r.fps == 60.0 and r.num_frames == (m.num_frames - 1) // 2 + 1
    np.testing.assert_array_equal(r.rotations, m.rotations[::2].astype(np.float32).astype(np.float64))
    assert rmeta["source_fps"] == 120.0 and rmeta["subject"] == "02" and rmeta["description"] == meta["description"]
    assert rmeta["source"] == "cmu" and r.source == m.source


@pytest.mark.mocap
def test_ingest_and_resample_a_few_bandai_files(mocap_root, tmp_path):
    p = params_with(["data=bandai"])
    cfg = {**p["data"]["sources"]["bandai"], "root": str(mocap_root / "bandai"), "clips": BANDAI_PICK,
           "tpose": "auto"}
    source = Source.from_config("bandai", cfg)
    manifest = ingest([source], tmp_path / "ingest", tmp_path / "manifest.json", TPOSE, io.StringIO())
    section = manifest["sources"]["bandai"]
    entries = {e["file"]: e for e in section["files"]}
    assert section["counts"]["ok"] == 2 and section["counts"]["skipped"] == 0  # the run is not matched by the glob
    assert "glob" in entries["dataset-1_run_normal_001.bvh"]["reason"]
    clips = {name: (m, meta) for name, m, meta in read_motions(tmp_path / "ingest" / "bandai.npz")}
    m, meta = clips["dataset-2_walk-turn-left_active_001"]
    assert meta["subject"] == "active" and meta["category"] == "walk-turn-left" and meta["unit_scale"] == 0.01
    assert meta["tpose_dropped"] is False and m.fps == 30.0  # auto detection finds no T-pose in Bandai files
    resample_store(tmp_path / "ingest" / "bandai.npz", tmp_path / "resample" / "bandai.npz", 60.0)
    r = {name: mo for name, mo, _ in read_motions(tmp_path / "resample" / "bandai.npz")}
    res = r["dataset-2_walk-turn-left_active_001"]
    assert res.fps == 60.0 and res.num_frames == 2 * m.num_frames - 1
    np.testing.assert_allclose(res.positions[::2], m.positions, atol=1e-5)
    np.testing.assert_allclose(res.positions[1::2], 0.5 * (m.positions[1:] + m.positions[:-1]), atol=1e-5)


@pytest.mark.mocap
def test_tpose_detection_matches_the_index_origin(mocap_root):
    """cgspeed files start with a T-pose, the ones converted from ASF/AMC do not (a sample of each)."""
    rows = index_rows(mocap_root)
    cg = [f for f, r in rows.items() if r["origin"].startswith("cgspeed")][::12]
    conv = [f for f, r in rows.items() if r["origin"].startswith("converted")][::8]
    for name in cg + conv:
        motion = read_bvh(mocap_root / "cmu" / name, CMU_UNIT_M).frames(0, 2)
        assert detect_tpose(motion, TPOSE) == (name in cg), name


@pytest.mark.mocap
def test_drop_tpose_shares_one_fk_and_drops_what_detection_and_blend_say(mocap_root):
    """drop_tpose runs the forward kinematics once for both tests; the frames dropped are the ones
    detect_tpose and blend_end find on their own (cgspeed Motionbuilder and Daz rigs, converted files)."""
    settings, seen = TPOSE, set()
    for folder, scale, pick in (("cmu", CMU_UNIT_M, "*_0[1-3].bvh"), ("cmu_daz", 0.01, "*.bvh")):
        source = files_source(folder, root=str(mocap_root / folder), unit_scale=scale)
        for path in sorted((mocap_root / folder).glob(pick))[:12]:
            motion = read_bvh(path, scale)
            expected = (blend_end(motion, settings.blend_growth, round(settings.blend_max_s * motion.fps))
                        if detect_tpose(motion, settings) else 0)
            trimmed, dropped = drop_tpose(motion, source, settings)
            assert dropped == expected and trimmed.num_frames == motion.num_frames - dropped, path.name
            seen.add(dropped)
    assert 0 in seen and len(seen) >= 3  # clips without a T-pose, with one, and with a blend out of it


@pytest.mark.mocap
def test_bad_files_are_skipped_with_file_and_line_and_tpose_forced(mocap_root, tmp_path):
    folder = tmp_path / "mixed"
    folder.mkdir()
    shutil.copy(mocap_root / "cmu" / "03_01.bvh", folder / "03_01.bvh")
    for bad in ("nan_value.bvh", "truncated_hierarchy.bvh", "empty.bvh"):
        shutil.copy(BAD / bad, folder / bad)
    source = files_source("mine", root=str(folder), unit_scale=CMU_UNIT_M, tpose=True, subject_pattern=r"^(\d+)_")
    log = io.StringIO()
    manifest = ingest([source], tmp_path / "out", tmp_path / "out" / "manifest.json", TPOSE, log)
    entries = {e["file"]: e for e in manifest["sources"]["mine"]["files"]}
    assert manifest["sources"]["mine"]["counts"] == {"ok": 1, "skipped": 3, "excluded": 0}
    assert entries["nan_value.bvh"]["reason"] == f"{folder / 'nan_value.bvh'}:19: frame 0: value 'nan' is not finite"
    assert entries["truncated_hierarchy.bvh"]["reason"].startswith(f"{folder / 'truncated_hierarchy.bvh'}:9: ")
    lines = log.getvalue().strip().splitlines()
    assert len(lines) == 3 and all(line.startswith(str(folder)) for line in lines)
    ok = entries["03_01.bvh"]
    assert ok["tpose_dropped"] is True and ok["subject"] == "03"  # forced drop; subject from the pattern
    assert ok["frames"] == read_bvh(folder / "03_01.bvh").num_frames - 1
    source = files_source("mine", root=str(folder), unit_scale=CMU_UNIT_M, tpose=False, fps=100)
    manifest = ingest([source], tmp_path / "out", tmp_path / "out" / "manifest.json", TPOSE, io.StringIO())
    ok = {e["file"]: e for e in manifest["sources"]["mine"]["files"]}["03_01.bvh"]
    assert ok["tpose_dropped"] is False and ok["fps"] == 100.0  # the source's fps overrides the header
    assert ok["duration"] == pytest.approx((ok["frames"] - 1) / 100.0)


def load_stage(name: str):
    spec = importlib.util.spec_from_file_location(f"stage_{name}", PROJECT_ROOT / "pipelines" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_stage_exits_nonzero_only_when_nothing_was_read(tmp_path, monkeypatch, capsys):
    folder = tmp_path / "src"
    folder.mkdir()
    shutil.copy(BAD / "nan_value.bvh", folder / "a.bvh")
    source = {**FILES_SOURCE, "root": str(folder), "unit_scale": 0.01, "tpose": False}
    ingest_cfg = {**_composed(())["ingest"], "out_dir": str(tmp_path / "ingest"),
                  "manifest": str(tmp_path / "ingest" / "manifest.json")}
    params = {"data": {"sources": {"s": source}}, "ingest": ingest_cfg}
    stage = load_stage("ingest")
    monkeypatch.setattr(stage, "load_params", lambda: params)
    assert stage.main() == 1
    err = capsys.readouterr().err
    assert f"{folder / 'a.bvh'}:19: frame 0: value 'nan' is not finite" in err and "no clip could be read" in err
    good = (BAD / "frame_count_too_low.bvh").read_text().replace("Frames: 1", "Frames: 2")
    (folder / "b.bvh").write_text(good)
    assert stage.main() == 0
    manifest = json.loads((tmp_path / "ingest" / "manifest.json").read_text())
    assert manifest["totals"] == {"ok": 1, "skipped": 1, "excluded": 0}
    assert (tmp_path / "ingest" / "s.npz").is_file()
    assert not [p for p in (tmp_path / "ingest").iterdir() if p.name.startswith(".")]  # no temp files left


def good_clip_text() -> str:
    """The broken-file corpus's base file, readable (2 frames)."""
    return (BAD / "frame_count_too_low.bvh").read_text().replace("Frames: 1", "Frames: 2")


def test_any_failure_of_one_file_skips_that_file_only_and_the_manifest_is_written(tmp_path, monkeypatch):
    """A reader bug (any exception), a file the reader once crashed on, an impossible frame time and a
    second file of the same clip name: each is skipped with its reason; the good file is stored."""
    import walkvae.data.ingest as ingest_module

    folder = tmp_path / "mixed"
    folder.mkdir()
    for name in ("good.bvh", "boom.bvh", "twin.bvh", "twin.BVH"):
        (folder / name).write_text(good_clip_text())
    for name in ("deep_hierarchy.bvh", "frame_time_too_long.bvh", "superscript_frame_count.bvh"):
        shutil.copy(BAD / name, folder / name)
    real_read = ingest_module.read_bvh

    def read(path, *args, **kwargs):
        if Path(path).name == "boom.bvh":
            raise RuntimeError("disk on fire")
        return real_read(path, *args, **kwargs)

    monkeypatch.setattr(ingest_module, "read_bvh", read)
    source = files_source("mine", root=str(folder), glob="*", unit_scale=0.01, tpose=False)
    log = io.StringIO()
    manifest_path = tmp_path / "out" / "manifest.json"
    manifest = ingest([source], tmp_path / "out", manifest_path, TPOSE, log)
    assert json.loads(manifest_path.read_text()) == json.loads(json.dumps(manifest))
    entries = {e["file"]: e for e in manifest["sources"]["mine"]["files"]}
    assert manifest["totals"] == {"ok": 2, "skipped": 5, "excluded": 0}
    assert entries["good.bvh"]["status"] == "ok"
    assert entries["boom.bvh"]["reason"] == f"{folder / 'boom.bvh'}:0: RuntimeError: disk on fire"
    assert entries["deep_hierarchy.bvh"]["reason"].endswith("is nested deeper than 64 joints")
    assert "0.001 fps, outside 1 to 1000 fps" in entries["frame_time_too_long.bvh"]["reason"]
    assert "frame count '¹'" in entries["superscript_frame_count.bvh"]["reason"]
    ok_twin = [n for n in ("twin.BVH", "twin.bvh") if entries[n]["status"] == "ok"]
    other = ({"twin.BVH", "twin.bvh"} - set(ok_twin)).pop()
    assert len(ok_twin) == 1 and f"clip name 'twin' is already taken by {ok_twin[0]}" in entries[other]["reason"]
    assert sorted(name for name, _, _ in read_motions(tmp_path / "out" / "mine.npz")) == ["good", "twin"]
    assert len(log.getvalue().strip().splitlines()) == 5


def test_limits_reach_the_reader_and_bad_limits_name_their_key(tmp_path):
    folder = tmp_path / "slow"
    folder.mkdir()
    shutil.copy(BAD / "frame_time_too_long.bvh", folder / "a.bvh")
    source = files_source("s", root=str(folder), unit_scale=0.01, tpose=False)
    manifest = ingest([source], tmp_path / "out", tmp_path / "m.json", TPOSE, io.StringIO(),
                      limits=bvh_limits({"bvh": {**DEFAULT_LIMITS.__dict__, "min_fps": 0.0005}}))
    assert manifest["totals"]["ok"] == 1 and manifest["sources"]["s"]["files"][0]["fps"] == 0.001
    for bvh_cfg, key in (({"max_depth": 0}, "max_depth"), ({"max_fps": float("nan")}, "max_fps"),
                         ({"max_joints": "many"}, "max_joints"), ({"depth": 3}, "depth")):
        with pytest.raises(SourceConfigError, match=rf"^ingest\.bvh\.{key}: "):
            bvh_limits({"bvh": {**DEFAULT_LIMITS.__dict__, **bvh_cfg}})
    fast = files_source("s", root=str(folder), unit_scale=0.01, fps=5000)
    with pytest.raises(SourceConfigError, match=r"data\.sources\.s\.fps: 5000 is outside 1 to 1000 fps"):
        ingest([fast], tmp_path / "out2", tmp_path / "m2.json", TPOSE)
    assert not (tmp_path / "m2.json").exists() and not (tmp_path / "out2").exists()  # refused before any work
    for key in ("tpose_jump_deg", "tpose_arm_max_elevation_deg"):
        with pytest.raises(SourceConfigError, match=rf"ingest\.{key}"):
            tpose_settings({**_composed(())["ingest"], key: float("nan")})


@pytest.mark.parametrize("fps", [float("inf"), float("nan"), 0.0])
def test_resample_refuses_a_rate_that_is_not_finite_and_positive(tmp_path, fps):
    with pytest.raises(ValueError, match=r"resample\.fps must be a finite positive number"):
        resample_store(tmp_path / "in.npz", tmp_path / "out.npz", fps)
