"""DVC stage features: retargeted clips → body-local windows, gait factors, splits (:mod:`walkvae.stages.features`)."""

from __future__ import annotations

from walkvae.config import load_params
from walkvae.errors import run_stage
from walkvae.stages import features


def main() -> int:
    return features.main(load_params())


if __name__ == "__main__":
    run_stage(main)
