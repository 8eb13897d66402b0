"""The slider app: a local FastAPI server and one static page (``static/``).

Routes (all JSON in and out unless said otherwise; every malformed request gets 422 with a message:
invalid JSON or UTF-8, integers of more than 30 digits, nesting too deep, a string or boolean where a
number belongs (no coercion); bodies over ``app.max_body_bytes`` get 413, bodies slower than
``app.body_timeout_s`` 408, headers over ``app.max_header_bytes`` 431, a Host header outside
``app.allowed_hosts`` 400):

``GET  /``            the page (``static/index.html``); ``GET /static/<file>`` its assets, nothing else.
``GET  /api/info``    sizes, ranges, fps, joint names and parents, the slider basis and its phase dial
                      (for the page).
``POST /api/clip``    one clip to append: ``{"sliders": [3]}`` or ``{"latents": [c]}`` (finite, within
                      ``±synthesis.slider_range`` / ``±synthesis.latent_range``), optionally ``"prev_end"``
                      (the previous clip's last frame, ``[21][3]`` metres, finite, ``|x| <= 1e4``),
                      ``"prev_swapped"`` and ``"match"`` (auto | swap | none). Returns ``frames``: the
                      positions ``[num_frames, 21, 3]`` in metres as base64 of little-endian float32
                      (``frames_encoding``; 20x cheaper than a JSON list), the ``latent``/``sliders``
                      decoded, the requested ones, ``swapped`` and ``seam_jump_cm``.
``POST /api/bvh``     ``{"clips": [{"sliders"|"latents"}, ...], "match"}`` (at most ``app.max_clips``, and
                      clips x frames per clip at most ``app.max_export_frames``): the same walk rebuilt and
                      exported as BVH (``text/plain`` attachment); 503 while ``app.max_concurrent_exports``
                      exports are running.

Every response carries ``X-Content-Type-Options``, ``X-Frame-Options``, a same-origin
``Content-Security-Policy`` and ``Referrer-Policy``. Connections are closed when a request's headers take
longer than ``app.header_timeout_s`` (an idle new connection too) or after ``app.keep_alive_s`` idle.
The server is stateless: the page keeps the walk, so any number of tabs, and ``app.workers`` processes,
can serve it.
"""

from __future__ import annotations

import asyncio
import base64
import json
import math
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fastapi import FastAPI, HTTPException, Request
from fastapi.responses import FileResponse, Response
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, ConfigDict, ValidationError

from walkvae.app.protocols import PROTOCOLS, SECURITY_HEADERS
from walkvae.app.serving import prepare_for_serving
from walkvae.common_skeleton import common_skeleton
from walkvae.errors import WalkvaeError
from walkvae.sections import strict_section
from walkvae.synthesis import export, sequence
from walkvae.synthesis.decode import Synthesizer

STATIC_DIR = Path(__file__).resolve().parent / "static"
FRAMES_ENCODING = "float32-le-base64"
MAX_COORD = 1e4  # metres: a previous end further than 10 km from the origin is refused
MAX_INT_DIGITS = 30  # a JSON integer longer than this is refused before int() sees it (4,300 digits raise)
LOOPBACK_HOSTS = ("localhost", "127.0.0.1", "::1")
LOOPS = ("uvloop", "asyncio")  # app.loop: uvicorn's event loops (uvloop: libuv, less CPU per request)
WORKER_ENV = "WALKVAE_APP_WORKER"  # the spec a worker process builds its app from (see worker_app)


class AppConfigError(WalkvaeError, ValueError):
    """An ``app`` or ``synthesis`` setting the server cannot use (the message names the key)."""


