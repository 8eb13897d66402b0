"""Blender's own BVH importer opens the export and puts every joint where the generated motion has it.

Needs a ``blender`` executable (Debian: ``apt-get install blender``); skipped without one (CI does not
install it: it is large). The manual equivalent: File > Import > Motion Capture (.bvh), scale 1.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

import synthesis_doubles as doubles
from walkvae.common_skeleton import common_skeleton
from walkvae.config import CONF_DIR
from walkvae.synthesis import export

BLENDER = shutil.which("blender")
SCRIPT = Path(__file__).resolve().parent / "blender_import_bvh.py"


@pytest.mark.slow
@pytest.mark.skipif(BLENDER is None, reason="blender not installed (apt-get install blender)")
def test_blender_imports_the_bvh_and_reproduces_the_positions(tmp_path):
    conf = yaml.safe_load((CONF_DIR / "skeleton" / "common21.yaml").read_text())
    truth = doubles.walker_positions(0.4, 0.45, 0.5)
    export.write_bvh_positions(tmp_path / "walk.bvh", truth, 60.0, conf, doubles.EXPORT)
    out = subprocess.run([BLENDER, "-b", "--python", str(SCRIPT), "--", str(tmp_path / "walk.bvh"),
                          str(tmp_path / "heads.json")], capture_output=True, text=True, timeout=300)
    assert "BLENDER_OK" in out.stdout, out.stdout[-2000:] + out.stderr[-2000:]
    data = json.loads((tmp_path / "heads.json").read_text())
    frames = [data["frames"][str(f)] for f in range(data["start"], data["start"] + len(truth))]
    heads = np.array([[f[name] for name in common_skeleton().names] for f in frames])
    # the importer's default axes (forward -Z, up Y) map BVH (x, y, z) to Blender (x, -z, y)
    expected = np.stack([truth[..., 0], -truth[..., 2], truth[..., 1]], axis=-1)
    assert np.linalg.norm(heads - expected, axis=-1).max() < 0.01
