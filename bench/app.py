"""The app under load: slider change -> new pose drawn in headless Chromium, and many concurrent clients.

    .venv/bin/python bench/app.py [--model models/vae] [--moves 200] [--clients 200] [--duration 60] [--workers 1 2]
                                  [--http httptools h11]

1. Browser: Debian's Chromium (Playwright) opens the page, pauses playback, then a script in the page
   moves a main slider ``--moves`` times, each move once the previous pose is on screen; the page times
   each from the slider's ``input`` event to the new pose drawn on the canvas (and to the next animation
   frame, when the browser composites it), split into request (fetch + server + parse) and draw.
   Target p95 <= 50 ms.
2. Load: ``--clients`` concurrent clients (one keep-alive connection each, a minimal asyncio HTTP/1.1
   client) POST /api/clip (random sliders, appended after a previous end, the app's usual request) back
   to back for ``--duration`` seconds on 127.0.0.1: requests/s, latency percentiles, errors (target 0).
   Each request times out after 30 s; the run stops by itself. The load runs once per ``--workers`` count
   (default 1 and 2 server processes; ``--http``: and once per HTTP parser), so their figures compare in one
   run; it starts once every worker listens. Target: 0 errors, p99 <= 300 ms.
   Also the CPU time per request of the server (its processes) and of the load clients: on a busy machine
   latency measures the machine, CPU per request measures the server.

The server is ``walkvae app`` in its own process; without ``--model`` it serves a freshly initialised
model of the default config. The clients share this machine's cores with the server.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import free_port, model_dir_or_untrained, percentiles, project_params, start_server, stop_server  # noqa: E402
from walkvae.app.server import decode_frames  # noqa: E402

# Moves slider 1 to each value in turn, the next one 10 ms after the previous pose reached the screen: the
# moves come from inside the page, so Playwright's own round trips to the page are not in the figures.
MOVE_SLIDER = """async (values) => {
  const W = window.walkvae, slider = document.getElementById('slider-0');
  const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));
  for (const v of values) {
    const n = W.frameLatencies.length;
    slider.value = v;
    slider.dispatchEvent(new Event('input', { bubbles: true }));
    for (let t = 0; W.frameLatencies.length === n; t++) {
      if (t > 30000) throw new Error('no pose drawn within 30 s');
      await sleep(1);
    }
    await sleep(10);
  }
}"""

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]


def browser_latency(url: str, moves: int, chromium: str) -> tuple[dict, dict]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, headless=True, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1280, "height": 760})
        page.goto(url)
        page.wait_for_function("() => window.walkvae && window.walkvae.ready", timeout=60000)
        page.click("#play")
        values = np.random.default_rng(1).uniform(-2.5, 2.5, size=moves).round(2).tolist()
        page.evaluate(MOVE_SLIDER, values)
        drawn = page.evaluate("window.walkvae.latencies")
        frames = page.evaluate("window.walkvae.frameLatencies")
        errors = page.evaluate("window.walkvae.errors")
        parts = page.evaluate("window.walkvae.breakdown")
        browser.close()
    if errors:
        print(f"  page reported {errors} failed request(s)")
    for key in ("queued", "request", "server", "draw"):
        st = percentiles([p[key] for p in parts])
        print(f"    of which {key:8s} p50 {st['p50']:.1f} ms  p95 {st['p95']:.1f} ms")
    return percentiles(drawn), percentiles(frames)


async def post_json(reader: asyncio.StreamReader, writer: asyncio.StreamWriter, host: str, path: str,
                    body: bytes) -> tuple[int, bytes]:
    """One HTTP/1.1 keep-alive POST on an open connection: ``(status, body)``.

    A minimal client on purpose: the load generator shares the machine with the server, and a full HTTP
    client library costs more CPU per request than the server does, so it would measure itself.
    """
    writer.write(b"POST %s HTTP/1.1\r\nHost: %s\r\nContent-Type: application/json\r\nContent-Length: %d\r\n\r\n%s"
                 % (path.encode(), host.encode(), len(body), body))
    await writer.drain()
    head = await reader.readuntil(b"\r\n\r\n")
    status = int(head.split(b" ", 2)[1])
    lines = head.lower().split(b"\r\n")
    length = next(int(line.split(b":", 1)[1]) for line in lines if line.startswith(b"content-length:"))
    return status, await reader.readexactly(length)


async def load_run(url: str, clients: int, duration: float, end_pose: list, n_sliders: int, limit: float) -> dict:
    host, port = url.removeprefix("http://").split(":")
    latencies, errors, kinds = [], 0, {}
    stop_at = time.monotonic() + duration

    def failed(kind: str) -> None:
        nonlocal errors
        errors += 1
        kinds[kind] = kinds.get(kind, 0) + 1

    async def client(seed: int):
        rng = np.random.default_rng(seed)
        conn = None
        while time.monotonic() < stop_at:
            body = json.dumps({"sliders": rng.uniform(-limit, limit, size=n_sliders).round(3).tolist(),
                               "prev_end": end_pose}).encode()
            t0 = time.perf_counter()
            try:
                if conn is None:
                    conn = await asyncio.wait_for(asyncio.open_connection(host, int(port)), timeout=30)
                status, payload = await asyncio.wait_for(post_json(*conn, f"{host}:{port}", "/api/clip", body), 30)
                if status == 200 and b'"num_frames"' in payload:
                    latencies.append((time.perf_counter() - t0) * 1e3)
                else:
                    failed(f"HTTP {status}")
            except (TimeoutError, OSError, asyncio.IncompleteReadError, ValueError) as err:
                failed(type(err).__name__)
                if conn is not None:
                    conn[1].close()
                conn = None
        if conn is not None:
            conn[1].close()

    t0 = time.monotonic()
    await asyncio.wait_for(asyncio.gather(*(client(i) for i in range(clients))), timeout=duration + 60)
    elapsed = time.monotonic() - t0
    return {"requests": len(latencies), "errors": errors, "error_kinds": kinds, "elapsed": elapsed,
            "rps": len(latencies) / elapsed, **(percentiles(latencies) if latencies else {})}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", help="trained model directory (default: a freshly initialised model)")
    parser.add_argument("--moves", type=int, default=200, help="slider moves timed in the browser")
    parser.add_argument("--clients", type=int, default=200)
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of load")
    parser.add_argument("--chromium", default=os.environ.get("WALKVAE_CHROMIUM", "/usr/bin/chromium"))
    parser.add_argument("--skip-browser", action="store_true")
    parser.add_argument("--skip-load", action="store_true")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2],
                        help="server processes; the load runs once per count (the browser on the first)")
    parser.add_argument("--http", nargs="+", default=[None],
                        help="HTTP parsers (httptools, h11) to compare; the load runs once per parser and count "
                             "(default: app.http)")
    args = parser.parse_args(argv)
    params = project_params()
    model_dir, what = model_dir_or_untrained(args.model, params)
    print(f"app benchmark: {what}; server `walkvae app`; {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f} at start")
    p99 = {}
    servers = [(workers, http) for http in args.http for workers in args.workers]
    for k, (workers, http) in enumerate(servers):
        p99[server_name(workers, http)] = run_server(model_dir, workers, http, args,
                                                     browser=k == 0 and not args.skip_browser)
    if len(p99) > 1 and all(p99.values()):
        base = next(iter(p99))
        print(f"load p99 relative to {base}: " + ", ".join(f"{name} {p / p99[base]:.2f}" for name, p in p99.items()
                                                          if name != base))
    print(f"load average at end {os.getloadavg()[0]:.2f}")
    return 0


def server_cpu_seconds(proc) -> float:
    """User + system CPU seconds of the server process and its workers so far (a figure that does not
    depend on how busy the rest of the machine is)."""
    import psutil

    server = psutil.Process(proc.pid)
    total = 0.0
    for p in [server, *server.children(recursive=True)]:
        try:
            times = p.cpu_times()
        except psutil.NoSuchProcess:
            continue
        total += times.user + times.system
    return total


def server_name(workers: int, http: str | None) -> str:
    return f"{workers} worker(s)" + (f", {http}" if http else "")


def run_server(model_dir, workers: int, http: str | None, args, browser: bool) -> float | None:
    """One server of ``workers`` processes (``http``: its parser, ``None`` for app.http): the browser latency
    (if asked) and the load; returns the load p99."""
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    print(f"{server_name(workers, http)} on {url}:")
    proc = start_server(model_dir, port, workers=workers, extra_args=("--http", http) if http else ())
    p99 = None
    try:
        if browser:
            drawn, frame = browser_latency(url + "/", args.moves, args.chromium)
            for name, st in (("pose drawn", drawn), ("next frame", frame)):
                print(f"  slider -> {name} ({st['n']} moves): p50 {st['p50']:.1f} ms  p95 {st['p95']:.1f} ms  "
                      f"p99 {st['p99']:.1f} ms")
            print(f"  target p95 <= 50 ms: {'met' if drawn['p95'] <= 50 else 'NOT met'} (drawn, ratio "
                  f"{drawn['p95'] / 50:.2f}); next frame ratio {frame['p95'] / 50:.2f}")
        if not args.skip_load:
            import httpx

            with httpx.Client(base_url=url, trust_env=False, timeout=30) as http:
                info = http.get("/api/info").json()  # as many sliders as the model has (3 PCA, 5 regression)
                n_sliders, limit = int(info["num_sliders"]), min(2.5, float(info["slider_range"]))
                first = http.post("/api/clip", json={"sliders": [0.0] * n_sliders}).json()
            end = decode_frames(first["frames"])[-1].astype(float).round(4).tolist()
            server_cpu, client_cpu = server_cpu_seconds(proc), time.process_time()
            stats = asyncio.run(load_run(url, args.clients, args.duration, end, n_sliders, limit))
            server_cpu, client_cpu = server_cpu_seconds(proc) - server_cpu, time.process_time() - client_cpu
            lat = (f"p50 {stats['p50']:.0f} ms  p95 {stats['p95']:.0f} ms  p99 {stats['p99']:.0f} ms"
                   if stats["requests"] else "no successful request")
            print(f"  load: {args.clients} clients x {stats['elapsed']:.1f} s: {stats['requests']} requests, "
                  f"{stats['rps']:.1f} requests/s, {lat}, errors {stats['errors']} {stats['error_kinds'] or ''}")
            if stats["requests"]:
                print(f"  CPU per request: server {1e3 * server_cpu / stats['requests']:.2f} ms, load clients "
                      f"{1e3 * client_cpu / stats['requests']:.2f} ms (a core serves at most 1000 / (their sum) "
                      f"requests/s; {args.clients} clients wait about {args.clients} / (requests/s) each)")
            print(f"  errors target 0: {'met' if stats['errors'] == 0 else 'NOT met'}; p99 target <= 300 ms: "
                  f"{'met' if stats['requests'] and stats['p99'] <= 300 else 'NOT met'}")
            p99 = stats["p99"] if stats["requests"] else None
    finally:
        stop_server(proc)
    return p99


if __name__ == "__main__":
    sys.exit(main())