def _setting(section: dict, where: str, key: str, kind: type = float, low: float = 0.0):
    """A finite number (``kind`` int: an integer) above ``low`` from a conf/ section, or an
    :class:`AppConfigError` naming ``where.key``."""
    value = section[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or (kind is int and not isinstance(value, int)):
        raise AppConfigError(f"{where}.{key}: expected {'an integer' if kind is int else 'a number'}, got {value!r}")
    if not math.isfinite(value) or value <= low:
        raise AppConfigError(f"{where}.{key}: must be a finite number above {low:g}, got {value!r}")
    return kind(value)


APP_KEYS = ("host", "allowed_hosts", "port", "model_dir", "metrics", "max_body_bytes", "max_clips", "max_export_frames",
            "max_concurrent_exports", "workers", "http", "loop", "header_timeout_s", "body_timeout_s", "keep_alive_s",
            "max_header_bytes", "max_connections", "max_batch")
SYNTHESIS_KEYS = ("fps", "slider_range", "latent_range", "blend_frames", "match_leading_leg", "rigid_bones",
                  "torch_threads", "export")


@dataclass(frozen=True)
class AppSettings:
    """``app`` and ``synthesis`` params the server needs (conf/app/default.yaml, conf/synthesis/default.yaml):
    built by :meth:`from_params`, every value from conf/."""

    slider_range: float
    latent_range: float
    fps: float
    torch_threads: int
    blend_frames: int
    match: str
    rigid_bones: bool
    max_body_bytes: int
    max_clips: int
    max_export_frames: int
    max_concurrent_exports: int
    allowed_hosts: tuple[str, ...]
    header_timeout_s: float
    body_timeout_s: float
    keep_alive_s: float
    max_header_bytes: int
    max_connections: int
    max_batch: int
    workers: int
    http: str
    loop: str
    export: export.ExportOptions
    skeleton: dict | None = field(hash=False)

    @classmethod
    def from_params(cls, params: dict) -> AppSettings:
        """Settings from the ``app``, ``synthesis`` and ``skeleton`` sections; a section with an unknown or
        a missing key is a :class:`~walkvae.sections.ParamsError`, a value the server cannot use an
        :class:`AppConfigError`, each naming the key."""
        syn = strict_section(params.get("synthesis"), SYNTHESIS_KEYS, "synthesis")
        app = strict_section(params.get("app"), APP_KEYS, "app")
        hosts = app["allowed_hosts"]
        if isinstance(hosts, str) or not all(isinstance(h, str) and h for h in hosts or [None]):
            raise AppConfigError(f"app.allowed_hosts: expected a list of host names, got {hosts!r}")
        if not isinstance(syn["rigid_bones"], bool):
            raise AppConfigError(f"synthesis.rigid_bones: expected true or false, got {syn['rigid_bones']!r}")
        return cls(
            slider_range=_setting(syn, "synthesis", "slider_range"),
            latent_range=_setting(syn, "synthesis", "latent_range"),
            fps=_setting(syn, "synthesis", "fps"),
            torch_threads=_setting(syn, "synthesis", "torch_threads", int),
            blend_frames=_setting(syn, "synthesis", "blend_frames", int, low=-1),
            match=_choice(syn, "synthesis", "match_leading_leg", sequence.MATCH_MODES),
            rigid_bones=syn["rigid_bones"],
            max_body_bytes=_setting(app, "app", "max_body_bytes", int),
            max_clips=_setting(app, "app", "max_clips", int),
            max_export_frames=_setting(app, "app", "max_export_frames", int),
            max_concurrent_exports=_setting(app, "app", "max_concurrent_exports", int),
            allowed_hosts=tuple(h.lower() for h in hosts),
            header_timeout_s=_setting(app, "app", "header_timeout_s"),
            body_timeout_s=_setting(app, "app", "body_timeout_s"),
            keep_alive_s=_setting(app, "app", "keep_alive_s"),
            max_header_bytes=_setting(app, "app", "max_header_bytes", int),
            max_connections=_setting(app, "app", "max_connections", int),
            max_batch=_setting(app, "app", "max_batch", int),
            workers=_setting(app, "app", "workers", int),
            http=_choice(app, "app", "http", tuple(PROTOCOLS)),
            loop=_choice(app, "app", "loop", LOOPS),
            export=_export_options(syn["export"]),
            skeleton=params["skeleton"] or None,
        )


def _choice(section: dict, where: str, key: str, choices: tuple[str, ...]) -> str:
    value = section[key]
    if value not in choices:
        raise AppConfigError(f"{where}.{key}: {value!r} is not one of {', '.join(choices)}")
    return value


def _export_options(section: dict) -> export.ExportOptions:
    try:
        return export.ExportOptions.from_params(section)
    except ValueError as err:
        raise AppConfigError(str(err)) from None


class ClipSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)  # strict: no "1" or true for a number
    sliders: list[float] | None = None
    latents: list[float] | None = None


class ClipRequest(ClipSpec):
    prev_end: list[list[float]] | None = None
    prev_swapped: bool = False
    match: str | None = None


