"""The loss-curve figure (the paper's Fig. 3): reconstruction vs regularisation as β rises, and the
foot-skate terms where training had them."""

from __future__ import annotations

from pathlib import Path

FOOT_CURVES = (  # (history key, label, colour, line style) of the foot panel
    ("train/foot", "foot slide vs real (train)", "tab:green", "-"),
    ("val/foot", "foot slide vs real (val)", "tab:green", "--"),
    ("train/prior_foot", "prior samples' stance slide (train)", "tab:purple", "-"),
    ("val/prior_foot", "prior samples' stance slide (val)", "tab:purple", "--"),
)


def plot_loss_curves(history: list[dict], path: str | Path, title: str = "") -> Path:
    """Plot per-epoch ``train/val recon``, ``val kl`` and ``β`` from an :class:`EpochHistory` list to a PNG
    (written atomically, reproducibly: :func:`walkvae.files.save_figure`), with a panel of the foot-skate
    terms (m²/s²) and the prior samples' stance fraction where the history has them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from walkvae.files import save_figure

    ep = [r["epoch"] + 1 for r in history]

    def col(key):
        return [r.get(key, float("nan")) for r in history]

    feet = [c for c in FOOT_CURVES if any(c[0] in r for r in history)]
    rows, ratios = (3, [3, 2, 1]) if feet else (2, [3, 1])
    fig, axes = plt.subplots(rows, 1, figsize=(7, 5.5 + 2.0 * bool(feet)), sharex=True, height_ratios=ratios)
    ax, axb = axes[0], axes[-1]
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
    if feet:
        foot_panel(axes[1], ep, col, feet)
    axb.plot(ep, col("train/beta"), color="k")
    axb.set_ylabel("β")
    axb.set_xlabel("epoch")
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)


def foot_panel(ax, ep: list[int], col, curves: list[tuple]) -> None:
    """The foot-skate terms (log scale) and, where logged, the prior samples' stance fraction (twin axis):
    a term met by standing still shows as that fraction rising towards 1."""
    for key, label, colour, style in curves:
        ax.plot(ep, col(key), color=colour, ls=style, lw=1.4, label=label)
    ax.set_ylabel("foot term (m²/s²)")
    ax.set_yscale("log")
    lines = ax.get_lines()
    contact = col("train/prior_contact")
    if any(v == v for v in contact):  # any logged (not NaN)
        twin = ax.twinx()
        twin.plot(ep, contact, color="0.45", lw=1.0, ls=":", label="prior samples' stance fraction (train)")
        twin.set_ylim(0.0, 1.0)
        twin.set_ylabel("stance fraction", color="0.4")
        lines = lines + twin.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], loc="center right", fontsize=7)
