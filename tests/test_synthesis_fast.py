"""The app's fast paths against straightforward references, on random inputs: the rigid projection (one
depth of the tree at a time, Horn's quaternion for the fans), the seam of a new clip (the candidates' first
frames only, the blend without the body-local round trip), the rotation, integration and decoding helpers,
and what /api/clip and /api/bvh answer."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

import synthesis_doubles as doubles
from walkvae.config import CONF_DIR
from walkvae.features import local_frame
from walkvae.synthesis import body, export, sequence
from walkvae.synthesis.decode import Synthesizer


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
    return export.RigidSkeleton.from_conf(yaml.safe_load((CONF_DIR / "skeleton" / "common21.yaml").read_text()),
                                          doubles.EXPORT.twist_min_sine)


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
    rigid = export.RigidSkeleton(parents, rng.normal(scale=0.2, size=(len(parents), 3)), doubles.EXPORT.twist_min_sine)
    positions = rng.normal(size=(40, len(parents), 3))
    np.testing.assert_allclose(rigid.project(positions), reference_project(rigid, positions), rtol=0, atol=1e-9)


def reference_next_clip(synth, latent, end_pose, match, blend_frames, prev_swapped, rigid):
    """``sequence.next_clip`` after a previous end, step by step: every candidate decoded and integrated,
    the seam jumps, the best one aligned, blended through the body-local frame, then projected."""
    options = sequence.candidates(synth, latent, match, prev_swapped)
    clips = synth.positions(np.stack([z for z, _ in options]))
    jumps = [sequence.seam_jump(end_pose, c[0]) for c in clips]
    best = int(np.argmin(jumps))
    blended = sequence.blend_into(sequence.align_to(clips[best], end_pose), end_pose, blend_frames)
    frames = (rigid.project(blended) if rigid is not None else blended)[1:]
    return frames, sequence.Seam(options[best][0], options[best][1], jumps[best])


@pytest.fixture(scope="module")
def synth():
    return doubles.make_synthesizer()


def test_first_frames_are_the_first_integrated_frames(synth):
    latents = np.random.default_rng(3).normal(size=(4, synth.latent_dim))
    features = synth.decode_features(latents)
    np.testing.assert_array_equal(synth.first_frames(features) + 0.0, synth.positions(latents)[:, 0])
    # an integration of its own (another start and facing) is asked for the first frame
    turned = Synthesizer(synth.model, synth.normalizer, synth.sliders, fps=synth.fps,
                         integrate=lambda f: local_frame.integrate(f, synth.fps, np.array([1.0, 0, 2.0]), 0.5))
    np.testing.assert_allclose(turned.first_frames(features), turned.positions(latents)[:, 0], rtol=0, atol=1e-12)
    assert np.abs(turned.first_frames(features) - synth.first_frames(features)).max() > 0.5
    turned.integrate = synth.integrate  # an integration set after construction is the one asked
    np.testing.assert_allclose(turned.first_frames(features), synth.first_frames(features), rtol=0, atol=1e-12)


@pytest.mark.parametrize("match", sequence.MATCH_MODES)
@pytest.mark.parametrize("blend_frames", [0, 1, 12, 200])
def test_next_clip_equals_the_step_by_step_reference(synth, match, blend_frames):
    rng = np.random.default_rng(blend_frames)
    rigid = common_rigid()
    for k in range(6):
        latent = rng.uniform(-2, 2, size=synth.latent_dim)
        previous = rng.uniform(-2, 2, size=synth.latent_dim)
        c, s = np.cos(rng.uniform(-np.pi, np.pi)), np.sin(rng.uniform(-np.pi, np.pi))
        end_pose = synth.clip_from_latent(previous)[-1] @ np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]]).T
        end_pose += np.r_[rng.uniform(-50, 50), 0, rng.uniform(-50, 50)]  # far from the origin, any heading
        for r in (rigid, None):
            fast, seam = sequence.next_clip(synth, latent, end_pose, match, blend_frames, k % 2 == 1, r)
            ref, ref_seam = reference_next_clip(synth, latent, end_pose, match, blend_frames, k % 2 == 1, r)
            np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-9)
            assert seam.swapped == ref_seam.swapped and abs(seam.jump - ref_seam.jump) < 1e-12
            np.testing.assert_array_equal(seam.latent, ref_seam.latent)


def test_rotate_y_is_the_rotation_matrix_bit_for_bit():
    """The one rotation about +Y (features, integration, the app): the products and sums of the matrix
    ``[[c, 0, s], [0, 1, 0], [-s, 0, c]]`` exactly, for every broadcast the code uses."""
    rng = np.random.default_rng(5)
    v = rng.normal(size=(7, 21, 3))
    for vectors, angle in ((v, rng.normal(size=(7, 1))), (v, np.float64(0.3)), (v, rng.normal(size=(4, 1, 1))),
                           (v[0], rng.normal(size=(5, 1))), (v[0, 0], rng.normal(size=6))):
        c, s = np.cos(angle), np.sin(angle)
        x, y, z = np.broadcast_arrays(vectors[..., 0], vectors[..., 1], vectors[..., 2], c)[:3]
        expected = np.stack([c * x + s * z, y, -s * x + c * z], axis=-1)
        fast = local_frame.rotate_y(vectors, angle)
        np.testing.assert_array_equal(fast, expected)
        assert fast.shape == expected.shape and fast.flags.c_contiguous
    assert body.rotate_y is local_frame.rotate_y


def test_leading_eigenvector_by_squares_and_by_eigh():
    rng = np.random.default_rng(11)
    basis = np.linalg.qr(rng.normal(size=(6, 4, 4)))[0]
    spectra = np.array([[1.0, 0.4, -0.3, 0.1], [1.1, 0.9, -0.5, 0.0], [1.0, 0.2, -0.2, 0.1],  # squares converge
                        [0.5, 0.2, -1.2, 0.1], [1.0, 0.999, -0.3, 0.1], [0.9, 0.1, -0.9, 0.0]])  # they do not
    a = np.einsum("fij,fj,fkj->fik", basis, spectra, basis)
    a = np.concatenate([a, np.full((1, 4, 4), np.nan)])
    q = export.leading_eigenvector(a)
    expected = basis[:, :, 0]  # the first column of each basis has the largest eigenvalue
    np.testing.assert_allclose(np.abs(np.einsum("fa,fa->f", q[:6], expected)), 1.0, rtol=0, atol=1e-10)
    assert np.isnan(q[6]).all()


def test_a_decoded_walk_is_projected_without_eigh(monkeypatch):
    """The poses the app projects converge by squares alone; eigh is only the fallback."""
    rigid = common_rigid()
    walker = doubles.walker_positions(1.0, 0.5, 0.3) + np.random.default_rng(2).normal(scale=0.005, size=(61, 21, 3))
    reference = reference_project(rigid, walker)
    calls = []
    eigh = np.linalg.eigh
    monkeypatch.setattr(np.linalg, "eigh", lambda a: calls.append(len(a)) or eigh(a))
    np.testing.assert_allclose(rigid.project(walker), reference, rtol=0, atol=1e-9)
    assert calls == []
    far = walker.copy()
    far[5, [1, 5, 9]] = far[5, [5, 1, 9]]  # hips swapped in one frame: the pelvis turned half round
    np.testing.assert_allclose(rigid.project(far), reference_project(rigid, far), rtol=0, atol=1e-9)


def test_the_synthesizers_integration_is_the_features_one():
    from walkvae.synthesis.decode import default_integrate

    rng = np.random.default_rng(9)
    feats = rng.normal(size=(61, local_frame.num_channels()))
    np.testing.assert_array_equal(default_integrate(60.0)(feats), local_frame.integrate(feats, 60.0))
    with pytest.raises(ValueError, match="features must be"):
        default_integrate(60.0)(np.zeros((5, 65)))


def test_the_direct_decode_equals_the_modules():
    import torch

    from walkvae.analysis.encoding import decode, decoder_steps, direct_decode
    from walkvae.models.conv_vae import ConvVAE

    torch.manual_seed(0)
    for kwargs in ({}, {"channels": (8, 16, 12), "filter_width": 5, "n_frames": 33}, {"output_smoothing": 1.0}):
        model = ConvVAE(**kwargs).eval()
        steps = decoder_steps(model)
        assert not any(isinstance(s, torch.nn.Module) for s in steps)  # every layer as a plain function
        z = torch.randn(3, model.latent_dim) * 2
        with torch.inference_mode():
            assert torch.equal(direct_decode(model, steps, z), model.decode(z))
    synth = Synthesizer(model, doubles.make_synthesizer().normalizer, doubles.make_synthesizer().sliders)
    with torch.inference_mode():
        plain = model.decode(torch.zeros(1, model.latent_dim)).numpy()
    np.testing.assert_array_equal(synth.decode_normalised(np.zeros((1, model.latent_dim))), plain)
    z = np.random.default_rng(1).normal(size=(7, model.latent_dim))
    with torch.inference_mode():  # the modules on the same batches as the evaluation's decode
        modules = np.concatenate([model.decode(torch.as_tensor(z[i : i + 3], dtype=torch.float32)).double().numpy()
                                  for i in range(0, 7, 3)])
    np.testing.assert_array_equal(decode(model, z, batch_size=3), modules)


def test_the_apps_clips_and_bvh_equal_the_reference_walk(synth):
    """/api/clip and /api/bvh on the rigid common skeleton against a walk built from the references
    (float32 frames within 1e-6; BVH numbers within 1e-6 plus the rounding of their six decimals)."""
    from fastapi.testclient import TestClient

    from conf_sections import app_settings
    from walkvae.app.server import asgi_app, decode_frames

    conf = yaml.safe_load((CONF_DIR / "skeleton" / "common21.yaml").read_text())
    settings = app_settings(skeleton=conf)
    rigid = common_rigid()
    sliders = np.random.default_rng(4).uniform(-2.5, 2.5, size=(4, 3)).round(3)
    latents = [synth.sliders.to_latent(s) for s in sliders]
    walk = [reference_project(rigid, sequence.place_first(synth.clip_from_latent(latents[0])))]
    swapped = False
    for z in latents[1:]:
        frames, seam = reference_next_clip(synth, z, walk[-1][-1], settings.match, settings.blend_frames, swapped,
                                           rigid)
        walk.append(frames)
        swapped = seam.swapped
    with TestClient(asgi_app(synth, settings), base_url="http://localhost") as client:
        res = client.post("/api/clip", json={"sliders": sliders[1].tolist(), "prev_end": walk[0][-1].tolist()})
        np.testing.assert_allclose(decode_frames(res.json()["frames"]), walk[1], rtol=0, atol=1e-6)
        text = client.post("/api/bvh", json={"clips": [{"sliders": s.tolist()} for s in sliders]}).text
    expected = export.bvh_text(np.concatenate(walk), synth.fps, conf, settings.export, offsets=rigid.offsets)
    head, _, numbers = text.partition("MOTION")
    expected_head, _, expected_numbers = expected.partition("MOTION")
    assert head == expected_head
    values = np.array([line.split() for line in numbers.splitlines()[3:]], dtype=float)
    expected_values = np.array([line.split() for line in expected_numbers.splitlines()[3:]], dtype=float)
    assert values.shape == expected_values.shape == (4 * 60 + 1, 3 + 3 * 21)
    np.testing.assert_allclose(values, expected_values, rtol=0, atol=1.01e-6)
