"""CPU time of one ``POST /api/clip`` in the server process, whole and by part, without HTTP or clients.

    .venv/bin/python bench/app_cpu.py [--model models/vae] [--requests 2000] [--rounds 5]

The app (:func:`walkvae.app.server.asgi_app`, the guards included) is driven in process with the requests
``bench/app.py`` sends: random sliders appended after a previous end, one at a time, then from ``--clients``
concurrent clients (whose clips the app decodes in batches, ``app.max_batch``). Then each part of a request is timed
alone on the same inputs: parsing, the decoder network (both leading-leg candidates), the rest of
:func:`walkvae.synthesis.sequence.next_clip` (matching, integration, alignment and blending), the rigid
projection and the response's JSON. Figures are CPU milliseconds per call (``time.process_time``: a busy
machine slows the wall clock, less so this), the least over ``--rounds`` rounds.
What uvicorn and the event loop add is the difference to the server CPU ``bench/app.py`` reports.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import model_dir_or_untrained, project_params  # noqa: E402
from walkvae.app import server  # noqa: E402
from walkvae.app.serving import prepare_for_serving  # noqa: E402
from walkvae.synthesis import sequence  # noqa: E402
from walkvae.synthesis.decode import load_synthesizer  # noqa: E402


def clip_scope(body: bytes) -> dict:
    return {"type": "http", "method": "POST", "path": "/api/clip", "query_string": b"",
            "headers": [(b"host", b"127.0.0.1:8765"), (b"content-type", b"application/json"),
                        (b"content-length", str(len(body)).encode())]}


async def post(app, body: bytes) -> bytes:
    """The response body of one request through the ASGI ``app``."""
    pending, sent = [{"type": "http.request", "body": body, "more_body": False}], []

    async def receive():
        return pending.pop() if pending else {"type": "http.disconnect"}

    async def send(message):
        sent.append(message)

    await app(clip_scope(body), receive, send)
    return b"".join(m.get("body", b"") for m in sent)


def route_of(app) -> server.ClipRoute:
    """The :class:`~walkvae.app.server.ClipRoute` inside ``asgi_app``'s guards."""
    while not isinstance(app, server.ClipRoute):
        app = app.app
    return app


def cpu_ms(run, calls: int) -> float:
    """CPU milliseconds per call of ``run`` (called ``calls`` times after a tenth as many to warm up)."""
    for _ in range(max(calls // 10, 1)):
        run()
    start = time.process_time()
    for _ in range(calls):
        run()
    return (time.process_time() - start) / calls * 1e3


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", help="trained model directory (default: a freshly initialised model)")
    parser.add_argument("--requests", type=int, default=2000, help="calls per figure and round")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--clients", type=int, nargs="+", default=[32, 200],
                        help="concurrent in-process clients of the 'at once' rows (their clips decode in batches "
                             "of up to app.max_batch)")
    args = parser.parse_args(argv)
    params = project_params()
    model_dir, what = model_dir_or_untrained(args.model, params)
    synth = load_synthesizer(model_dir, fps=params["synthesis"]["fps"], threads=params["synthesis"]["torch_threads"])
    prepare_for_serving(synth)
    settings = server.AppSettings.from_params(params)
    app = server.asgi_app(synth, settings)
    logic = server.SliderApp(synth, settings)
    loop = asyncio.new_event_loop()

    first = json.loads(loop.run_until_complete(post(app, json.dumps({"sliders": [0.0] * synth.sliders.n_sliders})
                                                                   .encode())))
    end_pose = server.decode_frames(first["frames"])[-1].astype(float).round(4)
    rng = np.random.default_rng(0)
    limit = min(2.5, settings.slider_range)
    bodies = [json.dumps({"sliders": rng.uniform(-limit, limit, size=synth.sliders.n_sliders).round(3).tolist(),
                          "prev_end": end_pose.tolist()}).encode() for _ in range(args.requests)]
    request = server.parse_body(bodies[0], server.ClipRequest)
    latent = logic.latent_of(request)
    latents = np.stack([z for z, _ in sequence.candidates(synth, latent, settings.match)])
    frames, _ = sequence.next_clip(synth, latent, end_pose, settings.match, settings.blend_frames, False, None)
    response = logic.clip(request)

    async def all_requests():
        for body in bodies:
            await post(app, body)

    async def requests_in_flight(n: int):  # n clients at once, each sending its next request when answered
        await asyncio.gather(*(all_of(bodies[k::n]) for k in range(n)))

    async def all_of(some: list[bytes]):
        for body in some:
            await post(app, body)

    def whole_request() -> None:
        loop.run_until_complete(all_requests())

    parts = {
        "whole request (ASGI app)": (whole_request, 1),
        **{f"whole request, {n} clients at once": ((lambda n=n: loop.run_until_complete(requests_in_flight(n))), 1)
           for n in args.clients},
        "  parse and check the body": (lambda: logic.latent_of(server.parse_body(bodies[0], server.ClipRequest)),
                                       args.requests),
        "  decoder network (candidates)": (lambda: synth.decode_normalised(latents), args.requests),
        "  next_clip, decoder included": (lambda: sequence.next_clip(synth, latent, end_pose, settings.match,
                                                                  settings.blend_frames, False, None), args.requests),
        "  rigid projection (after it)": ((lambda: logic.rigid.project(frames)) if logic.rigid else (lambda: None),
                               args.requests),
        "  response JSON": (lambda: server.clip_json(response), args.requests),
    }
    batcher = route_of(app).batcher
    best, batches = {}, {}
    for name, (run, calls) in parts.items():
        batcher.batch_sizes.clear()
        best[name] = min(cpu_ms(run, calls) for _ in range(args.rounds)) / (args.requests if calls == 1 else 1)
        if batcher.batch_sizes:
            batches[name] = sum(k * v for k, v in batcher.batch_sizes.items()) / sum(batcher.batch_sizes.values())
    print(f"/api/clip CPU per request, in process: {what}; {settings.match} match, rigid bones "
          f"{settings.rigid_bones}; least of {args.rounds} rounds of {args.requests}")
    for name, ms in best.items():
        batch = f"  (decoded in batches of {batches[name]:.1f} requests on average)" if name in batches else ""
        print(f"  {name:34s} {ms:.3f} ms{batch}")
    base = best["whole request (ASGI app)"]
    ratios = [f"{n} at once {best[f'whole request, {n} clients at once'] / base:.2f}" for n in args.clients]
    print(f"  ratio to one at a time: {', '.join(ratios)} (app.max_batch {settings.max_batch})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
