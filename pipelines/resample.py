"""DVC stage resample: every clip to ``resample.fps`` (:mod:`walkvae.stages.resample`)."""

from __future__ import annotations

from walkvae.config import load_params
from walkvae.errors import run_stage
from walkvae.stages import resample


def main() -> int:
    return resample.main(load_params())


if __name__ == "__main__":
    run_stage(main)
