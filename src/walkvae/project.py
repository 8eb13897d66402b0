"""Where the project is: the folder whose ``conf/`` and ``params.yaml`` the code reads.

A leaf module (it imports nothing of walkvae), so that :mod:`walkvae.config` and the pure packages'
readers of ``conf/`` (:mod:`walkvae.common_skeleton`) locate the project the same way.

The project root is ``$WALKVAE_PROJECT_ROOT`` when set (a copy of the project run with this installation, as
the end-to-end tests do), else the current directory when it is a walkvae project (DVC runs every stage
there, also in the temporary copy of a ``dvc exp run --temp`` or a queued experiment, whose params.yaml is
the experiment's), else the checkout this package lives in.
"""

from __future__ import annotations

import os
from pathlib import Path


def project_root() -> Path:
    if os.environ.get("WALKVAE_PROJECT_ROOT"):
        return Path(os.environ["WALKVAE_PROJECT_ROOT"]).resolve()
    cwd = Path.cwd()
    if (cwd / "dvc.yaml").is_file() and (cwd / "conf" / "config.yaml").is_file():
        return cwd.resolve()
    return Path(__file__).resolve().parents[2]
