"""walkvae's expected errors and the runner of a pipeline stage.

Every error walkvae raises on purpose (a bad config, an unreadable file, a tracking store that does not
answer, a training that went wrong) derives from :class:`WalkvaeError`; each keeps its own name and
module (``walkvae.train.ConfigError``, ``walkvae.motion.bvh.BVHError`` …) and the built-in class it
extended before (``ValueError``, ``RuntimeError``), so existing ``except`` clauses still catch it.
:func:`run_stage` turns one into one line ``<stage>: <message>`` on stderr and exit status 2; anything
else is a bug and keeps its traceback.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

#: Exit status of a stage stopped by an expected error (1 stays "ran, but found nothing to work on").
EXIT_EXPECTED = 2


#: Built-in errors the analysis library code (pca, evaluate) raises for a bad input or config, which those
#: stages report like a :class:`WalkvaeError` (``run_stage(main, also=ANALYSIS_INPUT_ERRORS)``).
ANALYSIS_INPUT_ERRORS = (LookupError, ValueError, RuntimeError)


class WalkvaeError(Exception):
    """An expected error: its message says what is wrong and what to do, no traceback needed."""


def one_line(err: BaseException) -> str:
    """The error's message on one line (whitespace collapsed); its class name when it has none."""
    return " ".join(str(err).split()) or type(err).__name__


def stage_name(main: Callable) -> str:
    """The stage a ``main`` belongs to: its script's file name (``pipelines/train.py`` → ``train``)."""
    code = getattr(main, "__code__", None)  # the file it is defined in, however the script was loaded
    return Path(code.co_filename if code is not None else sys.argv[0]).stem


def run_stage(main: Callable[[], int | None], name: str | None = None,
              also: tuple[type[BaseException], ...] = ()) -> None:
    """Run a stage's ``main()`` and exit with its status. A :class:`WalkvaeError`, a missing input file
    (``FileNotFoundError``) or one of ``also`` (the built-in errors a stage's library code raises for bad
    input) ends it with one line ``<stage>: <message>`` on stderr and exit status 2."""
    try:
        status = main()
    except (WalkvaeError, FileNotFoundError, *also) as err:
        print(f"{name or stage_name(main)}: {one_line(err)}", file=sys.stderr)
        sys.exit(EXIT_EXPECTED)
    sys.exit(status or 0)
