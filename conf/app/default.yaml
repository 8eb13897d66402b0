# The browser app (`walkvae app --model models/vae`): a local server and one page.
host: 127.0.0.1            # loopback only by default; pass --host 0.0.0.0 to expose it deliberately
# Host headers served (DNS rebinding defence); the --host address is added; "*" allows any (behind a proxy)
allowed_hosts: [localhost, 127.0.0.1, "::1"]
port: 8765
model_dir: ${paths.models}/vae
# An evaluation of the model (the evaluate stage's): when it measured the sliders served, their labels say
# what they do ("turning: +16.2 deg/s per unit, measured (...)"); otherwise the labels the fit gives.
metrics: ${analysis.evaluate.metrics}
max_body_bytes: 262144     # requests larger than this are refused with 413 (240 clips of 20 latents fit)
max_clips: 240             # longest timeline accepted by /api/bvh and the page (4 minutes)
max_export_frames: 14640   # /api/bvh cost bound: clips x frames per clip (240 clips of 61 frames)
max_concurrent_exports: 1  # /api/bvh exports at once per worker; more get 503 (they must not starve /api/clip)
# /api/clip requests waiting at once are decoded together, at most max_batch a decoder call (less CPU per
# clip under load; a lone request is decoded alone); 1: every request alone
max_batch: 32
workers: 1                 # server processes (--workers N), each loads the model and its own socket; 2 on 2 cores
http: httptools            # HTTP parser: httptools (C, 15 % less CPU per request) or h11 (pure Python)
loop: uvloop               # event loop: uvloop (libuv) or asyncio
# uvicorn connection limits: a connection is closed when its request headers take longer than
# header_timeout_s (an idle new connection too) or after keep_alive_s idle; a body slower than body_timeout_s
# gets 408; headers over max_header_bytes get 431 (with http: h11, 400 when they arrive in pieces); beyond
# max_connections open connections, 503.
header_timeout_s: 10.0
body_timeout_s: 20.0
keep_alive_s: 5.0
max_header_bytes: 16384
max_connections: 1000
