"""The app's HTTP API: good requests, validation (422), body limit (413), no files outside static/."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fastapi.testclient import TestClient

import synthesis_doubles as doubles
from walkvae.app.server import AppSettings, asgi_app, decode_frames
from walkvae.motion.bvh import parse_bvh
from walkvae.motion.fk import global_positions
from walkvae.synthesis import sequence

SETTINGS = AppSettings(max_body_bytes=8192, max_clips=6)


@pytest.fixture(scope="module")
def synth():
    return doubles.make_synthesizer()


@pytest.fixture(scope="module")
def client(synth):
    with TestClient(asgi_app(synth, SETTINGS)) as c:
        yield c


def test_page_and_info(client):
    page = client.get("/")
    assert page.status_code == 200 and "download BVH" in page.text and "cdn" not in page.text.lower()
    for asset in ("app.js", "render.js", "style.css"):
        assert client.get(f"/static/{asset}").status_code == 200
    info = client.get("/api/info").json()
    assert info["num_sliders"] == 3 and info["latent_dim"] == 20 and len(info["parents"]) == 21
    assert info["slider_range"] == SETTINGS.slider_range


def test_clip_then_appended_clip_continue(client, synth):
    first = client.post("/api/clip", json={"sliders": [1.0, 0.5, 0.2]}).json()
    assert first["num_frames"] == 61 and first["frames_encoding"] == "float32-le-base64"
    frames = decode_frames(first["frames"]).astype(np.float64)
    assert frames.shape == (61, 21, 3)
    end = frames[-1].tolist()
    second = client.post("/api/clip", json={"sliders": [1.0, 0.5, 0.2], "prev_end": end}).json()
    assert second["num_frames"] == 60 and second["swapped"] is True  # the double needs the swap here
    nxt = decode_frames(second["frames"]).astype(np.float64)
    assert np.linalg.norm(nxt[0, 0] - frames[-1, 0]) < 0.05  # root continues
    np.testing.assert_allclose(second["requested_sliders"], [1.0, 0.5, 0.2], atol=1e-9)
    np.testing.assert_allclose(second["sliders"], [-1.0, -0.5, 0.2], atol=1e-9)
    # the stateless request chain equals the library's walk
    walk = sequence.build_walk(synth, np.tile(synth.sliders.to_latent(np.array([1.0, 0.5, 0.2])), (2, 1)))
    np.testing.assert_allclose(np.concatenate([frames, nxt]), walk.positions, atol=2e-4)


def test_bvh_download_parses_and_matches_the_walk(client, synth):
    clips = [{"sliders": [0.5, 0.5, 0.0]}, {"latents": [0.1] * 20}, {"sliders": [0.5, 0.5, -0.5]}]
    res = client.post("/api/bvh", json={"clips": clips})
    assert res.status_code == 200 and "attachment" in res.headers["content-disposition"]
    motion, _ = parse_bvh(res.text)
    assert motion.num_frames == 61 + 2 * 60
    latents = np.stack([synth.sliders.to_latent(np.array([0.5, 0.5, 0.0])), np.full(20, 0.1),
                        synth.sliders.to_latent(np.array([0.5, 0.5, -0.5]))])
    walk = sequence.build_walk(synth, latents)
    assert np.abs(global_positions(motion) - walk.positions).max() < 0.01


@pytest.mark.parametrize(
    ("payload", "message"),
    [
        ({"sliders": [0.0, 0.0]}, "expected 3 numbers"),
        ({"latents": [0.0] * 21}, "expected 20 numbers"),
        ({"sliders": [0.0, 9.0, 0.0]}, "sliders[1]"),
        ({"sliders": [0.0, 0.0, 0.0], "latents": [0.0] * 20}, "exactly one"),
        ({}, "exactly one"),
        ({"sliders": ["a", 0, 0]}, "sliders.0"),
        ({"sliders": [0, 0, 0], "match": "sometimes"}, "match"),
        ({"sliders": [0, 0, 0], "prev_end": [[0, 0, 0]] * 20}, "prev_end"),
        ({"sliders": [0, 0, 0], "prev_end": [[0, 1e9, 0]] * 21}, "prev_end[1]"),
        ({"sliders": [0, 0, 0], "extra": 1}, "extra"),
    ],
)
def test_bad_clip_requests_get_422_with_a_message(client, payload, message):
    res = client.post("/api/clip", json=payload)
    assert res.status_code == 422, res.text
    assert message in res.json()["detail"]


@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_numbers_are_refused(client, token):
    body = '{"sliders": [0.0, TOKEN, 0.0]}'.replace("TOKEN", token)
    res = client.post("/api/clip", content=body, headers={"content-type": "application/json"})
    assert res.status_code == 422 and "finite" in res.json()["detail"]


def test_malformed_json_and_too_many_clips(client):
    res = client.post("/api/clip", content="{not json", headers={"content-type": "application/json"})
    assert res.status_code == 422
    res = client.post("/api/bvh", json={"clips": [{"sliders": [0, 0, 0]}] * 7})
    assert res.status_code == 422 and "at most" not in res.text and "1 to 6" in res.json()["detail"]
    assert client.post("/api/bvh", json={"clips": []}).status_code == 422


def test_body_size_is_limited(client):
    big = json.dumps({"sliders": [0.0, 0.0, 0.0], "pad": "x" * 10000})
    res = client.post("/api/clip", content=big, headers={"content-type": "application/json"})
    assert res.status_code == 413

    def chunks():  # no content-length: the streamed body is counted
        for _ in range(10):
            yield b" " * 1000

    res = client.post("/api/clip", content=chunks(), headers={"content-type": "application/json"})
    assert res.status_code == 413


@pytest.mark.parametrize(
    "path",
    [
        "/static/../server.py",
        "/static/%2e%2e/server.py",
        "/static/..%2fserver.py",
        "/static/%2e%2e%2f%2e%2e%2fcli.py",
        "/static//etc/passwd",
        "/static/%2fetc%2fpasswd",
        "/static/....//server.py",
        "/../../../etc/passwd",
        "/server.py",
        "/static/",
    ],
)
def test_nothing_outside_static_is_served(client, path):
    res = client.get(path)
    assert res.status_code in (404, 405), (path, res.status_code)
    assert "import" not in res.text and "root:" not in res.text
