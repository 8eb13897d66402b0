# The browser app (`walkvae app --model models/vae`): a local server and one page.
host: 127.0.0.1            # loopback only by default; pass --host 0.0.0.0 to expose it deliberately
port: 8765
model_dir: ${paths.models}/vae
max_body_bytes: 262144     # requests larger than this are refused with 413 (240 clips of 20 latents fit)
max_clips: 240             # longest timeline accepted by /api/bvh and the page (4 minutes)
