"""The slider app: a local FastAPI server and one static page (``static/``).

Routes (all JSON in and out unless said otherwise; bad requests get 422 with a message, bodies over
``app.max_body_bytes`` get 413):

``GET  /``            the page (``static/index.html``); ``GET /static/<file>`` its assets, nothing else.
``GET  /api/info``    sizes, ranges, fps, joint names and parents, the slider basis (for the page).
``POST /api/clip``    one clip to append: ``{"sliders": [3]}`` or ``{"latents": [c]}`` (finite, within
                      ``±synthesis.slider_range`` / ``±synthesis.latent_range``), optionally ``"prev_end"``
                      (the previous clip's last frame, ``[21][3]`` metres, finite, ``|x| <= 1e4``),
                      ``"prev_swapped"`` and ``"match"`` (auto | swap | none). Returns ``frames``: the
                      positions ``[num_frames, 21, 3]`` in metres as base64 of little-endian float32
                      (``frames_encoding``; 20x cheaper than a JSON list), the ``latent``/``sliders``
                      decoded, the requested ones, ``swapped`` and ``seam_jump_cm``.
``POST /api/bvh``     ``{"clips": [{"sliders"|"latents"}, ...], "match"}`` (at most ``app.max_clips``):
                      the same walk rebuilt and exported as BVH (``text/plain`` attachment).

The server is stateless: the page keeps the walk, so any number of tabs can use one server.
"""

from __future__ import annotations

import base64
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fastapi import FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, ConfigDict

from walkvae.synthesis import body, export, sequence
from walkvae.synthesis.decode import Synthesizer

STATIC_DIR = Path(__file__).resolve().parent / "static"
FRAMES_ENCODING = "float32-le-base64"
MAX_COORD = 1e4  # metres: a previous end further than 10 km from the origin is refused


@dataclass(frozen=True)
class AppSettings:
    """``app`` and ``synthesis`` params the server needs (conf/app/default.yaml, conf/synthesis/default.yaml)."""

    slider_range: float = 3.0
    latent_range: float = 4.0
    blend_frames: int = 12
    match: str = "auto"
    rigid_bones: bool = True
    max_body_bytes: int = 262144
    max_clips: int = 240
    export: export.ExportOptions = export.ExportOptions()
    skeleton: dict | None = None

    @classmethod
    def from_params(cls, params: dict) -> AppSettings:
        syn, app = params.get("synthesis") or {}, params.get("app") or {}
        return cls(
            slider_range=float(syn.get("slider_range", 3.0)),
            latent_range=float(syn.get("latent_range", 4.0)),
            blend_frames=int(syn.get("blend_frames", 12)),
            match=str(syn.get("match_leading_leg", "auto")),
            rigid_bones=bool(syn.get("rigid_bones", True)),
            max_body_bytes=int(app.get("max_body_bytes", 262144)),
            max_clips=int(app.get("max_clips", 240)),
            export=export.ExportOptions.from_params(syn.get("export") or {}),
            skeleton=params.get("skeleton") or None,
        )


class ClipSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    sliders: list[float] | None = None
    latents: list[float] | None = None


class ClipRequest(ClipSpec):
    prev_end: list[list[float]] | None = None
    prev_swapped: bool = False
    match: str | None = None


class BVHRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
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
        raise refuse(f"{name}[{int(bad[0])}] = {array[bad[0]]!r} is not a finite number in [-{bound:g}, {bound:g}]")
    return array