class BVHRequest(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    clips: list[ClipSpec]
    match: str | None = None


def encode_frames(frames: np.ndarray) -> str:
    """Positions ``[n, J, 3]`` as base64 of little-endian float32 (``FRAMES_ENCODING``)."""
    return base64.b64encode(np.ascontiguousarray(frames, dtype="<f4").tobytes()).decode("ascii")


def decode_frames(text: str, num_joints: int = 21) -> np.ndarray:
    """Inverse of :func:`encode_frames`: ``[n, J, 3]`` float32."""
    return np.frombuffer(base64.b64decode(text), dtype="<f4").reshape(-1, num_joints, 3)


def refuse(message: str) -> HTTPException:
    return HTTPException(status_code=422, detail=message)


def check_vector(name: str, values: list[float], size: int, bound: float) -> np.ndarray:
    """A finite vector of ``size`` numbers within ``±bound``, or a 422 naming what is wrong."""
    if len(values) != size:
        raise refuse(f"{name}: expected {size} numbers, got {len(values)}")
    array = np.asarray(values, dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(array) | (np.abs(array) > bound))
    if len(bad):
        index = int(bad[0])
        raise refuse(f"{name}[{index}] = {float(array[index])!r} is not a finite number in [-{bound:g}, {bound:g}]")
    return array


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise ValueError(f"an integer of {len(text.lstrip('-'))} digits (at most {MAX_INT_DIGITS})")
    return int(text)


def parse_body(body: bytes, model: type[BaseModel]) -> BaseModel:
    """A request model from a JSON body, or a 422 saying what is wrong: not UTF-8, not JSON, integers too
    long, nesting too deep, or a field of the wrong type (strictly: no string or bool for a number)."""
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as err:
        raise refuse(f"body: not UTF-8 text (byte {err.start})") from None
    try:
        data = json.loads(text, parse_int=_bounded_int)
    except RecursionError:
        raise refuse("body: JSON nested too deeply") from None
    except ValueError as err:  # json.JSONDecodeError included
        raise refuse(f"body: not valid JSON ({err})") from None
    try:
        return model.model_validate(data)
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(p) for p in first.get("loc", ()))
        raise refuse(f"{where or 'body'}: {first.get('msg', 'invalid request')}") from None


def check_frames(frames: np.ndarray) -> np.ndarray:
    """Frames the model produced, or a 500 saying they are not finite (a model of NaN weights)."""
    if not np.isfinite(frames).all():
        raise HTTPException(status_code=500, detail="the model produced non-finite positions; "
                                                    "its model directory holds unusable weights")
    return frames


