"""A stick-figure picture of a clip (side and top view over a few frames), to look at the motion."""

from __future__ import annotations

import os

import numpy as np

from walkvae.motion.fk import end_site_positions, motion_fk
from walkvae.motion.skeleton import Motion


def stick_figure(
    motion: Motion, path: str | os.PathLike, frames: int = 8, seconds: float = 1.2, title: str = ""
) -> None:
    """Write a PNG: ``frames`` poses spread over the first ``seconds`` of ``motion``, seen from the side (the
    clip's mean heading to the right) and from above, with the feet's paths over the whole clip."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from walkvae.files import save_figure

    global_rot, pos = motion_fk(motion)
    ends = end_site_positions(motion, global_rot, pos)
    skeleton = motion.skeleton
    count = min(motion.num_frames, int(round(seconds * motion.fps)) + 1)
    chosen = np.linspace(0, count - 1, frames).round().astype(int)
    travel = pos[count - 1, 0] - pos[0, 0]
    angle = np.arctan2(travel[0], travel[2])  # side view: project on the travel direction
    along = np.array([np.sin(angle), 0.0, np.cos(angle)])
    colors = plt.cm.viridis(np.linspace(0, 1, frames))
    fig, (side, top) = plt.subplots(1, 2, figsize=(13, 4.5), gridspec_kw={"width_ratios": [1.3, 1]})
    for c, f in zip(colors, chosen, strict=True):
        for j, p in enumerate(skeleton.parents):
            if p < 0:
                continue
            a, b = pos[f, p], pos[f, j]
            side.plot([a @ along, b @ along], [a[1], b[1]], color=c, lw=1.5)
            top.plot([a[0], b[0]], [a[2], b[2]], color=c, lw=1.0)
        for j, e in ends.items():
            a, b = pos[f, j], e[f]
            side.plot([a @ along, b @ along], [a[1], b[1]], color=c, lw=1.0)
    for name, style in (("LeftFoot", "r-"), ("RightFoot", "b-")):
        track = pos[:, skeleton.index(name)]
        top.plot(track[:, 0], track[:, 2], style, lw=0.6, label=f"{name} path")
    top.plot(pos[:, 0, 0], pos[:, 0, 2], "k--", lw=0.6, label="Hips path")
    side.axhline(0.0, color="0.5", lw=0.8)
    side.set_aspect("equal")
    side.set_xlabel("along travel (m)")
    side.set_ylabel("height (m)")
    side.set_title(f"side view, {frames} frames over {seconds:.1f} s (dark -> light)")
    top.set_aspect("equal")
    top.set_xlabel("x (m, +X = left of +Z)")
    top.set_ylabel("z (m)")
    top.set_title("top view and foot paths over the clip")
    top.legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
