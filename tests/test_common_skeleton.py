"""The common skeleton has one home, conf/skeleton/common21.yaml: the features' joint order follows it."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from conf_sections import conf_section
from features_helpers import constructed_walk
from walkvae import common_skeleton as cs
from walkvae.config import CONF_DIR
from walkvae.features import local_frame as lf
from walkvae.features import windows as win
from walkvae.features.mirror import mirror_permutation
from walkvae.synthesis import body, export

SRC = Path(__file__).resolve().parents[1] / "src"
CONF = yaml.safe_load((CONF_DIR / "skeleton" / "common21.yaml").read_text())


@pytest.fixture
def project_with(tmp_path, monkeypatch):
    """Point the common skeleton at a project whose conf/skeleton/common21.yaml has the given joints."""

    def make(joints: list[dict]):
        path = cs.skeleton_file(tmp_path)
        path.parent.mkdir(parents=True)
        path.write_text(yaml.safe_dump({**CONF, "joints": joints}, sort_keys=False))
        monkeypatch.setenv("WALKVAE_PROJECT_ROOT", str(tmp_path))
        cs.common_skeleton.cache_clear()
        return cs.common_skeleton()

    yield make
    cs.common_skeleton.cache_clear()


def test_the_common_skeleton_is_the_conf_file_read_once():
    skeleton = cs.common_skeleton()
    assert skeleton is cs.common_skeleton()
    assert skeleton.names == tuple(j["name"] for j in CONF["joints"]) and skeleton.names[0] == "Hips"
    assert skeleton.same_as(cs.load_common_skeleton(CONF_DIR / "skeleton" / "common21.yaml"))
    assert skeleton.parents[skeleton.index("LeftArm")] == skeleton.index("Spine1")
    with pytest.raises(ValueError):  # one skeleton shared by every caller: nobody changes it
        skeleton.offsets[0, 0] = 1.0
    assert (lf.num_joints(), lf.num_channels()) == (21, 66)


def test_swapping_two_joints_in_the_conf_swaps_them_in_the_features(project_with):
    names = cs.common_skeleton().names
    positions, _ = constructed_walk(steps=4)  # in the conf's order
    cfg = win.FeatureConfig.from_config(conf_section("features"))
    item = win.ClipInput("cmu", "07_01", "07", positions, 60.0, names)
    before, _, factors_before = win.clip_windows(item, cfg)
    heading_before = body.heading(positions)
    joints = list(CONF["joints"])
    i, j = names.index("LeftToeBase"), names.index("RightUpLeg")  # parents stay before children
    joints[i], joints[j] = joints[j], joints[i]

    swapped = project_with(joints)
    assert swapped.names[i] == "RightUpLeg" and swapped.names[j] == "LeftToeBase"
    after, _, factors_after = win.clip_windows(item, cfg)
    order = [names.index(n) for n in swapped.names]
    shape = (*before.shape[:-1], 21, 3)
    np.testing.assert_array_equal(after[..., :63].reshape(shape), before[..., :63].reshape(shape)[..., order, :])
    np.testing.assert_array_equal(after[..., 63:], before[..., 63:])
    assert all(np.array_equal(factors_after[k], factors_before[k]) for k in factors_before)
    assert swapped.names[mirror_permutation()[i]] == "LeftUpLeg"
    assert lf.JointRoles.from_names(swapped.names, cfg.roles).right_hip == i
    assert export.skeleton_conf_parts(None)[0] == swapped.names
    np.testing.assert_array_equal(body.heading(positions[:, order]), heading_before)


def test_the_feature_layout_follows_the_number_of_joints(project_with):
    fingers = ("LeftHandIndex1", "RightHandIndex1")
    project_with([j for j in CONF["joints"] if j["name"] not in fingers])
    assert (lf.num_joints(), lf.num_channels()) == (19, 60)
    with pytest.raises(ValueError, match=r"\[F, 60\]"):
        lf.integrate(np.zeros((3, 66)), 60.0)


def test_a_params_skeleton_other_than_the_common_one_is_refused():
    assert cs.require_common(CONF, "params.yaml skeleton")[0] == cs.common_skeleton().names
    joints = list(CONF["joints"])
    joints[4], joints[5] = joints[5], joints[4]
    with pytest.raises(ValueError, match="params.yaml skeleton: joints .* differ from the common skeleton's"):
        cs.require_common({**CONF, "joints": joints}, "params.yaml skeleton")


def test_no_second_list_of_the_joint_names_in_the_source():
    """No literal in src/ spells out the common skeleton (more than half of its joints), and no file has
    the first three joint names in a row, quoted: the order lives in conf/skeleton/common21.yaml only."""
    names = cs.common_skeleton().names
    in_a_row = re.compile(r"""\s*,\s*""".join(rf"""["']{n}["']""" for n in names[:3]))
    lists, rows = [], []
    for path in sorted((SRC / "walkvae").rglob("*")):
        if not path.is_file() or path.suffix not in {".py", ".js", ".html", ".yaml", ".json"}:
            continue
        text = path.read_text()
        rows += [str(path)] if in_a_row.search(text) else []
        if path.suffix != ".py":
            continue
        for node in ast.walk(ast.parse(text)):
            elts = node.keys if isinstance(node, ast.Dict) else getattr(node, "elts", None)
            found = {e.value for e in elts or () if isinstance(e, ast.Constant) and e.value in names}
            if isinstance(node, ast.Tuple | ast.List | ast.Set | ast.Dict) and len(found) > len(names) // 2:
                lists.append(f"{path}:{node.lineno}")
    assert lists == [] and rows == []
