"""Figures of the evaluation (matplotlib, Agg): loss curves, slider grids and strips, scatter, heatmaps, a GIF.

Skeletons are drawn from global positions ``[..., 21, 3]`` (metres) in a side view: horizontal = the
forward axis (+Z, bent by ``azim_deg`` towards +X for some depth), vertical = up (+Y). Left limbs are
red, right limbs blue, the trunk grey (the colours of walkvae.motion.stickfig).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from walkvae.files import atomic_path, save_figure  # noqa: E402
from walkvae.motion.stickfig import LEFT_COLOUR, MID_COLOUR, RIGHT_COLOUR

LEFT, RIGHT, TRUNK = LEFT_COLOUR, RIGHT_COLOUR, MID_COLOUR  # one colour convention for every stick figure


def _save(fig, path: str | Path, **kwargs) -> Path:
    return save_figure(fig, path, **kwargs)  # atomic, undated: an unchanged figure keeps its hash


def project(points: np.ndarray, azim_deg: float = 0.0) -> np.ndarray:
    """2-D view ``[..., 2]`` (horizontal, up) of points ``[..., 3]``: forward axis turned by ``azim_deg``."""
    a = np.deg2rad(azim_deg)
    return np.stack([points[..., 2] * np.cos(a) - points[..., 0] * np.sin(a), points[..., 1]], axis=-1)


def bone_colours(names: Sequence[str], parents: Sequence[int]) -> list[str]:
    return [
        LEFT if names[j].startswith("Left") else RIGHT if names[j].startswith("Right") else TRUNK
        for j in range(len(parents))
    ]


def draw_skeleton(
    ax,
    pose: np.ndarray,
    parents: Sequence[int],
    names: Sequence[str],
    azim_deg: float = 0.0,
    alpha: float = 1.0,
    lw: float = 1.6,
) -> None:
    """One pose ``[J, 3]`` as line segments child → parent."""
    p = project(np.asarray(pose), azim_deg)
    colours = bone_colours(names, parents)
    for j, parent in enumerate(parents):
        if parent >= 0:
            ax.plot(p[[parent, j], 0], p[[parent, j], 1], color=colours[j], lw=lw, alpha=alpha, solid_capstyle="round")


def _frame_axes(ax, lim_h, lim_v) -> None:
    ax.set_xlim(*lim_h)
    ax.set_ylim(*lim_v)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.axhline(0.0, color="0.6", lw=0.8)


def _limits(points2d: np.ndarray, pad: float = 0.1) -> tuple[tuple[float, float], tuple[float, float]]:
    flat = points2d.reshape(-1, 2)
    lo, hi = flat.min(axis=0) - pad, flat.max(axis=0) + pad
    lo[1] = min(lo[1], -0.05)
    return (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1]))


def loss_curves(
    curves: Mapping[str, Sequence[float]],
    path: str | Path,
    beta: Sequence[float] | None = None,
    title: str = "Training losses",
) -> Path:
    """Loss curves (one line per key, log y when all positive) and β on a twin axis if given (paper Fig. 3)."""
    if not curves:
        raise ValueError("no loss curves to plot")
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, values in curves.items():
        v = np.asarray(values, dtype=float)
        ax.plot(np.arange(1, len(v) + 1), v, label=name)
    values = np.concatenate([np.asarray(v, dtype=float) for v in curves.values()])
    if np.all(values[np.isfinite(values)] > 0):
        ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss")
    if beta is not None and len(beta):
        twin = ax.twinx()
        twin.plot(np.arange(1, len(beta) + 1), beta, color="0.5", ls="--", label="β")
        twin.set_ylabel("β", color="0.4")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    return _save(fig, path, dpi=110)


def pose_grid(
    poses: np.ndarray,
    values: Sequence[float],
    parents: Sequence[int],
    names: Sequence[str],
    path: str | Path,
    azim_deg: float = 30.0,
    others: str = "the others 0",
) -> Path:
    """First pose of decoded clips over a grid of slider 1 (columns) × slider 2 (rows) (paper Fig. 4), the
    other sliders as ``others`` says.

    ``poses [G2, G1, J, 3]``: row r = slider 2 = ``values[r]``, column c = slider 1 = ``values[c]``.
    """
    g2, g1 = poses.shape[:2]
    lim_h, lim_v = _limits(project(poses, azim_deg))
    fig, axes = plt.subplots(g2, g1, figsize=(1.6 * g1, 2.2 * g2), squeeze=False)
    for r in range(g2):
        for c in range(g1):
            ax = axes[g2 - 1 - r, c]
            draw_skeleton(ax, poses[r, c], parents, names, azim_deg)
            _frame_axes(ax, lim_h, lim_v)
            if r == 0:
                ax.set_xlabel(f"s1 = {values[c]:+.0f}")
            if c == 0:
                ax.set_ylabel(f"s2 = {values[r]:+.0f}")
    fig.suptitle(f"First pose over sliders 1 × 2\n({others}; red = left, blue = right)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path, dpi=100)


def slider_strips(
    clips: np.ndarray,
    values: Sequence[float],
    frames: Sequence[int],
    parents: Sequence[int],
    names: Sequence[str],
    path: str | Path,
    others: str = "the others 0",
) -> Path:
    """Per slider, decoded clips at ``values`` (the other sliders as ``others`` says): side view of
    ``frames`` overlaid, and a top view.

    ``clips [K, V, T, J, 3]`` global positions (each clip from the origin facing +Z).
    """
    k, v = clips.shape[:2]
    frames = [f for f in frames if f < clips.shape[2]]
    side = project(clips[:, :, frames], 0.0)
    lim_h, lim_v = _limits(side)
    feet = [i for i, n in enumerate(names) if n.endswith("Foot")]
    top_pts = clips[..., [0, 2]]
    lo, hi = top_pts.reshape(-1, 2).min(axis=0) - 0.15, top_pts.reshape(-1, 2).max(axis=0) + 0.15
    fig, axes = plt.subplots(2 * k, v, figsize=(2.0 * v, 2.0 * 2 * k), squeeze=False)
    for s in range(k):
        for i in range(v):
            ax = axes[2 * s, i]
            for n, f in enumerate(frames):
                draw_skeleton(
                    ax, clips[s, i, f], parents, names, 0.0, alpha=0.35 + 0.65 * n / max(len(frames) - 1, 1), lw=1.2
                )
            _frame_axes(ax, lim_h, lim_v)
            ax.set_title(f"slider {s + 1} = {values[i]:+.1f}", fontsize=9)
            top = axes[2 * s + 1, i]
            top.plot(clips[s, i, :, 0, 0], clips[s, i, :, 0, 2], color=TRUNK, lw=1.2)
            for foot in feet:
                colour = LEFT if names[foot].startswith("Left") else RIGHT
                top.plot(clips[s, i, :, foot, 0], clips[s, i, :, foot, 2], color=colour, lw=0.9, alpha=0.8)
            top.set_xlim(hi[0], lo[0])  # +X (the character's left) drawn on the left, walking up the page
            top.set_ylim(lo[1], hi[1])
            top.set_aspect("equal")
            top.set_xticks([])
            top.set_yticks([])
            if i == 0:
                axes[2 * s, i].set_ylabel("side view")
                top.set_ylabel("top view")
    fig.suptitle(
        f"Each slider swept, {others}\nside view: frames "
        + ", ".join(map(str, frames))
        + "; top view: root (black) and ankle paths",
        fontsize=10,
    )
    fig.tight_layout()
    return _save(fig, path, dpi=90)


def slider_proxy_scatter(
    values: np.ndarray,
    factors: Mapping[str, np.ndarray],
    path: str | Path,
    rho: Mapping | None = None,
    max_points: int = 3000,
    seed: int = 0,
) -> Path:
    """Slider coordinate of the encoded windows (x, one row per slider) vs each proxy (y, one column each)."""
    names = list(factors)
    k = values.shape[1]
    idx = np.random.default_rng(seed).permutation(len(values))[:max_points]
    fig, axes = plt.subplots(k, len(names), figsize=(2.6 * len(names), 2.4 * k), squeeze=False)
    for s in range(k):
        for j, name in enumerate(names):
            ax = axes[s, j]
            ax.scatter(
                values[idx, s], np.asarray(factors[name])[idx], s=3, alpha=0.35, color="tab:purple", rasterized=True
            )
            r = (rho or {}).get(f"slider_{s + 1}", {}).get(name)
            if r is not None:
                ax.set_title(f"Spearman ρ = {r:+.2f}", fontsize=8)
            ax.set_xlabel(f"slider {s + 1}", fontsize=8)
            ax.set_ylabel(name, fontsize=8)
            ax.tick_params(labelsize=7)
    fig.suptitle("Slider value of the encoded test windows (x) vs their measured gait proxy (y)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path, dpi=90)


def heatmap(
    matrix: np.ndarray,
    path: str | Path,
    row_labels: Sequence[str],
    col_labels: Sequence[str],
    title: str,
    vmin: float = -1.0,
    vmax: float = 1.0,
    annotate: bool = False,
) -> Path:
    """A diverging heatmap of ``matrix [R, C]`` with a colour bar."""
    matrix = np.asarray(matrix, dtype=float)
    r, c = matrix.shape
    fig, ax = plt.subplots(figsize=(1.0 + 0.45 * c + 1.5, 1.0 + 0.4 * r))
    im = ax.imshow(matrix, cmap="RdBu_r", vmin=vmin, vmax=vmax)
    ax.set_xticks(range(c), col_labels, rotation=45, ha="right", fontsize=8)
    ax.set_yticks(range(r), row_labels, fontsize=8)
    if annotate:
        for i in range(r):
            for j in range(c):
                if np.isfinite(matrix[i, j]):
                    ax.text(
                        j,
                        i,
                        f"{matrix[i, j]:+.2f}",
                        ha="center",
                        va="center",
                        fontsize=7,
                        color="white" if abs(matrix[i, j]) > 0.6 * vmax else "black",
                    )
    fig.colorbar(im, ax=ax, shrink=0.8)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, path, dpi=110)


def clip_gif(
    clips: Sequence[np.ndarray],
    labels: Sequence[str],
    parents: Sequence[int],
    names: Sequence[str],
    path: str | Path,
    fps: float = 60.0,
    gif_fps: float = 20.0,
    columns: int = 3,
    azim_deg: float = 20.0,
) -> Path:
    """An animated GIF of several clips ``[T, J, 3]`` side by side (one panel each), played at ``gif_fps``."""
    from PIL import Image

    clips = [np.asarray(c) for c in clips]
    step = max(1, int(round(fps / gif_fps)))
    frames = range(0, min(len(c) for c in clips), step)
    rows = -(-len(clips) // columns)
    proj = [project(c, azim_deg) for c in clips]
    images = []
    for f in frames:
        fig, axes = plt.subplots(rows, columns, figsize=(2.4 * columns, 2.6 * rows), squeeze=False)
        for i, ax in enumerate(axes.flat):
            if i >= len(clips):
                ax.axis("off")
                continue
            lim_h, lim_v = _limits(proj[i])
            draw_skeleton(ax, clips[i][f], parents, names, azim_deg)
            ax.plot(proj[i][: f + 1, 0, 0], np.zeros(f + 1), color="0.5", lw=2)
            _frame_axes(ax, lim_h, lim_v)
            ax.set_title(labels[i], fontsize=9)
        fig.tight_layout()
        fig.canvas.draw()
        images.append(Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()))
        plt.close(fig)
    path = Path(path)
    with atomic_path(path, suffix=".gif") as tmp:
        images[0].save(
            tmp, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / gif_fps * 1), loop=0
        )
    return path


def band_limits(low: np.ndarray, high: np.ndarray, margin: float = 0.25) -> tuple[float, float] | None:
    """y-limits holding a 10–90 % band (``low``, ``high`` per x) with ``margin`` of its height either side;
    None when the band is nowhere finite."""
    finite = np.concatenate([low[np.isfinite(low)], high[np.isfinite(high)]])
    if len(finite) == 0:
        return None
    lo, hi = float(finite.min()), float(finite.max())
    pad = margin * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.05
    return lo - pad, hi + pad


def slider_sweeps(
    sweeps: Mapping[str, Mapping[str, np.ndarray]],
    values: Sequence[float],
    factors: Sequence[str],
    units: Mapping[str, str],
    path: str | Path,
    title: str,
) -> Path:
    """Per swept slider (rows) and factor (columns): the decoded factor against the slider value over the
    random base settings — the median, the 25–75 % and 10–90 % bands, and a few single bases."""
    values = np.asarray(values, dtype=float)
    rows = list(sweeps)
    fig, axes = plt.subplots(len(rows), len(factors), figsize=(3.0 * len(factors), 2.5 * len(rows)), squeeze=False)
    for i, label in enumerate(rows):
        for j, name in enumerate(factors):
            ax = axes[i, j]
            y = np.asarray(sweeps[label][name], dtype=float)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # a value no base setting observes stays NaN
                q = np.nanpercentile(y, [10, 25, 50, 75, 90], axis=0)
            ax.fill_between(values, q[0], q[4], color="tab:purple", alpha=0.15, lw=0)
            ax.fill_between(values, q[1], q[3], color="tab:purple", alpha=0.3, lw=0)
            for row in y[:5]:
                ax.plot(values, row, color="0.4", lw=0.6, alpha=0.6)
            ax.plot(values, q[2], color="tab:purple", lw=2)
            ax.axvline(0.0, color="0.7", lw=0.8)
            limits = band_limits(q[0], q[4])
            if limits is not None:
                ax.set_ylim(*limits)  # one odd decoded clip (a cadence of 30 steps/s) must not flatten the bands
            ax.set_xlabel(label, fontsize=8)
            ax.set_ylabel(f"{name} ({units.get(name, '')})", fontsize=8)
            ax.tick_params(labelsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, path, dpi=90)


def phase_circle(values: np.ndarray, phase: np.ndarray, path: str | Path, title: str) -> Path:
    """Sliders 1 and 2 of the encoded windows, coloured by the stride phase φ at their first frame."""
    values, phase = np.asarray(values, dtype=float), np.asarray(phase, dtype=float)
    fig, ax = plt.subplots(figsize=(5.2, 4.4))
    known = np.isfinite(phase)
    ax.scatter(values[~known, 0], values[~known, 1], s=10, marker="x", color="tab:green", label="φ unknown (< 2 steps)")
    sc = ax.scatter(values[known, 0], values[known, 1], c=phase[known], cmap="twilight", vmin=0, vmax=2 * np.pi, s=8)
    fig.colorbar(sc, ax=ax, label="stride phase φ (rad, 0 = left heel strike)")
    ax.axhline(0, color="0.7", lw=0.8)
    ax.axvline(0, color="0.7", lw=0.8)
    ax.set_xlabel("slider 1")
    ax.set_ylabel("slider 2")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return _save(fig, path, dpi=90)
