"""Synthesis: decode shapes and units, slider maths, appending clips, BVH export round trip."""

from __future__ import annotations

import numpy as np
import pytest

import synthesis_doubles as doubles
from walkvae.common_skeleton import common_skeleton
from walkvae.motion.bvh import parse_bvh, read_bvh
from walkvae.motion.fk import global_positions
from walkvae.synthesis import body, export, sequence
from walkvae.synthesis.decode import SliderBasis


@pytest.fixture(scope="module")
def synth():
    return doubles.make_synthesizer()


def test_decode_gives_metres_on_the_common_skeleton(synth):
    clip = synth.clip_from_sliders(np.array([1.0, 0.5, 0.3]))
    assert clip.shape == (61, 21, 3) and clip.dtype == np.float64
    index = common_skeleton().index
    height = clip[:, index("Head"), 1].max() - clip[:, [index("LeftToeBase"), index("RightToeBase")], 1].min()
    assert 1.2 < height < 2.2  # metres, not centimetres or CMU units
    # decode -> de-normalise -> integrate recovers the double's walker (float32 network output aside)
    truth = doubles.walker_positions(np.arctan2(0.5, 1.0), 0.3 + 0.1 * np.tanh(np.hypot(1.0, 0.5)), 0.12)
    assert np.abs(clip - truth).max() < 0.01
    batch = synth.positions(np.zeros((3, 20)))
    assert batch.shape == (3, 61, 21, 3)