class SliderApp:
    """The request logic, independent of HTTP: validation and synthesis for one :class:`Synthesizer`."""

    def __init__(self, synth: Synthesizer, settings: AppSettings):
        if settings.match not in sequence.MATCH_MODES:
            raise ValueError(f"synthesis.match_leading_leg: {settings.match!r} not in {sequence.MATCH_MODES}")
        self.synth, self.settings = synth, settings
        self.rigid = (export.RigidSkeleton.from_conf(settings.skeleton, settings.export.twist_min_sine)
                      if settings.rigid_bones else None)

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
        }

    def clip(self, req: ClipRequest) -> dict:
        latent = self.latent_of(req)
        end = None
        if req.prev_end is not None:
            if len(req.prev_end) != len(body.COMMON21) or any(len(p) != 3 for p in req.prev_end):
                raise refuse(f"prev_end: expected [{len(body.COMMON21)}][3] joint positions")
            end = check_vector("prev_end", [v for p in req.prev_end for v in p], 3 * len(body.COMMON21), MAX_COORD)
            end = end.reshape(-1, 3)
        frames, seam = sequence.next_clip(self.synth, latent, end, self.match_of(req.match),
                                          self.settings.blend_frames, req.prev_swapped, self.rigid)
        return {
            "num_frames": len(frames),
            "frames": encode_frames(frames),
            "frames_encoding": FRAMES_ENCODING,
            "latent": seam.latent.tolist(),
            "sliders": self.synth.sliders.from_latent(seam.latent).tolist(),
            "requested_latent": latent.tolist(),
            "requested_sliders": self.synth.sliders.from_latent(latent).tolist(),
            "swapped": seam.swapped,
            "seam_jump_cm": 100.0 * seam.jump,
        }

    def walk(self, req: BVHRequest) -> sequence.Walk:
        if not 1 <= len(req.clips) <= self.settings.max_clips:
            raise refuse(f"clips: expected 1 to {self.settings.max_clips} clips, got {len(req.clips)}")
        latents = np.stack([self.latent_of(c) for c in req.clips])
        return sequence.build_walk(self.synth, latents, self.match_of(req.match), self.settings.blend_frames,
                                   self.rigid)

    def bvh(self, req: BVHRequest) -> str:
        offsets = self.rigid.offsets if self.rigid is not None else None
        return export.bvh_text(self.walk(req).positions, self.synth.fps, self.settings.skeleton,
                               self.settings.export, offsets)


class BodyLimit:
    """ASGI middleware: 413 for request bodies over ``limit`` bytes (declared or streamed)."""

    def __init__(self, app, limit: int):
        self.app, self.limit = app, limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        declared = dict(scope.get("headers") or []).get(b"content-length")
        if declared is not None and (not declared.isdigit() or int(declared) > self.limit):
            return await self.too_large(send)
        # Read the whole (bounded) body first: the framework turns errors raised while it reads into 400s.
        chunks, seen, more = [], 0, True
        while more:
            message = await receive()
            if message["type"] != "http.request":
                return await self.app(scope, _replay([message]), send)
            chunks.append(message.get("body", b""))
            seen += len(chunks[-1])
            if seen > self.limit:
                return await self.too_large(send)
            more = message.get("more_body", False)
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
        body_bytes = json.dumps({"detail": f"request body larger than {self.limit} bytes"}).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(body_bytes)).encode())]})
        await send({"type": "http.response.body", "body": body_bytes})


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


def json_response(data: dict) -> Response:
    return Response(json.dumps(data, allow_nan=False, separators=(",", ":")), media_type="application/json")


def create_app(synth: Synthesizer, settings: AppSettings | None = None) -> FastAPI:
    """The FastAPI application for a synthesizer (wrap it with :class:`BodyLimit` to serve: see :func:`serve`)."""
    logic = SliderApp(synth, settings or AppSettings())
    app = FastAPI(title="walkvae", docs_url=None, redoc_url=None, openapi_url=None)
    app.state.logic = logic

    @app.exception_handler(RequestValidationError)
    async def invalid(_request: Request, err: RequestValidationError):
        first = err.errors()[0] if err.errors() else {}
        where = ".".join(str(p) for p in first.get("loc", ()) if p != "body")
        return JSONResponse({"detail": f"{where or 'body'}: {first.get('msg', 'invalid request')}"}, status_code=422)

    @app.get("/")
    def index():
        return FileResponse(STATIC_DIR / "index.html", media_type="text/html")

    @app.get("/api/info")
    def info():
        return json_response(logic.info())

    # One clip costs a few milliseconds of CPU: run it on the event loop rather than hop to a thread
    # (on a small CPU the hop and GIL hand-offs cost more than they overlap). Long BVH exports use threads.
    @app.post("/api/clip")
    async def clip(req: ClipRequest):
        return json_response(logic.clip(req))

    @app.post("/api/bvh")
    def bvh(req: BVHRequest):
        return Response(logic.bvh(req), media_type="text/plain",
                        headers={"Content-Disposition": 'attachment; filename="walkvae.bvh"'})

    app.mount("/static", StaticFiles(directory=STATIC_DIR, follow_symlink=False), name="static")
    return app


def asgi_app(synth: Synthesizer, settings: AppSettings | None = None):
    """The application with the body-size limit in front of it."""
    settings = settings or AppSettings()
    return BodyLimit(create_app(synth, settings), settings.max_body_bytes)


def serve(synth: Synthesizer, settings: AppSettings, host: str = "127.0.0.1", port: int = 8765,
          log_level: str = "warning") -> None:
    """Run the app with uvicorn until interrupted."""
    import uvicorn

    if not (0 < port < 65536) or not math.isfinite(port):
        raise ValueError(f"app.port: {port} is not a TCP port")
    uvicorn.run(asgi_app(synth, settings), host=host, port=port, log_level=log_level)
