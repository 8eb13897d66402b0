"""The app's fast paths against straightforward references: the rigid projection (one depth of the tree at
a time, Horn's quaternion for the fans) and the seam of a new clip, on random inputs."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

import synthesis_doubles as doubles
from walkvae.config import CONF_DIR
from walkvae.synthesis import export


def reference_project(rigid: export.RigidSkeleton, positions: np.ndarray) -> np.ndarray:
    """The projection written joint by joint, a fan's rotation from the SVD (``export.kabsch_matrix``)."""
    out = np.empty_like(positions)
    out[:, 0] = positions[:, 0]
    lengths = np.linalg.norm(rigid.offsets, axis=-1)
    for j in range(len(rigid.parents)):
        kids = np.flatnonzero(rigid.parents == j)
        if len(kids) > 1:
            rot = export.kabsch_matrix(rigid.offsets[kids], positions[:, kids] - out[:, j, None])
            out[:, kids] = out[:, j, None] + np.einsum("fij,kj->fki", rot, rigid.offsets[kids])
        elif len(kids) == 1:
            c = kids[0]
            bone = positions[:, c] - out[:, j]
            out[:, c] = out[:, j] + lengths[c] * bone / np.maximum(np.linalg.norm(bone, axis=-1, keepdims=True), 1e-12)
    return out


def common_rigid() -> export.RigidSkeleton:
    return export.RigidSkeleton.from_conf(yaml.safe_load((CONF_DIR / "skeleton" / "common21.yaml").read_text()))


@pytest.mark.parametrize("noise", [0.0, 0.003, 0.03, 0.3])
def test_projection_equals_the_joint_by_joint_reference(noise):
    rigid = common_rigid()
    rng = np.random.default_rng(int(noise * 1000))
    walker = doubles.walker_positions(rng.uniform(0, 6), rng.uniform(0.2, 0.6), rng.uniform(-1, 1))
    for turn in rng.uniform(-np.pi, np.pi, size=3):  # facing every way, so the fans turn by large angles
        c, s = np.cos(turn), np.sin(turn)
        posed = walker @ np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]]) + rng.normal(scale=noise, size=walker.shape)
        fast, reference = rigid.project(posed), reference_project(rigid, posed)
        np.testing.assert_allclose(fast, reference, rtol=0, atol=1e-9)
    lengths = export.bone_lengths(fast, rigid.parents)[:, 1:]
    np.testing.assert_allclose(lengths, np.broadcast_to(np.linalg.norm(rigid.offsets[1:], axis=1), lengths.shape),
                               atol=1e-9)


def test_projection_of_any_tree_equals_the_reference():
    """Fans of two to four children at several depths, a fan below a fan, and random positions."""
    parents = np.array([-1, 0, 0, 0, 1, 1, 2, 4, 4, 4, 4, 9, 3])
    rng = np.random.default_rng(7)
    rigid = export.RigidSkeleton(parents, rng.normal(scale=0.2, size=(len(parents), 3)))
    positions = rng.normal(size=(40, len(parents), 3))
    np.testing.assert_allclose(rigid.project(positions), reference_project(rigid, positions), rtol=0, atol=1e-9)
