"""How the app serves: clips of concurrent requests decoded in one batch, and the decoder with its
upsampling folded into its convolutions."""

from __future__ import annotations

import asyncio
import json
import warnings

import numpy as np
import pytest
import torch
from torch import nn

import synthesis_doubles as doubles
from conf_sections import app_settings, composed
from walkvae.app import server
from walkvae.app.serving import UpsampledConv1d, fold_upsampling, prepare_for_serving, serving_model
from walkvae.models.conv_vae import ConvVAE
from walkvae.synthesis import export, sequence


@pytest.mark.parametrize("width", [1, 3, 4, 9, 15, 25])
@pytest.mark.parametrize("frames", [1, 5, 8])
def test_upsampled_conv_is_the_conv_of_the_upsampled_input(width, frames):
    torch.manual_seed(width)
    conv = nn.Conv1d(5, 7, width, padding="same" if width % 2 == 0 else (width - 1) // 2)
    x = torch.randn(3, 5, frames)
    with torch.no_grad(), warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Using padding='same' with even kernel", UserWarning)  # torch's, once
        expected = conv(nn.functional.interpolate(x, scale_factor=2, mode="nearest"))
    with torch.no_grad():
        got = UpsampledConv1d(conv)(x)
    assert got.shape == expected.shape == (3, 7, 2 * frames)
    torch.testing.assert_close(got, expected, rtol=0, atol=2e-6)


@pytest.mark.parametrize("conv", [nn.Conv1d(2, 2, 5, stride=2, padding=2), nn.Conv1d(2, 2, 5, padding=1),
                                  nn.Conv1d(2, 2, 5, padding="same", padding_mode="replicate"),
                                  nn.Conv1d(2, 2, 5, padding="same", dilation=2)])
def test_upsampled_conv_refuses_what_it_cannot_fold(conv):
    with pytest.raises(ValueError, match="needs a zero-padded 'same' Conv1d"):
        UpsampledConv1d(conv)


@pytest.mark.parametrize("width", [9, 25])
def test_the_serving_model_decodes_as_the_trained_one(width):
    torch.manual_seed(0)
    model = ConvVAE(n_frames=61, n_channels=66, latent_dim=20, filter_width=width).eval()
    fast = serving_model(model)
    assert not any(isinstance(m, nn.Upsample) for m in fast.decoder)
    assert sum(isinstance(m, UpsampledConv1d) for m in fast.decoder) == 3
    assert sum(isinstance(m, nn.Upsample) for m in model.decoder) == 3  # the model itself is left as it was
    z = torch.randn(16, 20)
    with torch.no_grad():
        expected, got = model.decode(z), fast.decode(z)
    assert got.shape == expected.shape == (16, 61, 66)
    assert (got - expected).abs().max() <= 1e-5 * expected.abs().max()
    x = torch.randn(4, 61, 66)  # the encoder is untouched
    with torch.no_grad():
        torch.testing.assert_close(fast.encode(x)[0], model.encode(x)[0], rtol=0, atol=0)


def test_fold_keeps_layers_it_cannot_fold():
    layers = nn.Sequential(nn.Upsample(scale_factor=2, mode="linear"), nn.Dropout(0.0), nn.Conv1d(2, 2, 3, padding=1),
                           nn.ReLU(), nn.Upsample(scale_factor=2), nn.Dropout(0.0), nn.Conv1d(2, 3, 3, padding=1))
    folded = fold_upsampling(layers)
    assert [type(m) for m in folded] == [nn.Upsample, nn.Dropout, nn.Conv1d, nn.ReLU, UpsampledConv1d]


def test_prepare_for_serving_swaps_in_the_folded_decoder_and_turns_onednn_on():
    torch.manual_seed(1)
    synth = doubles.make_synthesizer()
    synth.model = ConvVAE(n_frames=61, n_channels=66, latent_dim=20).eval()
    z = np.random.default_rng(0).normal(size=(3, 20))
    before, flag = synth.decode_normalised(z), torch.backends.mkldnn.enabled
    try:
        torch.backends.mkldnn.enabled = False
        assert prepare_for_serving(synth) is synth and torch.backends.mkldnn.enabled is True
        assert any(isinstance(m, UpsampledConv1d) for m in synth.model.decoder)
        np.testing.assert_allclose(synth.decode_normalised(z), before, rtol=0, atol=1e-5 * np.abs(before).max())
    finally:
        torch.backends.mkldnn.enabled = flag


def asks(synth, rng, n: int) -> list[sequence.ClipAsk]:
    end = sequence.next_clip(synth, np.zeros(20), None)[0][-1]
    modes = ("auto", "swap", "none")
    return [sequence.ClipAsk(rng.normal(size=20), None if k % 5 == 0 else end + 0.01 * k, modes[k % 3], k % 2 == 1)
            for k in range(n)]


@pytest.mark.parametrize("rigid", [False, True])
def test_next_clips_gives_each_clip_what_next_clip_gives_it_alone(rigid):
    """In one batch: first clips, clips after an end, every match mode. The double's decoder gives the same
    numbers in any batch, so the clips are the same numbers, but for the rigid projection's matrix products
    over more frames (float64 rounding)."""
    synth = doubles.make_synthesizer()
    settings = app_settings()
    projection = (export.RigidSkeleton.from_conf(composed()["skeleton"], settings.export.twist_min_sine)
                  if rigid else None)
    batch = asks(synth, np.random.default_rng(2), 11)
    together = sequence.next_clips(synth, batch, 12, projection)
    assert len(together) == len(batch)
    for ask, (frames, seam) in zip(batch, together, strict=True):
        alone, alone_seam = sequence.next_clip(synth, ask.latent, ask.end_pose, ask.match, 12, ask.prev_swapped,
                                               projection)
        np.testing.assert_allclose(frames, alone, rtol=0, atol=1e-12 if rigid else 0)
        assert seam.swapped == alone_seam.swapped and seam.jump == alone_seam.jump
        np.testing.assert_array_equal(seam.latent, alone_seam.latent)
        assert len(frames) == (61 if ask.end_pose is None else 60)


def clip_body(k: int, end: list) -> bytes:
    rng = np.random.default_rng(k)
    body = {"sliders": rng.uniform(-2, 2, size=3).round(3).tolist(), "prev_end": end}
    if k % 7 == 3:
        body["sliders"][0] = 9.0  # out of range: a 422 among the good requests
    return json.dumps(body).encode()


async def post(app, body: bytes) -> tuple[int, bytes]:
    pending, sent = [{"type": "http.request", "body": body, "more_body": False}], []

    async def receive():
        return pending.pop() if pending else {"type": "http.disconnect"}

    async def send(message):
        sent.append(message)

    scope = {"type": "http", "method": "POST", "path": "/api/clip", "query_string": b"",
             "headers": [(b"host", b"localhost"), (b"content-length", str(len(body)).encode())]}
    await app(scope, receive, send)
    return sent[0]["status"], b"".join(m.get("body", b"") for m in sent)


def clip_route(app) -> server.ClipRoute:
    while not isinstance(app, server.ClipRoute):
        app = app.app
    return app


@pytest.mark.parametrize("max_batch", [1, 4, 32])
def test_concurrent_requests_are_decoded_together_and_answered_as_alone(max_batch):
    synth = doubles.make_synthesizer()
    settings = app_settings(max_batch=max_batch)
    end = sequence.next_clip(synth, np.zeros(20), None)[0][-1].round(4).tolist()
    bodies = [clip_body(k, end) for k in range(20)]
    alone = [asyncio.run(post(server.asgi_app(synth, settings), body)) for body in bodies]
    app = server.asgi_app(synth, settings)

    async def all_at_once():
        return await asyncio.gather(*(post(app, body) for body in bodies))

    together = asyncio.run(all_at_once())
    assert together == alone  # the double decodes the same numbers in any batch: the same bytes
    assert {status for status, _ in together} == {200, 422}
    sizes = clip_route(app).batcher.batch_sizes
    assert max(sizes) == min(max_batch, 20 - sum(1 for k in range(20) if k % 7 == 3))
    assert sum(k * v for k, v in sizes.items()) == sum(1 for status, _ in together if status == 200)


def test_a_request_whose_client_left_is_not_decoded():
    synth = doubles.make_synthesizer()
    logic = server.SliderApp(synth, app_settings())
    batcher = server.ClipBatcher(logic, 8)
    ask = sequence.ClipAsk(np.zeros(20))

    async def one_left():
        stays = asyncio.ensure_future(batcher.clip(ask))
        leaves = asyncio.ensure_future(batcher.clip(ask))
        await asyncio.sleep(0)  # both queued
        leaves.cancel()
        return await stays

    answer = asyncio.run(one_left())
    assert answer["num_frames"] == 61 and batcher.batch_sizes == {1: 1}


def test_a_model_fault_reaches_every_request_of_its_batch():
    synth = doubles.make_synthesizer()
    logic = server.SliderApp(synth, app_settings())

    def broken(asks):
        raise RuntimeError("decoder exploded")

    logic.decode = broken
    batcher = server.ClipBatcher(logic, 8)

    async def two():
        return await asyncio.gather(*(batcher.clip(sequence.ClipAsk(np.zeros(20))) for _ in range(2)),
                                    return_exceptions=True)

    errors = asyncio.run(two())
    assert [str(e) for e in errors] == ["decoder exploded"] * 2