class SliderApp:
    """The request logic, independent of HTTP: validation and synthesis for one :class:`Synthesizer`."""

    def __init__(self, synth: Synthesizer, settings: AppSettings):
        if settings.match not in sequence.MATCH_MODES:
            raise ValueError(f"synthesis.match_leading_leg: {settings.match!r} not in {sequence.MATCH_MODES}")
        self.synth, self.settings = synth, settings
        self.rigid = (export.RigidSkeleton.from_conf(settings.skeleton, settings.export.twist_min_sine)
                      if settings.rigid_bones else None)
        self.exports = threading.BoundedSemaphore(settings.max_concurrent_exports)
        self.clip_frames = len(synth.clip_from_latent(np.zeros(synth.latent_dim)))  # the cost unit of exports

    def latent_of(self, spec: ClipSpec) -> np.ndarray:
        s = self.settings
        if (spec.sliders is None) == (spec.latents is None):
            raise refuse("give exactly one of 'sliders' and 'latents'")
        if spec.sliders is not None:
            sliders = check_vector("sliders", spec.sliders, self.synth.sliders.n_sliders, s.slider_range)
            return self.synth.sliders.to_latent(sliders)
        return check_vector("latents", spec.latents, self.synth.latent_dim, s.latent_range)

    def match_of(self, match: str | None) -> str:
        match = self.settings.match if match is None else match
        if match not in sequence.MATCH_MODES:
            raise refuse(f"match: {match!r} is not one of {', '.join(sequence.MATCH_MODES)}")
        return match

    def info(self) -> dict:
        s, sl = self.settings, self.synth.sliders
        names, parents, _ = export.skeleton_conf_parts(s.skeleton)
        return {
            "num_sliders": sl.n_sliders, "latent_dim": sl.latent_dim, "slider_range": s.slider_range,
            "latent_range": s.latent_range, "fps": self.synth.fps, "blend_frames": s.blend_frames,
            "match": s.match, "max_clips": s.max_clips, "joints": list(names), "parents": parents.tolist(),
            "basis": sl.basis.tolist(), "mean": sl.mean.tolist(), "scale": sl.scale.tolist(),
            "slider_method": sl.method, "slider_labels": sl.labels(),
            "slider_labels_from": "measured" if sl.effects else "fit", "phase_dial": sl.phase_dial(),
            "slider_units": sl.units(),
        }

    def clip_ask(self, req: ClipRequest) -> sequence.ClipAsk:
        """The clip a request asks for, checked (a 422 naming what is wrong), as :meth:`decode` takes it."""
        latent = self.latent_of(req)
        end = None
        if req.prev_end is not None:
            joints = common_skeleton().num_joints
            if len(req.prev_end) != joints or any(len(p) != 3 for p in req.prev_end):
                raise refuse(f"prev_end: expected [{joints}][3] joint positions")
            end = check_vector("prev_end", [v for p in req.prev_end for v in p], 3 * joints, MAX_COORD)
            end = end.reshape(-1, 3)
        return sequence.ClipAsk(latent, end, self.match_of(req.match), req.prev_swapped)

    def decode(self, asks: list[sequence.ClipAsk]) -> list[tuple[np.ndarray, sequence.Seam]]:
        """The frames and seam of each ask, decoded together (:func:`sequence.next_clips`)."""
        return sequence.next_clips(self.synth, asks, self.settings.blend_frames, self.rigid)

    def clip_response(self, ask: sequence.ClipAsk, frames: np.ndarray, seam: sequence.Seam) -> dict:
        """The ``/api/clip`` response for a decoded ask (a 500 when its frames are not finite)."""
        check_frames(frames)
        return {
            "num_frames": len(frames),
            "frames": encode_frames(frames),
            "frames_encoding": FRAMES_ENCODING,
            "latent": seam.latent.tolist(),
            "sliders": self.synth.sliders.from_latent(seam.latent).tolist(),
            "requested_latent": ask.latent.tolist(),
            "requested_sliders": self.synth.sliders.from_latent(ask.latent).tolist(),
            "swapped": seam.swapped,
            "seam_jump_cm": 100.0 * seam.jump,
        }

    def clip(self, req: ClipRequest) -> dict:
        """The ``/api/clip`` response to one request, decoded alone."""
        ask = self.clip_ask(req)
        [(frames, seam)] = self.decode([ask])
        return self.clip_response(ask, frames, seam)

    def walk(self, req: BVHRequest) -> sequence.Walk:
        s = self.settings
        if not 1 <= len(req.clips) <= s.max_clips:
            raise refuse(f"clips: expected 1 to {s.max_clips} clips, got {len(req.clips)}")
        if len(req.clips) * self.clip_frames > s.max_export_frames:
            raise refuse(f"clips: {len(req.clips)} clips x {self.clip_frames} frames is more than the "
                         f"{s.max_export_frames} frames an export may have")
        latents = np.stack([self.latent_of(c) for c in req.clips])
        return sequence.build_walk(self.synth, latents, self.match_of(req.match), s.blend_frames, self.rigid)

    def bvh(self, req: BVHRequest) -> str:
        """The walk's BVH text; at most ``max_concurrent_exports`` at once (503 beyond: exports are the
        costly requests and must not starve the clips of the other clients)."""
        if not self.exports.acquire(blocking=False):
            raise HTTPException(status_code=503, detail="another BVH export is running; try again in a moment",
                                headers={"Retry-After": "2"})
        try:
            positions = check_frames(self.walk(req).positions)
            offsets = self.rigid.offsets if self.rigid is not None else None
            return export.bvh_text(positions, self.synth.fps, self.settings.skeleton, self.settings.export, offsets)
        finally:
            self.exports.release()


