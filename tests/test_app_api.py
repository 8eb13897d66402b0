"""The app's HTTP API: good requests, validation (422), body limit (413), no files outside static/."""

from __future__ import annotations

import json

import numpy as np
import pytest
from fastapi.testclient import TestClient

import synthesis_doubles as doubles
from conf_sections import app_settings, composed
from walkvae.app.server import AppConfigError, AppSettings, asgi_app, decode_frames
from walkvae.motion.bvh import parse_bvh
from walkvae.motion.fk import global_positions
from walkvae.sections import ParamsError
from walkvae.synthesis import sequence

SETTINGS = app_settings(max_body_bytes=8192, max_clips=6)


@pytest.fixture(scope="module")
def synth():
    return doubles.make_synthesizer()


@pytest.fixture(scope="module")
def client(synth):
    with TestClient(asgi_app(synth, SETTINGS), base_url="http://localhost:8765") as c:
        yield c


def test_page_and_info(client):
    page = client.get("/")
    assert page.status_code == 200 and "download BVH" in page.text and "cdn" not in page.text.lower()
    for asset in ("app.js", "render.js", "style.css"):
        assert client.get(f"/static/{asset}").status_code == 200
    info = client.get("/api/info").json()
    assert info["num_sliders"] == 3 and info["latent_dim"] == 20 and len(info["parents"]) == 21
    assert info["slider_range"] == SETTINGS.slider_range
    assert info["slider_method"] == "pca" and info["slider_labels"] == [f"{k} · pca component {k}" for k in (1, 2, 3)]
    assert info["slider_labels_from"] == "fit"  # no evaluation of these sliders given
    assert info["phase_dial"] is None  # PCA sliders have no phase sliders to turn into a dial
    assert info["slider_units"] == [None, None, None]  # nor a factor whose unit they could read in


def test_info_gives_the_phase_dial_of_fitted_sliders():
    app = asgi_app(doubles.make_synthesizer(phase_radius=1.3), SETTINGS)
    with TestClient(app, base_url="http://localhost:8765") as c:
        info = c.get("/api/info").json()
    assert info["num_sliders"] == 5 and info["phase_dial"] == {"sliders": [3, 4], "radius": 1.3}
    assert info["slider_labels"][:3] == ["1 · left step (+8.0 cm per unit)", "2 · right step (+8.0 cm per unit)",
                                         "3 · turning (+20.0 deg/s per unit)"]  # fmt: skip
    assert info["slider_units"] == [None] * 5  # fitted, not calibrated


def test_info_gives_calibrated_sliders_their_units():
    app = asgi_app(doubles.make_synthesizer(phase_radius=1.3, calibrated=True), SETTINGS)
    with TestClient(app, base_url="http://localhost:8765") as c:
        units = c.get("/api/info").json()["slider_units"]
    assert units[:3] == [pytest.approx({"unit": "cm", "offset": 60.0, "per_unit": 8.0}),
                         pytest.approx({"unit": "cm", "offset": 60.0, "per_unit": 8.0}),
                         pytest.approx({"unit": "deg/s", "offset": 0.0, "per_unit": 20.0})]  # fmt: skip
    assert units[3:] == [None, None]  # the phase dial is an angle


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


# ------------------------------------------------------------------------------ hardening of the boundary


@pytest.mark.parametrize(("host", "status"), [("evil.example", 400), ("localhost.evil.example", 400),
                                              ("127.0.0.1.nip.io:8765", 400), ("", 400), ("localhost:8765", 200),
                                              ("127.0.0.1", 200), ("[::1]:8765", 200), ("LOCALHOST.", 200)])
def test_only_allowed_host_headers_are_served(client, host, status):
    """A page on another site that rebinds its name to 127.0.0.1 sends its own name as Host: refused."""
    res = client.get("/api/info", headers={"host": host})
    assert res.status_code == status, res.text
    if status == 400:
        assert "is not allowed (app.allowed_hosts)" in res.json()["detail"]


def test_any_host_when_configured_and_the_bind_address_is_added(synth):
    from walkvae.app.server import with_bind_host

    with TestClient(asgi_app(synth, app_settings(allowed_hosts=("*",))), base_url="http://evil.example") as c:
        assert c.get("/api/info").status_code == 200
    assert with_bind_host(("localhost",), "192.168.1.5") == ("localhost", "192.168.1.5")
    assert with_bind_host(("localhost",), "0.0.0.0") == ("localhost",)
    assert with_bind_host(("localhost", "::1"), "::1") == ("localhost", "::1")


@pytest.mark.parametrize("path, method", [("/", "get"), ("/api/info", "get"), ("/static/app.js", "get"),
                                          ("/nope", "get"), ("/api/clip", "post")])
