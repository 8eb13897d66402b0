"""Seams of appended clips: the pose jump with and without the leading-leg swap, and the BVH round trip.

    .venv/bin/python bench/seams.py [--model models/vae] [--walks 100] [--clips 4]

For ``--walks`` random slider settings (uniform in ±2, the same setting for every clip of a walk, as
"add frames" does) a walk of ``--clips`` clips is built with each ``synthesis.match_leading_leg`` mode.
Printed per mode: the body-local pose jump at the seams *before* blending (mean per-joint distance between
the previous last pose and the new first pose, cm), the largest joint step across a seam *after*
blending vs the largest step inside the clips, the root step across seams vs inside, and the BVH
export's FK error against the walk's positions (cm), for walks as decoded (bones free) and projected
onto the common skeleton's bone lengths (``synthesis.rigid_bones``, the app's default), with how far the
projection moves the joints. Without ``--model`` a freshly initialised model of
the default config is used (the figures then say nothing about the method, only that the code runs).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import model_dir_or_untrained, project_params  # noqa: E402
from walkvae.synthesis import export, sequence  # noqa: E402
from walkvae.synthesis.decode import load_synthesizer  # noqa: E402


def seam_steps(pos: np.ndarray, clip_frames: int, clips: int) -> tuple[float, float, float, float]:
    """(max joint step across seams, max inside, max root step across seams, max inside) in cm."""
    joint = np.linalg.norm(np.diff(pos, axis=0), axis=-1).max(axis=1)
    root = np.linalg.norm(np.diff(pos[:, 0, [0, 2]], axis=0), axis=-1)
    seams = [(clip_frames - 1) * k - 1 for k in range(1, clips)]
    inside = np.setdiff1d(np.arange(len(joint)), seams)
    return 100 * joint[seams].max(), 100 * joint[inside].max(), 100 * root[seams].max(), 100 * root[inside].max()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", help="trained model directory (default: a freshly initialised model)")
    parser.add_argument("--walks", type=int, default=100)
    parser.add_argument("--clips", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    params = project_params()
    syn = params["synthesis"]
    model_dir, what = model_dir_or_untrained(args.model, params)
    synth = load_synthesizer(model_dir, fps=float(syn["fps"]))
    blend = int(syn["blend_frames"])
    options = export.ExportOptions.from_params(syn["export"])
    settings = np.random.default_rng(args.seed).uniform(-2, 2, size=(args.walks, 3))
    print(f"seam benchmark: {what}; {args.walks} walks x {args.clips} clips, blend {blend} frames")
    rigid = export.RigidSkeleton.from_conf(params["skeleton"], options.twist_min_sine)
    print(f"  {'mode':5s} {'seam jump before blend cm':26s} {'swapped':8s} {'joint step seam/inside':23s} "
          f"{'root step seam/inside':22s} {'BVH FK err free bones':22s} {'rigid: FK err':14s} {'projection moves'}")
    print(f"  {'':5s} {'mean / median / p90':26s} {'':8s} {'max cm':23s} {'max cm':22s} {'mean / max cm':22s} "
          f"{'max cm':14s} {'mean / max cm'}")
    for mode in ("none", "swap", "auto"):
        jumps, swapped, steps, fk_free, fk_rigid, moved = [], [], [], [], [], []
        for s in settings:
            latents = np.tile(synth.sliders.to_latent(s), (args.clips, 1))
            walk = sequence.build_walk(synth, latents, mode, blend)
            jumps += [seam.jump * 100 for seam in walk.seams[1:]]
            swapped += [seam.swapped for seam in walk.seams[1:]]
            steps.append(seam_steps(walk.positions, 61, args.clips))
            motion = export.positions_to_motion(walk.positions, synth.fps, params["skeleton"], options)
            fk_free.append(export.fk_error(motion, walk.positions) * 100)
            if rigid is not None:
                stiff = sequence.build_walk(synth, latents, mode, blend, rigid)
                motion = export.positions_to_motion(stiff.positions, synth.fps, params["skeleton"], options,
                                                    offsets=rigid.offsets)
                fk_rigid.append(export.fk_error(motion, stiff.positions).max() * 100)
                moved.append(np.linalg.norm(rigid.project(walk.positions) - walk.positions, axis=-1) * 100)
        j, st = np.array(jumps), np.array(steps).max(axis=0)
        free = np.concatenate(fk_free)
        moves = np.concatenate(moved) if moved else np.zeros(1)
        rigid_txt = (f"{max(fk_rigid):10.4f}    {moves.mean():5.2f} / {moves.max():5.2f}"
                     if fk_rigid else "  (no skeleton offsets in conf)")
        print(f"  {mode:5s} {j.mean():6.2f} / {np.median(j):5.2f} / {np.percentile(j, 90):5.2f}{'':6s} "
              f"{np.mean(swapped):6.0%}   {st[0]:6.2f} / {st[1]:6.2f}{'':8s} {st[2]:6.2f} / {st[3]:6.2f}{'':7s} "
              f"{free.mean():6.3f} / {free.max():6.3f}{'':6s} {rigid_txt}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
