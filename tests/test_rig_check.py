"""`walkvae rig check` and the retarget stage's rig checks on real clips: the good maps give no warnings,
and deliberately broken ones built from them (swapped legs, a joint mapped to its parent, a wrong unit
scale, a finger offset in centimetres) are each flagged with a message naming the problem."""

from __future__ import annotations

import copy

import pytest
import yaml

from conf_sections import conf_section
from walkvae.cli import main
from walkvae.config import CONF_DIR, ParamsError, compose
from walkvae.io import write_motions
from walkvae.motion.bvh import read_bvh
from walkvae.motion.conventions import CMU_UNIT_M
from walkvae.motion.resample import resample
from walkvae.motion.retarget import RetargetSettings, RigCache, common_skeleton
from walkvae.motion.rig_check import CheckSettings
from walkvae.stages.retarget import retarget_store

RETARGET = RetargetSettings.from_config(conf_section("retarget"))
CHECKS = CheckSettings.from_config(conf_section("retarget.checks"))

pytestmark = pytest.mark.mocap


@pytest.fixture(scope="module")
def common():
    return common_skeleton(compose()["skeleton"])


def good(rig: str) -> dict:
    return yaml.safe_load((CONF_DIR / "rig" / f"{rig}.yaml").read_text())


def swapped_legs(cfg: dict) -> dict:
    cfg = copy.deepcopy(cfg)
    for part in ("UpLeg", "Leg", "Foot", "ToeBase"):
        cfg["joints"][f"Left{part}"], cfg["joints"][f"Right{part}"] = (
            cfg["joints"][f"Right{part}"], cfg["joints"][f"Left{part}"])  # fmt: skip
    return cfg


def remapped(cfg: dict, joint: str, entry) -> dict:
    cfg = copy.deepcopy(cfg)
    cfg["joints"][joint] = entry
    return cfg


def check(capsys, *args) -> tuple[int, str]:
    rc = main(["rig", "check", *args])
    captured = capsys.readouterr()
    return rc, captured.out + captured.err


@pytest.mark.parametrize("rig", ["cmu_motionbuilder", "cmu_daz", "bandai"])
def test_good_maps_give_no_warnings(rig, capsys):
    rc, out = check(capsys, rig, "--clips", "3")
    assert rc == 0, out
    assert "3 clip(s)" in out and out.rstrip().endswith("no warnings") and "warning:" not in out


def write_rig(tmp_path, name: str, cfg: dict) -> str:
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return str(path)


def test_swapped_legs_are_flagged(tmp_path, capsys):
    rc, out = check(capsys, write_rig(tmp_path, "swapped", swapped_legs(good("cmu_motionbuilder"))),
                    "--source", "cmu", "--clips", "2")  # fmt: skip
    assert rc == 1
    assert out.count("left/right: the hip line faces") == 2 and out.count("left/right: the left leg is") == 2
    assert out.count("left and right legs swapped") == 4 and "arms swapped" not in out


def test_a_joint_mapped_to_its_parent_is_flagged(tmp_path, capsys):
    rc, out = check(capsys, write_rig(tmp_path, "knee", remapped(good("cmu_daz"), "LeftLeg", "lThigh")),
                    "--source", "cmu_daz", "--clips", "2")  # fmt: skip
    assert rc == 1
    assert out.count("joints.LeftLeg -> 'lThigh' sits where joints.LeftUpLeg -> 'lThigh' does") == 2
    assert "a joint mapped to its parent" in out


@pytest.mark.parametrize("unit_scale", ["1.0", "0.01"])
def test_a_wrong_unit_scale_is_flagged(unit_scale, capsys):
    rc, out = check(capsys, "cmu_motionbuilder", "--unit-scale", unit_scale, "--clips", "2")
    assert rc == 1
    assert out.count("wrong unit scale?") == 2
    assert "source legs 14.8 m" in out if unit_scale == "1.0" else "source legs 0.148 m" in out


