"""DVC stage synthesize: the synthetic gait data set with its true factors (:mod:`walkvae.stages.synthesize`)."""

from __future__ import annotations

from walkvae.config import load_params
from walkvae.errors import run_stage
from walkvae.stages import synthesize


def main() -> int:
    return synthesize.main(load_params())


if __name__ == "__main__":
    run_stage(main)
