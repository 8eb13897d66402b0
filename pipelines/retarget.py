"""DVC stage retarget: resampled clips of any rig → the common 21-joint skeleton (:mod:`walkvae.stages.retarget`)."""

from __future__ import annotations

import sys

from walkvae.config import load_params
from walkvae.errors import run_stage
from walkvae.stages import retarget


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    return retarget.main(load_params(*args[:1]))  # optional: another params file (tests)


if __name__ == "__main__":
    run_stage(main, also=(ValueError,))
