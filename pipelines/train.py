"""DVC stage train: the conv β-VAE → models/vae/ + reports/train_metrics.json (:mod:`walkvae.stages.train`)."""

from __future__ import annotations

from walkvae.config import load_params
from walkvae.errors import run_stage
from walkvae.stages import train


def main() -> int:
    return train.main(load_params())


if __name__ == "__main__":
    run_stage(main)
