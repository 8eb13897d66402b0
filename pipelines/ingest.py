"""DVC stage ingest: every source in ``data.sources`` → clip stores + manifest (:mod:`walkvae.stages.ingest`)."""

from __future__ import annotations

from walkvae.config import load_params
from walkvae.errors import run_stage
from walkvae.stages import ingest


def main() -> int:
    return ingest.main(load_params())


if __name__ == "__main__":
    run_stage(main)
