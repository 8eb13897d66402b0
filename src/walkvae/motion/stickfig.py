"""Stick-figure plots of motions on one skeleton (matplotlib, headless)."""

from __future__ import annotations

import numpy as np

LEFT_COLOUR, RIGHT_COLOUR, MID_COLOUR = "tab:red", "tab:blue", "0.25"


def _colour(name: str) -> str:
    return LEFT_COLOUR if name.startswith("Left") else RIGHT_COLOUR if name.startswith("Right") else MID_COLOUR


def draw_frames(ax, positions: np.ndarray, names, parents, frames, axes=(2, 1), alpha_min: float = 0.35) -> None:
    """Draw the skeleton ``positions [F, J, 3]`` at ``frames`` on ``ax`` projected onto ``axes``
    (indices into xyz: ``(2, 1)`` = side view z→y, ``(0, 2)`` = top view x→z); later frames darker."""
    frames = list(frames)
    for k, f in enumerate(frames):
        alpha = alpha_min + (1 - alpha_min) * k / max(len(frames) - 1, 1)
        p = positions[f]
        for j, parent in enumerate(parents):
            if parent < 0:
                continue
            ax.plot(p[[parent, j], axes[0]], p[[parent, j], axes[1]], color=_colour(names[j]), alpha=alpha, lw=1.6)
        ax.plot(p[0, axes[0]], p[0, axes[1]], "o", color=MID_COLOUR, ms=2.5, alpha=alpha)


def retarget_figure(
    panels: list[tuple[str, np.ndarray, float]], names, parents, num_frames: int, seconds: float, path
) -> None:
    """One column per ``(title, positions [F, 21, 3], fps)``: side view (forward z vs up y) on top, top
    view (x vs forward z) below, ``num_frames`` stick figures over the first ``seconds``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from walkvae.files import save_figure

    fig, axes = plt.subplots(
        2, len(panels), figsize=(5.5 * len(panels), 8), squeeze=False, gridspec_kw={"height_ratios": [1.3, 1]}
    )
    for col, (title, pos, fps) in enumerate(panels):
        last = min(len(pos) - 1, int(round(seconds * fps)))
        frames = np.linspace(0, last, num_frames).round().astype(int)
        side, top = axes[0, col], axes[1, col]
        draw_frames(side, pos, names, parents, frames, axes=(2, 1))
        side.axhline(0.0, color="0.6", lw=0.8)
        side.set(title=f"{title}\nside view", xlabel="z (m, forward)", ylabel="y (m, up)")
        draw_frames(top, pos, names, parents, frames, axes=(0, 2))
        top.plot(pos[: last + 1, 0, 0], pos[: last + 1, 0, 2], color="0.5", lw=0.8, ls="--", label="root path")
        top.set(title="top view (left side red, right blue)", xlabel="x (m, character's left at start)", ylabel="z (m)")
        top.legend(loc="lower right", fontsize=8)
        for ax in (side, top):
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(True, lw=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