class ClipBatcher:
    """Decodes the clips of the ``/api/clip`` requests that wait at the same time in one
    :meth:`SliderApp.decode` call (a decoder batch and a rigid projection cost less per clip than one call
    each: ``bench/app_cpu.py``).

    A request's clip is queued and the decode scheduled for the event loop's next turn, so every request
    that got this far before then joins it: under load many clients at once, at most ``max_batch`` a call;
    a lone request waits one turn of the loop. The decode runs on the loop itself, as one clip did (on a
    small CPU a hop to a thread and its GIL hand-offs cost more than they overlap)."""

    def __init__(self, logic: SliderApp, max_batch: int):
        self.logic, self.max_batch = logic, max_batch
        self.queue: list[tuple[sequence.ClipAsk, asyncio.Future]] = []
        self.scheduled = False
        self.batch_sizes: dict[int, int] = {}  # how many decodes had each size (for benchmarks and tests)

    async def clip(self, ask: sequence.ClipAsk) -> dict:
        """The response for ``ask`` (:meth:`SliderApp.clip_response`), once its batch is decoded."""
        loop = asyncio.get_running_loop()
        future = loop.create_future()
        self.queue.append((ask, future))
        if not self.scheduled:
            self.scheduled = True
            loop.call_soon(self.decode_queued)
        return await future

    def decode_queued(self) -> None:
        batch, self.queue = self.queue[: self.max_batch], self.queue[self.max_batch :]
        self.scheduled = bool(self.queue)
        if self.scheduled:
            asyncio.get_running_loop().call_soon(self.decode_queued)
        batch = [(ask, future) for ask, future in batch if not future.done()]  # done: its client went away
        if not batch:
            return
        self.batch_sizes[len(batch)] = self.batch_sizes.get(len(batch), 0) + 1
        try:
            decoded = self.logic.decode([ask for ask, _ in batch])
        except Exception as err:  # a fault of the model or the code, not of a request: every one gets it
            for _, future in batch:
                future.set_exception(err)
            return
        for (ask, future), (frames, seam) in zip(batch, decoded, strict=True):
            try:
                future.set_result(self.logic.clip_response(ask, frames, seam))
            except HTTPException as err:
                future.set_exception(err)


async def send_json(send, status: int, detail: str, headers: list[tuple[bytes, bytes]] | None = None) -> None:
    """A whole JSON response ``{"detail": ...}`` on an ASGI ``send``."""
    body = json.dumps({"detail": detail}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            *(headers or [])]})
    await send({"type": "http.response.body", "body": body})


class BodyLimit:
    """ASGI middleware: 413 for request bodies over ``limit`` bytes (declared or streamed), 408 for a body
    not received within ``timeout_s``."""

    def __init__(self, app, limit: int, timeout_s: float = 20.0):
        self.app, self.limit, self.timeout_s = app, limit, timeout_s

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        declared = dict(scope.get("headers") or []).get(b"content-length")
        if declared is not None and (not declared.isdigit() or len(declared) > 12 or int(declared) > self.limit):
            return await self.too_large(send)
        # Read the whole (bounded) body first: the framework turns errors raised while it reads into 400s.
        chunks, seen, more = [], 0, True
        try:
            async with asyncio.timeout(self.timeout_s):
                while more:
                    message = await receive()
                    if message["type"] != "http.request":
                        return await self.app(scope, _replay([message]), send)
                    chunks.append(message.get("body", b""))
                    seen += len(chunks[-1])
                    if seen > self.limit:
                        return await self.too_large(send)
                    more = message.get("more_body", False)
        except TimeoutError:
            return await send_json(send, 408, f"request body not received within {self.timeout_s:g} s",
                                   [(b"connection", b"close")])
        started = time.perf_counter()

        async def timed_send(message):  # Server-Timing: the time from the whole body read to the response
            if message["type"] == "http.response.start":
                took = (time.perf_counter() - started) * 1e3
                message = {**message, "headers": [*message.get("headers", []),
                                                  (b"server-timing", f"app;dur={took:.2f}".encode())]}
            await send(message)

        await self.app(scope, _replay([{"type": "http.request", "body": b"".join(chunks), "more_body": False}],
                                      receive), timed_send)

    async def too_large(self, send):
        await send_json(send, 413, f"request body larger than {self.limit} bytes")