def test_every_response_carries_the_security_headers(client, path, method):
    res = getattr(client, method)(path, headers={"content-type": "application/json"}) if method == "get" else \
        client.post(path, content=b"{", headers={"content-type": "application/json"})
    assert res.headers["x-content-type-options"] == "nosniff" and res.headers["x-frame-options"] == "DENY"
    assert "default-src 'self'" in res.headers["content-security-policy"] and "frame-ancestors 'none'" in \
        res.headers["content-security-policy"]
    big = client.post("/api/clip", content=b" " * 9000, headers={"content-type": "application/json"})
    assert big.status_code == 413 and big.headers["x-frame-options"] == "DENY"


@pytest.mark.parametrize(("body", "message"), [
    (b'{"sliders": [0, ' + b"1" * 5000 + b', 0]}', "an integer of 5000 digits"),
    (b'{"sliders": [0, 0, 0], "match": "\xff"}', "not UTF-8"),
    (b"[" * 4000 + b"]" * 4000, "nested too deeply"),
    (b"", "not valid JSON"),
    (b"[1, 2, 3]", "Input should be a valid dictionary"),
    (b'{"sliders": ["1", 0, 0]}', "sliders.0: Input should be a valid number"),
    (b'{"sliders": [true, 0, 0]}', "sliders.0: Input should be a valid number"),
    (b'{"sliders": [0, 0, 0], "prev_swapped": 1}', "prev_swapped: Input should be a valid boolean"),
    (b'{"sliders": [0, 0, 0], "match": 3}', "match: Input should be a valid string"),
    (b'{"sliders": "0 0 0"}', "sliders: Input should be a valid list"),
])
def test_every_malformed_body_is_a_422_with_a_message(client, body, message):
    for path in ("/api/clip", "/api/bvh"):
        res = client.post(path, content=body, headers={"content-type": "application/json"})
        assert res.status_code == 422, (path, res.status_code, res.text[:200])
        if path == "/api/clip" or ":" not in message:  # field errors are the clip's; body errors both routes'
            assert message in res.json()["detail"], res.json()


def test_messages_show_numbers_not_numpy_reprs(client):
    res = client.post("/api/clip", json={"sliders": [0.0, 9.0, 0.0]})
    assert res.json()["detail"] == "sliders[1] = 9.0 is not a finite number in [-3, 3]"


def test_an_export_is_bounded_by_its_frames_and_by_the_exports_running(synth):
    from walkvae.app.server import create_app

    settings = app_settings(max_clips=6, max_export_frames=2 * 61, max_concurrent_exports=1)
    with TestClient(asgi_app(synth, settings), base_url="http://localhost") as c:
        res = c.post("/api/bvh", json={"clips": [{"sliders": [0, 0, 0]}] * 3})
        assert res.status_code == 422 and "3 clips x 61 frames is more than the 122 frames" in res.json()["detail"]
        assert c.post("/api/bvh", json={"clips": [{"sliders": [0, 0, 0]}] * 2}).status_code == 200
    app = create_app(synth, settings)
    app.state.logic.exports.acquire()  # an export in progress
    with TestClient(app, base_url="http://localhost") as c:
        res = c.post("/api/bvh", json={"clips": [{"sliders": [0, 0, 0]}]})
        assert res.status_code == 503 and res.headers["retry-after"] == "2" and "running" in res.json()["detail"]
    app.state.logic.exports.release()


def test_non_finite_model_output_is_a_clear_500(synth):
    nan_synth = doubles.make_synthesizer()
    nan_synth.integrate = lambda features: np.full((len(features), 21, 3), np.nan)
    with TestClient(asgi_app(nan_synth, SETTINGS), base_url="http://localhost", raise_server_exceptions=False) as c:
        for path, body in (("/api/clip", {"sliders": [0, 0, 0]}), ("/api/bvh", {"clips": [{"sliders": [0, 0, 0]}]})):
            res = c.post(path, json=body)
            assert res.status_code == 500 and "non-finite positions" in res.json()["detail"], res.text


def test_a_body_slower_than_the_timeout_gets_408():
    import asyncio

    from walkvae.app.server import BodyLimit

    sent = []

    async def never_more():
        if not sent:
            sent.append("first")
            return {"type": "http.request", "body": b"{", "more_body": True}
        await asyncio.sleep(60)

    async def send(message):
        sent.append(message)

    async def app(scope, receive, send):
        raise AssertionError("the app must not see a body that never completed")

    scope = {"type": "http", "headers": [(b"content-type", b"application/json")]}
    asyncio.run(BodyLimit(app, 1000, timeout_s=0.2)(scope, never_more, send))
    assert sent[1]["status"] == 408 and b"not received within 0.2 s" in sent[2]["body"]


