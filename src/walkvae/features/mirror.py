"""Left-right mirror of body-local features: the same walk seen in a mirror (a training augmentation).

A mirrored frame swaps every Left* joint with its Right* partner and negates the lateral axis (+X = the
body's left), the lateral root velocity and the yaw rate: a left step becomes a right step of the same
length, a left turn a right turn, and the stride phase moves by half a cycle.
"""

from __future__ import annotations

import numpy as np

from walkvae.features import local_frame as lf


def mirror_permutation(names: tuple[str, ...] = lf.COMMON21) -> np.ndarray:
    """Index ``[J]`` of each joint's mirror partner (``Left…`` ↔ ``Right…``; a middle joint is its own)."""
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
    if feats.shape[-1] != lf.NUM_CHANNELS:
        raise ValueError(f"features must have {lf.NUM_CHANNELS} channels in the last axis, got {feats.shape}")
    joints = feats[..., : 3 * lf.NUM_JOINTS].reshape(*feats.shape[:-1], lf.NUM_JOINTS, 3)[..., mirror_permutation(), :]
    joints = joints * np.array([-1.0, 1.0, 1.0], dtype=feats.dtype)
    out = feats.copy()
    out[..., : 3 * lf.NUM_JOINTS] = joints.reshape(*feats.shape[:-1], 3 * lf.NUM_JOINTS)
    out[..., lf.VEL_X] = -feats[..., lf.VEL_X]
    out[..., lf.YAW_RATE] = -feats[..., lf.YAW_RATE]
    return out


def mirror_normalised(x: np.ndarray, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    """Mirror normalised clips ``x [..., 66]``: de-normalise, mirror, normalise with the same stats."""
    return ((mirror_features(x * std + mean) - mean) / std).astype(x.dtype, copy=False)