def test_an_offset_in_file_units_is_flagged(tmp_path, capsys):
    cfg = remapped(good("bandai"), "LeftHandIndex1", {"joint": "Hand_L", "offset_m": [4.0, 0.0, 0.0]})
    rc, out = check(capsys, write_rig(tmp_path, "cm_offset", cfg), "--source", "bandai", "--clips", "1")
    assert rc == 1
    assert "bone length: LeftHand->LeftHandIndex1 is" in out and "offset_m in file units" in out


def test_bad_input_is_one_line(tmp_path, capsys):
    for args, expected in (
        (["cmu_daz", "--source", "nope"], "--source nope: no such source in conf/data/*.yaml"),
        (["no_such_rig"], "no rig file"),
        ([str(tmp_path / "missing.yaml")], "missing.yaml: no such rig file"),
        (["cmu_daz", str(tmp_path / "missing.bvh")], "missing.bvh: no such file"),
        (["cmu_daz", "--clips", "0"], "--clips 0: must be at least 1"),
    ):
        rc, out = check(capsys, *args)
        assert rc == 2 and out.count("\n") == 1 and expected in out, out


def test_check_settings_from_config():
    checks = conf_section("retarget.checks")
    assert CheckSettings.from_config(checks).scale_range == (0.6, 1.6)
    with pytest.raises(ParamsError, match=r"retarget\.checks\.pelvis_pich_max_deg: unknown key \(known: pelvis_pitch"):
        CheckSettings.from_config({**checks, "pelvis_pich_max_deg": 3})
    with pytest.raises(ParamsError, match=r"retarget\.checks\.min_bone_m: missing"):
        CheckSettings.from_config({k: v for k, v in checks.items() if k != "min_bone_m"})
    with pytest.raises(ValueError, match=r"retarget.checks.scale_range: expected \[low, high\]"):
        CheckSettings.from_config({**checks, "scale_range": [1.0]})


def test_retarget_stage_reports_the_same_warnings(mocap_root, common, tmp_path):
    """retarget_store (the stage) runs the checks on every clip: the good map none, the broken ones each
    with its message in the clip's entry."""
    clip = read_bvh(mocap_root / "cmu" / "02_01.bvh", CMU_UNIT_M).frames(1)
    clip = resample(clip, 60.0).frames(0, 180)
    wrong_unit = clip.with_values(positions=clip.positions * 100, skeleton=clip.skeleton.scaled(100))
    write_motions(tmp_path / "in.npz", iter([("02_01", clip, {"subject": "02"})]))
    write_motions(tmp_path / "units.npz", iter([("02_01", wrong_unit, {"subject": "02"})]))
    base = good("cmu_motionbuilder")
    rigs = {"good": base, "swapped": swapped_legs(base), "parent": remapped(base, "LeftFoot", "LeftLeg")}
    cache = RigCache(common, rigs)

    def entry(rig: str, store: str = "in.npz") -> dict:
        (e,) = retarget_store(tmp_path / store, tmp_path / f"out_{rig}.npz", "cmu", rig, cache, RETARGET, CHECKS)
        return e

    ok = entry("good")
    assert ok["status"] == "ok" and ok["warnings"] == [] and abs(ok["checks"]["scale"] - 1.0) < 0.05
    assert any("left and right legs swapped" in w for w in entry("swapped")["warnings"])
    parent = entry("parent")
    assert parent["status"] == "failed" and "a joint mapped to its parent" in parent["error"]
    assert any("wrong unit scale?" in w for w in entry("good", "units.npz")["warnings"])


