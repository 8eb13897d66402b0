"""The loss-curve figure (the paper's Fig. 3): reconstruction vs regularisation as β rises."""

from __future__ import annotations

from pathlib import Path


def plot_loss_curves(history: list[dict], path: str | Path, title: str = "") -> Path:
    """Plot per-epoch ``train/val recon``, ``val kl`` and ``β`` from an :class:`EpochHistory` list to a PNG
    (written atomically, reproducibly: :func:`walkvae.files.save_figure`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from walkvae.files import save_figure

    ep = [r["epoch"] + 1 for r in history]

    def col(key):
        return [r.get(key, float("nan")) for r in history]

    fig, (ax, axb) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True, height_ratios=[3, 1])
    ax.plot(ep, col("train/recon"), color="tab:blue", lw=1.2, label="reconstruction (train)")
    ax.plot(ep, col("val/recon"), color="tab:blue", lw=1.8, ls="--", label="reconstruction (val)")
    ax.set_ylabel("reconstruction MSE (normalised)")
    ax.set_yscale("log")
    ax2 = ax.twinx()
    ax2.plot(ep, col("train/kl"), color="tab:red", lw=1.2, label="KL (train)")
    ax2.plot(ep, col("val/kl"), color="tab:red", lw=1.8, ls="--", label="KL (val)")
    ax2.set_ylabel("KL per clip (nats)", color="tab:red")
    ax2.set_yscale("log")
    lines = ax.get_lines() + ax2.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], loc="upper right", fontsize=8)
    ax.set_title(title or "reconstruction vs regularisation as β rises")
    axb.plot(ep, col("train/beta"), color="k")
    axb.set_ylabel("β")
    axb.set_xlabel("epoch")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)
