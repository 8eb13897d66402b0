"""DVC stage normalize: mean/std of the train windows → stats + normalised windows (:mod:`walkvae.stages.normalize`)."""

from __future__ import annotations

from walkvae.config import load_params
from walkvae.errors import run_stage
from walkvae.stages import normalize


def main() -> int:
    return normalize.main(load_params())


if __name__ == "__main__":
    run_stage(main)