def test_decode_refuses_wrong_sizes_and_non_finite(synth):
    with pytest.raises(ValueError, match="3 finite"):
        synth.clip_from_sliders(np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        synth.clip_from_latent(np.full(20, np.nan))
    with pytest.raises(ValueError, match="last axis 20"):
        synth.clip_from_latent(np.zeros(19))


def test_slider_basis_round_trip_and_leading_leg_swap(tmp_path):
    rng = np.random.default_rng(0)
    basis = np.linalg.qr(rng.normal(size=(20, 3)))[0].T
    sliders = SliderBasis(basis, rng.normal(size=20), np.array([2.0, 1.5, 0.5]))
    s = np.array([0.7, -1.2, 0.4])
    z = sliders.to_latent(s)
    np.testing.assert_allclose(sliders.from_latent(z), s, atol=1e-12)
    np.testing.assert_allclose(sliders.from_latent(sliders.swap_leading_leg(z)), [-0.7, 1.2, 0.4], atol=1e-12)
    # the part of a raw latent outside the slider subspace survives the swap
    extra = z + rng.normal(size=20)
    off = extra - sliders.to_latent(sliders.from_latent(extra))
    swapped = sliders.swap_leading_leg(extra)
    np.testing.assert_allclose(swapped - sliders.to_latent(sliders.from_latent(swapped)), off, atol=1e-12)
    fitted = SliderBasis(np.linalg.qr(rng.normal(size=(20, 5)))[0].T, rng.normal(size=20), np.ones(5),
                         method="regression", factors=("step_left", "step_right", "turning", "cos_phase", "sin_phase"))
    s5 = np.array([0.7, -1.2, 0.4, 0.9, -0.3])  # a basis fitted to the factors swaps the leg by its phase sliders
    np.testing.assert_allclose(fitted.from_latent(fitted.swap_leading_leg(fitted.to_latent(s5))),
                               [0.7, -1.2, 0.4, -0.9, 0.3], atol=1e-12)
    np.savez(tmp_path / "sliders.npz", basis=basis, mean=np.zeros(20), scale=np.ones(3))
    assert SliderBasis.load(tmp_path / "sliders.npz").latent_dim == 20
    np.savez(tmp_path / "bad.npz", basis=basis, mean=np.zeros(20))
    with pytest.raises(ValueError, match="scale"):
        SliderBasis.load(tmp_path / "bad.npz")


@pytest.mark.parametrize("match", ["auto", "swap", "none"])
def test_walk_continues_root_and_heading_at_every_seam(synth, match):
    latents = np.tile(np.r_[1.0, 0.5, 0.6, np.zeros(17)], (4, 1))
    walk = sequence.build_walk(synth, latents, match, blend_frames=12)
    pos = walk.positions
    assert pos.shape == (61 + 3 * 60, 21, 3) and walk.num_frames == len(pos)
    root_step = np.linalg.norm(np.diff(pos[:, 0, [0, 2]], axis=0), axis=-1)
    seams = [60 * k - 1 for k in (1, 2, 3)]  # step from a clip's last frame to the next clip's first
    inside = np.delete(root_step, seams)
    assert root_step[seams].max() < 1.2 * inside.max()  # no root jump
    yaw_step = np.abs(body.wrap_angle(np.diff(body.heading(pos))))
    assert yaw_step[seams].max() < 1.5 * np.delete(yaw_step, seams).max() + 1e-3
    pose_step = np.linalg.norm(np.diff(pos, axis=0), axis=-1).max(axis=1)
    assert pose_step[seams].max() < 1.5 * np.delete(pose_step, seams).max()
    # the walk turns left (slider 3 > 0 turns this double left) and keeps turning across seams
    assert np.unwrap(body.heading(pos))[-1] > 0.5


def test_leading_leg_matching_shrinks_the_seam_jump(synth):
    latents = np.tile(np.r_[1.0, 0.5, 0.0, np.zeros(17)], (3, 1))
    none = sequence.build_walk(synth, latents, "none")
    auto = sequence.build_walk(synth, latents, "auto")
    swap = sequence.build_walk(synth, latents, "swap")
    assert none.seams[1].jump > 0.02  # the double's clip ends half a cycle out of phase
    assert auto.seams[1].jump < 0.005 and swap.seams[1].jump < 0.005
    assert [s.swapped for s in swap.seams] == [False, True, False]  # "swap" alternates the leading leg


def test_replace_last_redecodes_only_the_current_clip(synth):
    walk = sequence.Walk(synth)
    walk.append(np.zeros(20) + 0.5)
    walk.append(np.zeros(20) + 0.5)
    first = walk.segments[0].copy()
    walk.replace_last(np.r_[1.0, -1.0, 0.8, np.zeros(17)])
    assert len(walk.segments) == 2
    np.testing.assert_array_equal(walk.segments[0], first)


def test_export_round_trip_reproduces_positions(tmp_path):
    truth = doubles.walker_positions(0.4, 0.45, 0.5)
    path = tmp_path / "walk.bvh"
    export.write_bvh_positions(path, truth, 60.0, None, doubles.EXPORT)
    motion = read_bvh(path)
    assert motion.skeleton.names == common_skeleton().names and motion.num_frames == 61
    assert np.abs(global_positions(motion) - truth).max() < 0.01
    assert set(motion.skeleton.end_sites) == {4, 8, 12, 16, 20}
    bent = export.bend_sine(truth[:, 2] - truth[:, 1], truth[:, 3] - truth[:, 2])
    assert bent.min() > 0  # the legs really are two-bone chains here, not straight sticks


def test_export_of_a_generated_walk_is_within_a_centimetre(synth):
    walk = sequence.build_walk(synth, np.tile(np.r_[0.3, 1.0, -0.5, np.zeros(17)], (3, 1)), "auto")
    motion, _ = parse_bvh(export.bvh_text(walk.positions, synth.fps, None, doubles.EXPORT))
    assert np.abs(global_positions(motion) - walk.positions).max() < 0.01


def test_export_is_read_by_an_independent_parser(tmp_path):
    bvhio = pytest.importorskip("bvhio")
    truth = doubles.walker_positions(0.0)
    path = tmp_path / "walk.bvh"
    export.write_bvh_positions(path, truth, 60.0, None, doubles.EXPORT)
    root = bvhio.readAsHierarchy(str(path))
    names = [joint.Name for joint, _, _ in root.layout()]
    assert names[: len(common_skeleton().names)] == list(common_skeleton().names)


def test_export_refuses_bad_positions():
    with pytest.raises(ValueError, match=r"\[F, 21, 3\]"):
        export.positions_to_motion(np.zeros((10, 20, 3)), 60.0, None, doubles.EXPORT)
    bad = doubles.walker_positions(0.0)
    bad[3, 4, 1] = np.inf
    with pytest.raises(ValueError, match="finite"):
        export.positions_to_motion(bad, 60.0, None, doubles.EXPORT)


def test_export_on_the_common_skeleton_conf_keeps_its_rest_directions():
    import yaml

    from walkvae.config import CONF_DIR

    conf = yaml.safe_load((CONF_DIR / "skeleton" / "common21.yaml").read_text())
    truth = doubles.walker_positions(1.0, 0.4, -0.3)
    motion = export.positions_to_motion(truth, 60.0, conf, doubles.EXPORT)
    names, parents, offsets = export.skeleton_conf_parts(conf)
    assert motion.skeleton.names == names and list(motion.skeleton.parents) == list(parents)
    rest = motion.skeleton.offsets
    norms = np.linalg.norm(rest, axis=1) * np.linalg.norm(offsets, axis=1)
    cosine = np.sum(rest * offsets, axis=1) / np.maximum(norms, 1e-12)
    single = [j for j in range(1, 21) if np.sum(parents == parents[j]) == 1]  # bones not in the pelvis/chest fan
    assert cosine[single].min() > 0.999
    assert cosine[1:].min() > 0.9  # the fans keep the motion's shape, turned onto the conf's T-pose
    motion2, _ = parse_bvh(export.bvh_text(truth, 60.0, conf, doubles.EXPORT))
    assert np.abs(global_positions(motion2) - truth).max() < 0.01


def test_rigid_walk_keeps_the_common_bone_lengths_and_exports_exactly(synth):
    import yaml

    from walkvae.config import CONF_DIR

    conf = yaml.safe_load((CONF_DIR / "skeleton" / "common21.yaml").read_text())
    rigid = export.RigidSkeleton.from_conf(conf, doubles.EXPORT.twist_min_sine)
    latents = np.tile(np.r_[1.0, 0.5, 0.6, np.zeros(17)], (3, 1))
    loose = sequence.build_walk(synth, latents, "none")  # the double's bones differ from the conf's
    walk = sequence.build_walk(synth, latents, "none", rigid=rigid)
    lengths = export.bone_lengths(walk.positions, rigid.parents)[:, 1:]
    np.testing.assert_allclose(lengths, np.broadcast_to(np.linalg.norm(rigid.offsets[1:], axis=1), lengths.shape),
                               atol=1e-9)
    assert np.abs(walk.positions[:, 0] - loose.positions[:, 0]).max() < 1e-9  # the root path is untouched
    motion, _ = parse_bvh(export.bvh_text(walk.positions, synth.fps, conf, doubles.EXPORT, offsets=rigid.offsets))
    assert np.abs(global_positions(motion) - walk.positions).max() < 1e-4


def test_rigid_projection_equals_the_ik_reconstruction():
    import yaml

    from walkvae.config import CONF_DIR

    rigid = export.RigidSkeleton.from_conf(yaml.safe_load((CONF_DIR / "skeleton" / "common21.yaml").read_text()),
                                   doubles.EXPORT.twist_min_sine)
    noisy = doubles.walker_positions(0.2, 0.4, 0.3) + np.random.default_rng(0).normal(scale=0.01, size=(61, 21, 3))
    _, reconstructed = export.solve_rotations(noisy, rigid.parents, rigid.offsets)
    np.testing.assert_allclose(rigid.project(noisy), reconstructed, atol=1e-9)


def test_vectorised_unroll_matches_the_reference():
    from walkvae.motion import quat

    q = quat.normalize(np.random.default_rng(1).normal(size=(50, 3, 4)))
    np.testing.assert_allclose(export.unroll(q), quat.unroll(q))
