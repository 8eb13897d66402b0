"""Left-right mirror of body-local features: the same walk seen in a mirror (a training augmentation).

A mirrored frame swaps every Left* joint with its Right* partner and negates the lateral axis (+X = the
body's left), the lateral root velocity and the yaw rate: a left step becomes a right step of the same
length, a left turn a right turn, and the stride phase moves by half a cycle.
"""

from __future__ import annotations

import numpy as np

from walkvae.common_skeleton import common_skeleton
from walkvae.features import local_frame as lf


def mirror_permutation(names: tuple[str, ...] | None = None) -> np.ndarray:
    """Index ``[J]`` of each joint's mirror partner (``Left…`` ↔ ``Right…``; a middle joint is its own) among
    ``names`` (default: the common skeleton's joints, the order of the features)."""
    names = common_skeleton().names if names is None else names
    index = {n: i for i, n in enumerate(names)}
    out = []
    for n in names:
        partner = "Right" + n[4:] if n.startswith("Left") else "Left" + n[5:] if n.startswith("Right") else n
        if partner not in index:
            raise KeyError(f"joint {n!r} has no mirror partner {partner!r} in the skeleton")
        out.append(index[partner])
    return np.asarray(out)


def mirror_features(feats: np.ndarray) -> np.ndarray:
    """Mirrored features ``[..., 66]`` (see the module docstring); a new array."""
    feats = np.asarray(feats)
    n = lf.num_joints()
    if feats.shape[-1] != 3 * n + 3:
        raise ValueError(f"features must have {3 * n + 3} channels in the last axis, got {feats.shape}")
    joints = feats[..., : 3 * n].reshape(*feats.shape[:-1], n, 3)[..., mirror_permutation(), :]
    joints = joints * np.array([-1.0, 1.0, 1.0], dtype=feats.dtype)
    out = feats.copy()
    out[..., : 3 * n] = joints.reshape(*feats.shape[:-1], 3 * n)
    out[..., lf.VEL_X] = -feats[..., lf.VEL_X]
    out[..., lf.YAW_RATE] = -feats[..., lf.YAW_RATE]
    return out


def mirror_normalised(x: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """Mirror normalised clips ``x [..., 66]``: de-normalise, mirror, normalise with the same stats."""
    return ((mirror_features(x * std + mean) - mean) / std).astype(x.dtype, copy=False)
