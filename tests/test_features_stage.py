"""The features and normalize stage scripts end to end on a small clip store of real CMU walks."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest
import yaml

from walkvae.common_skeleton import common_skeleton
from walkvae.config import PROJECT_ROOT
from walkvae.features.normalize import Normalizer
from walkvae.io import write_motions
from walkvae.motion.bvh import read_bvh
from walkvae.motion.conventions import CMU_UNIT_M
from walkvae.motion.resample import resample

CLIPS = {"07_01": "07", "12_01": "12", "05_01": "05", "16_15": "16"}


def _stage(name: str):
    spec = importlib.util.spec_from_file_location(f"stage_{name}", PROJECT_ROOT / "pipelines" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _motions(mocap_root):
    for clip, subject in CLIPS.items():
        motion = resample(read_bvh(mocap_root / "cmu" / f"{clip}.bvh", unit_scale=CMU_UNIT_M).frames(1), 60.0)
        yield clip, motion, {"subject": subject, "source": "cmu"}
    short = resample(read_bvh(mocap_root / "cmu" / "07_02.bvh", unit_scale=CMU_UNIT_M).frames(1, 80), 60.0)
    yield "07_02", short, {"subject": "07", "source": "cmu"}


@pytest.mark.mocap
@pytest.mark.slow
def test_features_then_normalize_stage(mocap_root, tmp_path, monkeypatch):
    # The clip store holds CMU's own 31-joint skeleton: the stage picks the 21 common joints by name.
    write_motions(tmp_path / "retarget" / "cmu.npz", _motions(mocap_root), {"source": "cmu"})
    with open(PROJECT_ROOT / "conf" / "features" / "default.yaml") as fh:
        features = yaml.safe_load(fh)
    features.update(in_dir=str(tmp_path / "retarget"), out_dir=str(tmp_path / "features"))
    features["normalize"].update(in_path=str(tmp_path / "features" / "windows.npz"), out_dir=str(tmp_path / "norm"))
    params = {"data": {"sources": {"cmu": {}}}, "features": features}
    for name in ("features", "normalize"):
        stage = _stage(name)
        monkeypatch.setattr(stage, "load_params", lambda: params)
        assert stage.main() == 0

    with np.load(tmp_path / "features" / "windows.npz", allow_pickle=False) as data:
        windows = {k: data[k] for k in data.files}
    manifest = json.loads((tmp_path / "features" / "manifest.json").read_text())
    assert [c["clip"] for c in manifest["clips"]] == [*CLIPS, "07_02"]
    short = manifest["clips"][-1]
    assert short["status"] == "skipped" and "shorter than a window" in short["reason"]
    assert {c["split"] for c in manifest["clips"]} == {"train", "val", "test"}
    split_of = {c["clip"]: c["split"] for c in manifest["clips"]}
    assert all(split_of[c] == s for c, s in zip(windows["clip"], windows["split"], strict=True))
    assert windows["X"].shape[1:] == (61, 3 * common_skeleton().num_joints + 3)
    assert 0.7 < np.median(windows["speed"]) < 2.0  # CMU walks (m/s)
    assert 0.3 < np.median(windows["step_left"]) < 0.9

    norm = Normalizer.load(tmp_path / "norm" / "stats.npz")
    with np.load(tmp_path / "norm" / "windows.npz", allow_pickle=False) as data:
        assert set(data.files) == set(windows)
        z = data["X"]
        np.testing.assert_array_equal(data["clip"], windows["clip"])
    train = windows["split"] == "train"
    np.testing.assert_allclose(norm.mean, windows["X"][train].reshape(-1, 66).mean(0), atol=1e-4)
    np.testing.assert_allclose(norm.invert(z), windows["X"], atol=1e-5)
