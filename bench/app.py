"""The app under load: slider change -> new pose drawn in headless Chromium, and many concurrent clients.

    .venv/bin/python bench/app.py [--model models/vae] [--moves 200] [--clients 200] [--duration 60]

1. Browser: Debian's Chromium (Playwright) opens the page, pauses playback, then moves a main slider
   ``--moves`` times; the page times each move from the slider's ``input`` event to the new pose drawn
   on the canvas (and to the next animation frame, when the browser composites it). Target p95 <= 50 ms.
2. Load: ``--clients`` concurrent clients POST /api/clip (random sliders, appended after a previous end,
   the app's usual request) back to back for ``--duration`` seconds on 127.0.0.1: requests/s, latency
   percentiles, errors (target 0). Each request times out after 30 s; the run stops by itself.

The server is ``walkvae app`` in its own process; without ``--model`` it serves a freshly initialised
model of the default config. The clients share this machine's cores with the server.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import free_port, model_dir_or_untrained, percentiles, project_params, start_server, stop_server  # noqa: E402
from walkvae.app.server import decode_frames  # noqa: E402

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]


def browser_latency(url: str, moves: int, chromium: str) -> tuple[dict, dict]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, headless=True, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1280, "height": 760})
        page.goto(url)
        page.wait_for_function("window.walkvae && window.walkvae.ready", timeout=60000)
        page.click("#play")
        rng = np.random.default_rng(1)
        for i in range(moves):
            value = float(rng.uniform(-2.5, 2.5))
            page.evaluate("([v]) => { const s = document.getElementById('slider-0'); s.value = v;"
                          " s.dispatchEvent(new Event('input', {bubbles: true})); }", [value])
            page.wait_for_function(f"window.walkvae.frameLatencies.length > {i}", timeout=30000)
        drawn = page.evaluate("window.walkvae.latencies")
        frames = page.evaluate("window.walkvae.frameLatencies")
        errors = page.evaluate("window.walkvae.errors")
        browser.close()
    if errors:
        print(f"  page reported {errors} failed request(s)")
    return percentiles(drawn), percentiles(frames)


async def load_run(url: str, clients: int, duration: float, end_pose: list) -> dict:
    import httpx

    latencies, errors, kinds = [], 0, {}
    stop_at = time.monotonic() + duration
    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    async with httpx.AsyncClient(base_url=url, limits=limits, timeout=30.0, trust_env=False) as http:

        async def client(seed: int):
            nonlocal errors
            rng = np.random.default_rng(seed)
            while time.monotonic() < stop_at:
                payload = {"sliders": rng.uniform(-2.5, 2.5, size=3).round(3).tolist(), "prev_end": end_pose}
                t0 = time.perf_counter()
                try:
                    res = await http.post("/api/clip", json=payload)
                    ok = res.status_code == 200 and res.json()["num_frames"] > 0
                    if not ok:
                        kinds[res.status_code] = kinds.get(res.status_code, 0) + 1
                except (httpx.HTTPError, ValueError) as err:
                    ok = False
                    kinds[type(err).__name__] = kinds.get(type(err).__name__, 0) + 1
                if ok:
                    latencies.append((time.perf_counter() - t0) * 1e3)
                else:
                    errors += 1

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
    args = parser.parse_args(argv)
    params = project_params()
    model_dir, what = model_dir_or_untrained(args.model, params)
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    print(f"app benchmark: {what}; server `walkvae app` on {url}; {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f} at start")
    proc = start_server(model_dir, port)
    try:
        if not args.skip_browser:
            drawn, frame = browser_latency(url + "/", args.moves, args.chromium)
            for name, st in (("pose drawn", drawn), ("next frame", frame)):
                print(f"  slider -> {name} ({st['n']} moves): p50 {st['p50']:.1f} ms  p95 {st['p95']:.1f} ms  "
                      f"p99 {st['p99']:.1f} ms")
            print(f"  target p95 <= 50 ms: {'met' if drawn['p95'] <= 50 else 'NOT met'} (drawn, ratio "
                  f"{drawn['p95'] / 50:.2f}); next frame ratio {frame['p95'] / 50:.2f}")
        if not args.skip_load:
            import httpx

            with httpx.Client(base_url=url, trust_env=False, timeout=30) as http:
                first = http.post("/api/clip", json={"sliders": [0, 0, 0]}).json()
            end = decode_frames(first["frames"])[-1].astype(float).round(4).tolist()
            stats = asyncio.run(load_run(url, args.clients, args.duration, end))
            lat = (f"p50 {stats['p50']:.0f} ms  p95 {stats['p95']:.0f} ms  p99 {stats['p99']:.0f} ms"
                   if stats["requests"] else "no successful request")
            print(f"  load: {args.clients} clients x {stats['elapsed']:.1f} s: {stats['requests']} requests, "
                  f"{stats['rps']:.1f} requests/s, {lat}, errors {stats['errors']} {stats['error_kinds'] or ''}")
            print(f"  errors target 0: {'met' if stats['errors'] == 0 else 'NOT met'}")
    finally:
        stop_server(proc)
    print(f"load average at end {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
