"""An oracle 'decoder' for the claims tests: slider values -> one-second clips of the synthetic walker whose
true factors are known functions of the values, so a code's claims have a known answer.

``OracleCode(mix)``: the walker's factors are ``step_left = 0.55 + 0.08 u1``, ``step_right = 0.55 + 0.08 u2``,
``turning = 30 u3`` deg/s with ``u = mix @ s`` for slider values ``s``; ``mix = I`` is a code equal to the
true factors, any other matrix mixes them. The stride phase is fixed (``phase``), so such a code claims the
monotone reading of C1 / C2.
"""

from __future__ import annotations

import numpy as np

from walkvae.analysis.report import body_from_params
from walkvae.common_skeleton import common_skeleton
from walkvae.config import compose
from walkvae.features import local_frame as lf
from walkvae.motion.fk import global_positions
from walkvae.synthetic.gait import LEFT, GaitFactors, GaitStyle
from walkvae.synthetic.rig import template_skeleton
from walkvae.synthetic.walker import walk_clip

FPS = 60.0
SKELETON = template_skeleton()
BODY = body_from_params(compose())
STYLE = GaitStyle.from_config(compose()["synthetic"]["style"])
ROLES = lf.JointRoles.from_names(common_skeleton().names, compose()["features"]["joints"])


def walker_features(step_left: float, step_right: float, turning: float, cadence: float = 1.8,
                    phase: float = 0.3, first_side: int = LEFT) -> np.ndarray:
    """Features ``[61, 66]`` of a one-second clip of the synthetic walker with these factors."""
    clip = walk_clip(SKELETON, GaitFactors(step_left, step_right, turning, cadence), STYLE, 1.0, FPS,
                     phase=phase, first_side=first_side)
    positions = lf.reorder_joints(global_positions(clip.motion), clip.motion.skeleton.names)
    return lf.features(positions, FPS, ROLES)[0]


class OracleCode:
    """A 3-slider code whose decoder is the synthetic walker (see the module docstring)."""

    def __init__(self, mix=None, name: str = "oracle", reading: str = "monotone"):
        self.mix = np.eye(3) if mix is None else np.asarray(mix, dtype=np.float64)
        self.name, self.reading, self.n_sliders = name, reading, 3

    def factors_of(self, values: np.ndarray) -> np.ndarray:
        u = np.asarray(values, dtype=np.float64) @ self.mix.T
        return np.stack([0.55 + 0.08 * u[:, 0], 0.55 + 0.08 * u[:, 1], 30.0 * u[:, 2]], axis=1)

    def decode_features(self, values: np.ndarray) -> np.ndarray:
        return np.stack([walker_features(*f) for f in self.factors_of(np.atleast_2d(values))])