class ClipRoute:
    """ASGI: ``POST /api/clip`` answered straight from :class:`SliderApp`, its clips decoded in batches with
    those of concurrent requests (:class:`ClipBatcher`), everything else passed on to ``app`` (the FastAPI
    application). The same status, JSON body and headers as the framework's route and its error handler,
    without their routing, request object and response classes: about a tenth of a request's CPU time, on
    the request every client of the app repeats."""

    def __init__(self, app, logic: SliderApp, max_batch: int = 1):
        self.app, self.logic, self.batcher = app, logic, ClipBatcher(logic, max_batch)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["path"] != "/api/clip" or scope["method"] != "POST":
            return await self.app(scope, receive, send)
        chunks, more = [], True
        while more:
            message = await receive()
            if message["type"] != "http.request":
                return None  # the client went away
            chunks.append(message.get("body", b""))
            more = message.get("more_body", False)
        headers = [(b"content-type", b"application/json")]
        try:
            ask = self.logic.clip_ask(parse_body(b"".join(chunks), ClipRequest))
            status, body = 200, clip_json(await self.batcher.clip(ask))
        except HTTPException as err:  # as FastAPI's handler answers it
            status = err.status_code
            body = json.dumps({"detail": err.detail}, ensure_ascii=False, allow_nan=False,
                              separators=(",", ":")).encode()
            headers += [(k.lower().encode("latin-1"), v.encode("latin-1")) for k, v in (err.headers or {}).items()]
        await send({"type": "http.response.start", "status": status,
                    "headers": [(b"content-length", str(len(body)).encode()), *headers]})
        await send({"type": "http.response.body", "body": body})


def host_name(header: bytes) -> str:
    """The host of a ``Host`` header, without port, brackets or a final dot, lower case."""
    text = header.decode("latin-1").strip().lower()
    if text.startswith("["):
        text = text[1 : text.find("]")] if "]" in text else ""
    elif ":" in text:
        text = text.rsplit(":", 1)[0]
    return text.rstrip(".")


class Guard:
    """ASGI middleware: 400 for a ``Host`` header not in ``allowed_hosts`` (so a page on another site cannot
    drive a local server through DNS rebinding; ``*`` allows any), 431 for headers over
    ``max_header_bytes`` (headers that arrive in pieces are bounded by the protocol,
    :mod:`walkvae.app.protocols`), and the security headers on every response."""

    def __init__(self, app, allowed_hosts: tuple[str, ...] = LOOPBACK_HOSTS, max_header_bytes: int = 16384):
        self.app, self.allowed = app, frozenset(h.lower() for h in allowed_hosts)
        self.max_header_bytes = max_header_bytes

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)

        async def secured(message):
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", []), *SECURITY_HEADERS]}
            await send(message)

        headers = scope.get("headers") or []
        if sum(len(k) + len(v) + 4 for k, v in headers) > self.max_header_bytes:
            return await send_json(secured, 431, f"request headers larger than {self.max_header_bytes} bytes",
                                   [(b"connection", b"close")])
        host = host_name(dict(headers).get(b"host", b""))
        if "*" not in self.allowed and host not in self.allowed:
            return await send_json(secured, 400, f"Host {host[:100]!r} is not allowed (app.allowed_hosts)")
        await self.app(scope, receive, secured)


def _replay(messages: list[dict], then=None):
    """An ASGI ``receive`` that returns ``messages`` and afterwards defers to ``then`` (disconnects)."""
    pending = list(messages)

    async def receive():
        if pending:
            return pending.pop(0)
        if then is not None:
            return await then()
        return {"type": "http.disconnect"}

    return receive


def json_bytes(data: dict) -> bytes:
    return json.dumps(data, allow_nan=False, separators=(",", ":")).encode()


def clip_json(clip: dict) -> bytes:
    """A :meth:`SliderApp.clip` response as :func:`json_bytes` writes it, byte for byte, with its frames
    spliced in: base64 has no character JSON escapes, and the encoder's scan of it was most of the
    encoding's CPU time."""
    head, tail = json_bytes({**clip, "frames": ""}).split(b'"frames":""', 1)
    return b'%s"frames":"%s"%s' % (head, clip["frames"].encode("ascii"), tail)


def json_response(data: dict) -> Response:
    return Response(json_bytes(data), media_type="application/json")


def create_app(synth: Synthesizer, settings: AppSettings) -> FastAPI:
    """The FastAPI application for a synthesizer (wrapped by :func:`asgi_app` to serve). Bodies are parsed
    by :func:`parse_body`, so every malformed one is a 422 with a message."""
    logic = SliderApp(synth, settings)
    app = FastAPI(title="walkvae", docs_url=None, redoc_url=None, openapi_url=None)
    app.state.logic = logic

    @app.get("/")
    def index():
        return FileResponse(STATIC_DIR / "index.html", media_type="text/html")

    @app.get("/api/info")
    def info():
        return json_response(logic.info())

    # One clip costs a few milliseconds of CPU: run it on the event loop rather than hop to a thread
    # (on a small CPU the hop and GIL hand-offs cost more than they overlap). Long BVH exports use threads.
    @app.post("/api/clip")
    async def clip(request: Request):
        return Response(clip_json(logic.clip(parse_body(await request.body(), ClipRequest))),
                        media_type="application/json")

    @app.post("/api/bvh")
    async def bvh(request: Request):
        req = parse_body(await request.body(), BVHRequest)
        text = await asyncio.to_thread(logic.bvh, req)
        return Response(text, media_type="text/plain",
                        headers={"Content-Disposition": 'attachment; filename="walkvae.bvh"'})

    app.mount("/static", StaticFiles(directory=STATIC_DIR, follow_symlink=False), name="static")
    return app


