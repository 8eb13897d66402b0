"""Latency of decoding one clip (batch 1, CPU): the network alone, the full clip, an appended clip.

    .venv/bin/python bench/decode.py [--model models/vae] [--iters 2000] [--threads 1]

Without ``--model`` a freshly initialised model of the default config (conf/model) is timed: the
network's cost does not depend on its weights. Target: network decode p99 <= 2 ms.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import model_dir_or_untrained, percentiles, project_params  # noqa: E402
from walkvae.synthesis import export, sequence  # noqa: E402
from walkvae.synthesis.decode import load_synthesizer  # noqa: E402


def timed(fn, iters: int, warmup: int) -> tuple[list[float], list[float]]:
    """Wall-clock and this thread's CPU time per call (ms): their gap at p99 is time spent descheduled."""
    for _ in range(warmup):
        fn()
    wall, cpu = [], []
    for _ in range(iters):
        t0, c0 = time.perf_counter(), time.thread_time()
        fn()
        wall.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.thread_time() - c0) * 1e3)
    return wall, cpu


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", help="trained model directory (default: a freshly initialised model)")
    parser.add_argument("--iters", type=int, default=2000)
    parser.add_argument("--warmup", type=int, default=200)
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: synthesis.torch_threads)")
    args = parser.parse_args(argv)
    params = project_params()
    syn = params["synthesis"]
    threads = args.threads if args.threads is not None else int(syn["torch_threads"])
    model_dir, what = model_dir_or_untrained(args.model, params)
    synth = load_synthesizer(model_dir, fps=float(syn["fps"]), threads=threads)
    rng = np.random.default_rng(0)
    zs = torch.as_tensor(rng.normal(size=(64, synth.latent_dim)), dtype=torch.float32)
    sliders = rng.uniform(-2, 2, size=(64, 3))
    end = synth.clip_from_sliders(np.zeros(3))[-1]
    k = iter(range(10**9))

    def network():
        with torch.inference_mode():
            synth.model.decode(zs[next(k) % 64][None])

    def full_clip():
        synth.clip_from_sliders(sliders[next(k) % 64])

    def appended():
        sequence.next_clip(synth, synth.sliders.to_latent(sliders[next(k) % 64]), end, "auto",
                           int(syn["blend_frames"]))

    rigid = export.RigidSkeleton.from_conf(params["skeleton"], syn["export"]["twist_min_sine"])

    def app_request():  # what POST /api/clip computes with the default conf
        sequence.next_clip(synth, synth.sliders.to_latent(sliders[next(k) % 64]), end,
                           str(syn["match_leading_leg"]), int(syn["blend_frames"]), False,
                           rigid if syn["rigid_bones"] else None)

    print(f"decode benchmark: {what}; torch {torch.__version__}, {threads} thread(s), batch 1, CPU; "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at start")
    rows = [
        ("network decode z[1,c] -> x[1,61,66]", network),
        ("full clip sliders -> positions [61,21,3]", full_clip),
        ("appended clip (auto match: 2 decodes, align, blend)", appended),
        ("app request (appended + rigid bones, default conf)", app_request),
    ]
    results = {}
    for name, fn in rows:
        wall, cpu = timed(fn, args.iters, args.warmup)
        stats, cpu_stats = percentiles(wall), percentiles(cpu)
        results[name] = stats
        print(f"  {name:52s} wall p50 {stats['p50']:.3f} ms  p99 {stats['p99']:.3f} ms | "
              f"cpu p50 {cpu_stats['p50']:.3f} ms  p99 {cpu_stats['p99']:.3f} ms")
    p99 = results[rows[0][0]]["p99"]
    print(f"network decode wall p99 {p99:.3f} ms vs target 2 ms: {'met' if p99 <= 2.0 else 'NOT met'} "
          f"(ratio {p99 / 2.0:.2f}; load average now {os.getloadavg()[0]:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