@pytest.mark.parametrize(("section", "key", "value"), [
    ("synthesis", "slider_range", float("nan")), ("synthesis", "latent_range", float("inf")),
    ("app", "max_clips", 0), ("app", "workers", 1.5), ("app", "header_timeout_s", float("nan")),
    ("app", "max_body_bytes", True), ("app", "allowed_hosts", "localhost"), ("app", "body_timeout_s", -1),
    ("synthesis", "fps", float("nan")), ("synthesis", "blend_frames", -1), ("synthesis", "torch_threads", 0),
    ("app", "http", "nginx"), ("app", "loop", ["uvloop"]), ("synthesis", "match_leading_leg", "always"),
    ("synthesis", "rigid_bones", "yes"),
])
def test_bad_app_settings_name_their_key(section, key, value):
    params = composed()
    params[section][key] = value
    with pytest.raises(AppConfigError, match=rf"^{section}\.{key}: "):
        AppSettings.from_params(params)


@pytest.mark.parametrize(("section", "change", "message"), [
    ("app", {"max_clip": 6}, r"^app\.max_clip: unknown key"), ("synthesis", {"rigid_bone": False},
                                                                 r"^synthesis\.rigid_bone: unknown key"),
])
def test_an_unknown_app_or_synthesis_key_is_refused(section, change, message):
    params = composed()
    params[section].update(change)
    with pytest.raises(ParamsError, match=message):
        AppSettings.from_params(params)
    del params[section][next(iter(change))], params[section]["allowed_hosts" if section == "app" else "fps"]
    with pytest.raises(ParamsError, match=rf"^{section}\.(allowed_hosts|fps): missing"):
        AppSettings.from_params(params)


@pytest.mark.parametrize(("key", "value"), [("unit_scale", float("inf")), ("unit_scale", 0),
                                            ("end_site_fraction", float("nan")), ("twist_min_sine", 2.0),
                                            ("rotation_channels", ["Zrotation", "Xrotation"]),
                                            ("rotation_channels", "ZXY")])
def test_bad_export_options_name_their_key(key, value):
    params = composed()
    params["synthesis"]["export"][key] = value
    with pytest.raises(AppConfigError, match=rf"^synthesis\.export\.{key}: "):
        AppSettings.from_params(params)
    params = composed()
    params["synthesis"]["blend_frames"] = 0
    assert AppSettings.from_params(params).blend_frames == 0


def test_the_direct_clip_route_answers_as_the_framework_route(synth):
    """ClipRoute against the FastAPI route it stands in front of: status, headers and bytes of the body,
    for good requests and for every kind of malformed one."""
    from walkvae.app.server import BodyLimit, Guard, create_app

    framework = Guard(BodyLimit(create_app(synth, SETTINGS), SETTINGS.max_body_bytes))
    end = [[0.01 * j, 0.9, 0.02 * j] for j in range(21)]
    bodies = [json.dumps(b).encode() for b in (
        {"sliders": [0.5, -1.0, 0.25]}, {"sliders": [1, 2, -2], "prev_end": end, "prev_swapped": True},
        {"latents": [0.1] * 20, "prev_end": end, "match": "none"}, {"sliders": [0, 0, 0], "match": "swap",
                                                                    "prev_end": end},
        {"sliders": [0, 9, 0]}, {"sliders": [0, 0]}, {"sliders": ["1", 0, 0]}, {"sliders": [True, 0, 0]},
        {"sliders": [0, 0, 0], "latents": [0] * 20}, {}, {"sliders": [0, 0, 0], "extra": 1},
        {"sliders": [0, 0, 0], "match": "sideways"}, {"sliders": [0, 0, 0], "prev_end": [[0, 0]]},
        {"sliders": [0, 0, 0], "prev_end": [[1e9, 0, 0]] * 21}, [1, 2],
    )] + [b"", b"{", b"\xff\xfe", b'{"sliders": [1' + b"0" * 40 + b", 0, 0]}", b"[" * 50000 + b"]" * 50000]
    with TestClient(asgi_app(synth, SETTINGS), base_url="http://localhost") as fast, \
            TestClient(framework, base_url="http://localhost") as slow:
        statuses = set()
        for body in bodies:
            a, b = (c.post("/api/clip", content=body, headers={"content-type": "application/json"})
                    for c in (fast, slow))
            assert a.status_code == b.status_code and a.content == b.content, body[:80]
            assert {k: v for k, v in a.headers.items() if k != "server-timing"} == \
                   {k: v for k, v in b.headers.items() if k != "server-timing"}
            statuses.add(a.status_code)
        assert statuses == {200, 422, 413}
        for method in ("get", "put"):  # anything but a POST goes to the framework (405)
            codes = {getattr(c, method)("/api/clip").status_code for c in (fast, slow)}
            assert codes == {405}