def asgi_app(synth: Synthesizer, settings: AppSettings):
    """The application behind its guards: Host allow-list and security headers, then the body limits;
    ``/api/clip`` by :class:`ClipRoute`."""
    app = create_app(synth, settings)
    limited = BodyLimit(ClipRoute(app, app.state.logic, settings.max_batch), settings.max_body_bytes,
                        settings.body_timeout_s)
    return Guard(limited, settings.allowed_hosts, settings.max_header_bytes)


def with_bind_host(hosts: tuple[str, ...], bind: str) -> tuple[str, ...]:
    """The allowed hosts plus the address the server binds to when that is one address (not 0.0.0.0 or ::)."""
    bind = host_name(f"[{bind}]".encode() if ":" in bind else bind.encode())
    return hosts if bind in ("", "0.0.0.0", "::") or bind in hosts else (*hosts, bind)


def worker_app():
    """The app of one worker process (uvicorn factory, ``--workers`` > 1): built from the JSON spec in
    ``$WALKVAE_APP_WORKER`` (model directory, fps, threads and the ``app``/``synthesis``/``skeleton``
    params), as :func:`walkvae.cli.run_app` wrote it."""
    from walkvae.synthesis.decode import load_synthesizer

    spec = json.loads(os.environ[WORKER_ENV])
    synth = load_synthesizer(spec["model_dir"], fps=spec["fps"], threads=spec["threads"], metrics=spec.get("metrics"))
    prepare_for_serving(synth)
    return asgi_app(synth, AppSettings.from_params(spec["params"]))


def uvicorn_config(app, settings: AppSettings, host: str, port: int, log_level: str = "warning"):
    """uvicorn's config with the limits and timeouts of ``settings`` (``app`` an ASGI app, or the import
    string of :func:`worker_app` for several workers)."""
    import uvicorn

    config = uvicorn.Config(
        app, host=host, port=port, log_level=log_level, http=PROTOCOLS[settings.http], loop=settings.loop,
        factory=isinstance(app, str),
        workers=settings.workers, timeout_keep_alive=settings.keep_alive_s, limit_concurrency=settings.max_connections,
        h11_max_incomplete_event_size=settings.max_header_bytes, server_header=False, proxy_headers=False,
    )
    # read by the guarded protocols of walkvae.app.protocols (pickled to worker processes with the config)
    config.header_timeout_s, config.max_header_bytes = settings.header_timeout_s, settings.max_header_bytes
    return config


def serve(synth: Synthesizer, settings: AppSettings, host: str = "127.0.0.1", port: int = 8765,
          log_level: str = "warning", worker_spec: dict | None = None) -> None:
    """Run the app with uvicorn until interrupted: in this process, or in ``settings.workers`` processes
    that each load the model from ``worker_spec`` (see :func:`worker_app`), each on its own socket of the
    port (:mod:`walkvae.app.workers`: the kernel spreads the connections over them)."""
    import uvicorn

    from walkvae.app.workers import WorkerPool, reuse_port_sockets

    if not (0 < port < 65536) or not math.isfinite(port):
        raise AppConfigError(f"app.port: {port} is not a TCP port")
    if settings.workers == 1:
        prepare_for_serving(synth)
        uvicorn.Server(uvicorn_config(asgi_app(synth, settings), settings, host, port, log_level)).run()
        return
    if worker_spec is None:
        raise AppConfigError("app.workers > 1 needs the model's worker spec (run `walkvae app --workers N`)")
    os.environ[WORKER_ENV] = json.dumps(worker_spec)
    config = uvicorn_config(f"{__name__}:worker_app", settings, host, port, log_level)
    try:
        sockets = reuse_port_sockets(host, port, settings.workers)
    except OSError as err:
        raise AppConfigError(f"app.port: {err.strerror or err}") from None
    try:
        WorkerPool(config, sockets).run()
    finally:
        for sock in sockets:
            sock.close()
