"""The common 21-joint skeleton: its one home is the project's ``conf/skeleton/common21.yaml``.

Every rig is retargeted onto it, and the features lay its joints out in its order (channels ``3j .. 3j+2``
are joint ``j``: :mod:`walkvae.features.local_frame`). :func:`common_skeleton` reads that file once
(through :func:`walkvae.motion.skeleton.skeleton_from_config`, the one parser of the section) from the
project :func:`walkvae.project.project_root` finds, the same project whose ``conf/`` :mod:`walkvae.config`
composes; nothing is read at import. Its arrays are read-only: every caller shares the one skeleton.

A stage that also gets the ``skeleton`` section from ``params.yaml`` (where ``dvc exp run -S`` could set
it apart from ``conf/``) checks that it is this skeleton: :func:`require_common`.

A small module: it imports only :mod:`walkvae.project` and :mod:`walkvae.motion`,
so that the pure packages (``features/``) need not import :mod:`walkvae.config`.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import yaml

from walkvae.motion.skeleton import Skeleton, joints_from_config, skeleton_from_config
from walkvae.project import project_root


def skeleton_file(root: Path | None = None) -> Path:
    """``conf/skeleton/common21.yaml`` of the project at ``root`` (default: :func:`project_root`)."""
    return (project_root() if root is None else Path(root)) / "conf/skeleton/common21.yaml"


def load_common_skeleton(path: Path) -> Skeleton:
    """The skeleton of a ``conf/skeleton`` file (uncached; a bad entry is a ValueError naming the file)."""
    with open(path) as fh:
        cfg = yaml.safe_load(fh)
    skeleton = skeleton_from_config(cfg, str(path))
    for array in (skeleton.parents, skeleton.offsets):
        array.flags.writeable = False
    return skeleton


@cache
def common_skeleton() -> Skeleton:
    """The project's common skeleton (:func:`skeleton_file`), read on the first call."""
    return load_common_skeleton(skeleton_file())


def require_common(cfg, where: str) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """Names, parents and offsets of the skeleton config section ``cfg`` (:func:`joints_from_config`), or a
    ValueError naming ``where`` when its joints or parents are not the common skeleton's."""
    names, parents, offsets = joints_from_config(cfg, where)
    common = common_skeleton()
    if names != common.names or not np.array_equal(parents, common.parents):
        raise ValueError(
            f"{where}: joints {', '.join(names)} (parents {parents.tolist()}) differ from the common skeleton's "
            f"{', '.join(common.names)} (parents {common.parents.tolist()}) in {skeleton_file()}; "
            "regenerate params.yaml from conf/"
        )
    return names, parents, offsets
