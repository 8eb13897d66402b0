"""The rig template the synthetic walker animates: the CMU Motionbuilder (cgspeed) skeleton.

The template (``cmu_motionbuilder_rig.yaml``, shipped with the package) holds joint names, parents,
offsets and End Sites in CMU units, so clips can be generated with no motion capture files present.
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources

import numpy as np
import yaml

from walkvae.motion.conventions import CMU_UNIT_M
from walkvae.motion.skeleton import Skeleton

RIG_TEMPLATE = "cmu_motionbuilder_rig.yaml"


@lru_cache(maxsize=1)
def _template() -> dict:
    text = resources.files("walkvae.synthetic").joinpath(RIG_TEMPLATE).read_text()
    return yaml.safe_load(text)


#: Body parts a subject may scale, by the joints whose offsets (and End Sites) they cover; ``width`` scales
#: only the lateral (x) offsets of the hips and shoulders, ``torso`` their other components.
PARTS = {
    "legs": ("LeftLeg", "LeftFoot", "LeftToeBase", "RightLeg", "RightFoot", "RightToeBase"),
    "torso": ("Spine", "Spine1", "Neck1", "Head", "LeftArm", "RightArm", "LeftUpLeg", "RightUpLeg"),
    "arms": ("LeftForeArm", "LeftHand", "LeftHandIndex1", "LThumb", "RightForeArm", "RightHand", "RightHandIndex1",
             "RThumb"),
    "width": ("LeftUpLeg", "RightUpLeg", "LeftArm", "RightArm"),
}  # fmt: skip


def template_skeleton(scale: float = 1.0, parts: dict[str, float] | None = None) -> Skeleton:
    """The CMU Motionbuilder skeleton in **metres**: the template scaled by ``scale`` as a whole and by
    ``parts`` (``legs``, ``torso``, ``arms``, ``width`` -> factor, see :data:`PARTS`) piece by piece."""
    parts = dict(parts or {})
    unknown = set(parts) - set(PARTS)
    if unknown:
        raise KeyError(f"unknown body part(s) {sorted(unknown)} (known: {sorted(PARTS)})")
    if not scale > 0 or any(not v > 0 for v in parts.values()):
        raise ValueError(f"body scales must be positive, got scale {scale} and parts {parts}")
    rig = _template()
    joints = rig["joints"]
    names = tuple(j["name"] for j in joints)
    parents = np.array([-1 if j["parent"] is None else names.index(j["parent"]) for j in joints])
    factors = np.ones((len(names), 3))
    for part, value in parts.items():
        rows = [names.index(n) for n in PARTS[part]]
        if part == "width":
            factors[rows, 0] *= value
        elif part == "torso":
            lateral = [names.index(n) for n in PARTS["width"]]
            factors[rows] *= value
            factors[lateral, 0] /= value  # hips and shoulders: torso scales their height, width their spread
        else:
            factors[rows] *= value
    unit = CMU_UNIT_M * scale
    offsets = np.array([j["offset"] for j in joints], dtype=np.float64) * factors * unit
    channels = tuple(tuple(rig["root_channels"]) if p < 0 else tuple(rig["joint_channels"]) for p in parents)
    end_sites = {
        i: np.array(j["end_site"], dtype=np.float64) * factors[i] * unit
        for i, j in enumerate(joints)
        if "end_site" in j
    }
    return Skeleton(names=names, parents=parents, offsets=offsets, channels=channels, end_sites=end_sites)