@pytest.mark.slow
def test_stage_script_prints_and_reports_the_warnings(mocap_root, tmp_path):
    """pipelines/retarget.py with a swapped-legs map (a rig file of its own rig folder): the stage still
    succeeds, and says so on stderr and in the report."""
    import json
    import subprocess
    import sys

    from walkvae.config import PROJECT_ROOT, params_text

    clip = resample(read_bvh(mocap_root / "cmu" / "02_01.bvh", CMU_UNIT_M).frames(1), 60.0).frames(0, 90)
    write_motions(tmp_path / "resample" / "cmu.npz", iter([("02_01", clip, {"subject": "02"})]))
    (tmp_path / "rig").mkdir()
    (tmp_path / "rig" / "swapped.yaml").write_text(yaml.safe_dump(swapped_legs(good("cmu_motionbuilder"))))
    out = tmp_path / "retarget"
    params = compose([
        "data=cmu", "data.sources.cmu.rig=swapped", f"retarget.rig_dir={tmp_path / 'rig'}",
        f"retarget.in_dir={tmp_path / 'resample'}", f"retarget.out_dir={out}", f"retarget.report={out}/report.json",
        f"retarget.plot.out={tmp_path}/retarget.png",
    ])  # fmt: skip
    (tmp_path / "params.yaml").write_text(params_text(params))
    run = subprocess.run([sys.executable, "pipelines/retarget.py", str(tmp_path / "params.yaml")], cwd=PROJECT_ROOT,
                         capture_output=True, text=True)  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "retarget: warning cmu/02_01: left/right: the hip line faces" in run.stderr
    assert "rig check warnings in 1 clip(s)" in run.stdout
    report = json.loads((out / "report.json").read_text())
    assert report["summary"]["cmu"]["warned"] == 1
    (entry,) = report["clips"]
    assert any("left and right legs swapped" in w for w in entry["warnings"])
    assert entry["checks"]["hips_facing_deg"] > 150


def test_an_undeclared_odd_bind_is_flagged(mocap_root, common, tmp_path, capsys):
    """CMU clips on a rig whose bind is no pose (bones along +Y, root on the hip line, mixed orders), one
    file Z-up: with the Motionbuilder map as it is, rig check and the stage name the missing keys; with
    ``bind_pose: none`` and ``up_axis: auto`` there is nothing to say."""
    from walkvae.motion.bvh import write_bvh
    from walkvae.motion.rebind import odd_bind, z_up

    files = []
    for name, turn in (("02_01", False), ("07_01", True)):
        motion = odd_bind(read_bvh(mocap_root / "cmu" / f"{name}.bvh", CMU_UNIT_M).frames(1, 361),
                          ("LeftUpLeg", "RightUpLeg"))  # fmt: skip
        files.append(tmp_path / f"{name}.bvh")
        write_bvh(z_up(motion) if turn else motion, files[-1], 0.01)
    paths = [str(f) for f in files]
    undeclared = write_rig(tmp_path, "undeclared", good("cmu_motionbuilder"))
    rc, out = check(capsys, undeclared, *paths, "--unit-scale", "0.01")
    assert rc == 1
    assert out.count("bind pose: the bind pose's legs point 180° from straight down") == 2
    assert out.count("declare bind_pose: none in the rig map") == 2
    assert out.count("up axis: the head is above the feet along +z in this file, but the rig map's up_axis is y") == 1
    declared = {**good("cmu_motionbuilder"), "bind_pose": "none", "up_axis": "auto"}
    rc, out = check(capsys, write_rig(tmp_path, "declared", declared), *paths, "--unit-scale", "0.01")
    assert rc == 0 and out.rstrip().endswith("no warnings"), out
    # The retarget stage's report says the same.
    clip = resample(read_bvh(files[0], 0.01), 60.0)
    write_motions(tmp_path / "odd.npz", iter([("02_01", clip, {"subject": "02"})]))
    cache = RigCache(common, {"undeclared": good("cmu_motionbuilder"), "declared": declared})
    for rig, flagged in (("undeclared", True), ("declared", False)):
        (e,) = retarget_store(tmp_path / "odd.npz", tmp_path / f"out_{rig}.npz", "odd", rig, cache,
                              RETARGET, CHECKS)  # fmt: skip
        assert e["status"] == "ok" and any("declare bind_pose: none" in w for w in e["warnings"]) == flagged
        assert e["warnings"] == [] or flagged
