"""Decode sliders (3) or latents (c = 20) into a walking clip: global joint positions in metres.

    sliders s [3] --PCA--> latent z [c] --vae.decode--> normalised clip [61, 66]
        --Normalizer.invert--> 66-dof features --integrate root velocity and yaw--> positions [61, 21, 3]

The sliders are the PCA coordinates of the latent means in units of each component's standard deviation
(``models/vae/sliders.npz``: ``basis [3, c]`` orthonormal rows, ``mean [c]``, ``scale [3]``):
``z = mean + (s * scale) @ basis``.

A :class:`Synthesizer` is loaded from a trained model directory (the DVC ``train``/``pca`` outputs,
``models/vae``) with :func:`load_synthesizer`, or from an MLflow run with :func:`load_synthesizer_from_mlflow`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cached_property, partial
from pathlib import Path

import numpy as np
import torch

from walkvae.analysis.encoding import decode
from walkvae.analysis.pca import (
    check_curvature,
    check_phase_coupling,
    latent_to_sliders,
    load_sliders,
    phase_columns,
    projection,
    read_centred,
    sliders_to_latent,
)
from walkvae.features.local_frame import num_joints

#: How the page names a regression slider's factor: (name, unit, unit per metre / per deg/s).
FACTOR_LABELS = {
    "step_left": ("left step", "cm", 100.0),
    "step_right": ("right step", "cm", 100.0),
    "turning": ("turning", "deg/s", 1.0),
    "cos_phase": ("stride phase, cos", "", 1.0),
    "sin_phase": ("stride phase, sin", "", 1.0),
}


@dataclass(frozen=True)
class SliderBasis:
    """The sliders of ``sliders.npz``: ``basis [k, c]`` (unit rows), ``mean [c]``, ``scale [k]``, and how they
    were made (``method``; for ``regression`` the factor of each slider and its SD, ``factors`` / ``factor_sd``;
    for decoupled sliders also each one's decoded change of its factor per unit, ``effect_per_unit``)."""

    basis: np.ndarray
    mean: np.ndarray
    scale: np.ndarray
    method: str = "pca"
    factors: tuple[str, ...] = ()
    factor_sd: np.ndarray | None = None
    effect_per_unit: np.ndarray | None = None  # [k]: own factor change per unit, measured by decoding (decoupled)
    unit_offset: np.ndarray | None = None  # [k]: ... and the decoded factor at 0 (calibrated sliders)
    readout: np.ndarray | None = None  # [c, k]: how a latent reads as slider values (decoupled: as fitted)
    readout_quadratic: np.ndarray | None = None  # [c(c+1)/2, k] and [k]: a quadratic readout's terms and constant
    readout_offset: np.ndarray | None = None
    effects: dict | None = None  # slider number -> {"role", step_left, step_right, turning}: measured (evaluate)
    phase_radius: float | None = None  # the two phase sliders as a dial at this radius (analysis.pca.phase_dial)
    curvature: np.ndarray | None = None  # [k, c]: latent offset per squared unit (straightened sliders)
    phase_coupling: np.ndarray | None = None  # [k, 2, c]: latent offset per unit x phase unit (phase-coupled)

    def labels(self) -> list[str]:
        """What the page calls each slider: what the evaluation measured it to do when there is a measurement
        of these sliders (:func:`measured_effects`), else its factor and the change per slider unit where the
        method fitted one (``regression``), else its component number."""
        out = []
        for k in range(self.n_sliders):
            measured = (self.effects or {}).get(str(k + 1))
            if measured:
                out.append(f"{k + 1} · {effect_label(measured)}")
            elif k < len(self.factors) and self.factors[k] in FACTOR_LABELS and self.factor_sd is not None:
                name, unit, per = FACTOR_LABELS[self.factors[k]]
                decoded = (self.effect_per_unit is not None and k < len(self.effect_per_unit)
                           and bool(np.isfinite(self.effect_per_unit[k])))  # fmt: skip
                size, how = (self.effect_per_unit[k], " decoded") if decoded else (self.factor_sd[k], "")
                change = f" ({size * per:+.1f} {unit} per unit{how})" if unit else ""
                out.append(f"{k + 1} · {name}{change}")
            else:
                out.append(f"{k + 1} · {self.method} component {k + 1}")
        return out

    def __post_init__(self):
        k, c = self.basis.shape
        if self.mean.shape != (c,) or self.scale.shape != (k,):
            raise ValueError(f"sliders: basis {self.basis.shape}, mean {self.mean.shape}, scale {self.scale.shape} "
                             "do not match [k, c], [c], [k]")
        if not (np.all(np.isfinite(self.basis)) and np.all(np.isfinite(self.mean)) and np.all(self.scale > 0)):
            raise ValueError("sliders: basis/mean must be finite and scale positive")
        check_curvature(self.curvature, self.basis.shape, "sliders")
        check_phase_coupling(self.phase_coupling, self.basis.shape, self.factors, "sliders")

    @property
    def n_sliders(self) -> int:
        return self.basis.shape[0]

    @property
    def latent_dim(self) -> int:
        return self.basis.shape[1]

    @classmethod
    def load(cls, path: str | os.PathLike) -> SliderBasis:
        """The sliders of a ``sliders.npz`` (read by :func:`walkvae.analysis.pca.load_sliders`)."""
        s = load_sliders(path)
        return cls(s.basis, s.mean, s.scale, method=s.method, factors=s.factors, factor_sd=s.factor_sd,
                   effect_per_unit=s.effect_per_unit, unit_offset=s.unit_offset, readout=s.readout,
                   readout_quadratic=s.readout_quadratic,
                   readout_offset=s.readout_offset, phase_radius=s.phase_radius, curvature=s.curvature,
                   phase_coupling=s.phase_coupling)  # fmt: skip

    def to_latent(self, sliders: np.ndarray) -> np.ndarray:
        """Latents ``[..., c]`` for sliders ``[..., k]`` (:func:`walkvae.analysis.pca.sliders_to_latent`)."""
        return sliders_to_latent(self, sliders)

    def from_latent(self, latent: np.ndarray) -> np.ndarray:
        """Slider coordinates ``[..., k]`` of latents ``[..., c]``: :func:`walkvae.analysis.pca.latent_to_sliders`
        with its projection computed once (the app asks three times a request), so the same numbers."""
        z = np.asarray(latent, dtype=np.float64)
        if z.shape[-1] != self.latent_dim:
            return latent_to_sliders(self, z)  # its error
        return read_centred(self, z - self.mean, self._projection)

    @cached_property
    def _projection(self) -> np.ndarray:
        """The ``[c, k]`` matrix :func:`latent_to_sliders` projects with (:func:`walkvae.analysis.pca.projection`)."""
        return projection(self)

    def phase_sliders(self) -> list[int]:
        """The two sliders whose joint negation swaps the leading foot: the stride-phase sliders (cos φ, sin φ:
        negated, φ + π) of a basis fitted to the factors, else sliders 1 and 2 (the paper's reading, where a
        step slider's sign is its phase)."""
        columns = phase_columns(self.factors)
        return [0, 1] if columns is None else list(columns)

    def units(self) -> list[dict | None]:
        """Per slider, how the page shows its value in its factor's unit: ``{"unit", "offset", "per_unit"}``
        (value shown = offset + per_unit · slider, e.g. cm of left step) for a calibrated factor slider
        (:mod:`walkvae.analysis.calibration`), else None (the slider's own value)."""
        calibrated = 0 if self.unit_offset is None or self.effect_per_unit is None else len(self.unit_offset)
        out: list[dict | None] = []
        for k in range(self.n_sliders):
            label = FACTOR_LABELS.get(self.factors[k]) if k < min(calibrated, len(self.factors)) else None
            if label is None or not np.isfinite([self.unit_offset[k], self.effect_per_unit[k]]).all():
                out.append(None)
                continue
            _, unit, per = label
            out.append({"unit": unit, "offset": float(self.unit_offset[k] * per),
                        "per_unit": float(self.effect_per_unit[k] * per)})  # fmt: skip
        return out

    def phase_dial(self) -> dict | None:
        """``{"sliders": [cos, sin], "radius": r}``: the page shows the two phase sliders as one stride-phase
        dial on that circle (the training windows' radius), or None where the sliders have no dial."""
        if self.phase_radius is None or phase_columns(self.factors) is None:
            return None
        return {"sliders": self.phase_sliders(), "radius": float(self.phase_radius)}

    def swap_leading_leg(self, latent: np.ndarray) -> np.ndarray:
        """Latents ``[..., c]`` with the two :meth:`phase_sliders` negated.

        Only the components along those two basis vectors change, so the raw-latent detail survives.
        """
        k = self.phase_sliders()
        s = self.from_latent(latent)[..., k]
        return np.asarray(latent) - 2.0 * (s * self.scale[k]) @ self.basis[k]


def default_integrate(fps: float) -> Callable[[np.ndarray], np.ndarray]:
    """The features stage's integration (``walkvae.features.local_frame.integrate``) at ``fps``, from the
    origin facing +Z: features ``[F, 66]`` -> positions ``[F, 21, 3]``."""
    from walkvae.features.local_frame import integrate

    return partial(integrate, fps=fps)


class Synthesizer:
    """A trained VAE with its normaliser and slider basis: latents or sliders -> global positions.

    model       an ``nn.Module`` with ``decode(z [B, c]) -> x [B, F, 66]`` in normalised space
    normalizer  an object with ``invert(x [..., 66]) -> features`` (``walkvae.features.normalize.Normalizer``)
    sliders     the :class:`SliderBasis`
    integrate   features ``[F, 66]`` -> global positions ``[F, 21, 3]`` (default: the features stage's at fps)
    """

    def __init__(self, model: torch.nn.Module, normalizer, sliders: SliderBasis,
                 integrate: Callable[[np.ndarray], np.ndarray] | None = None, fps: float = 60.0):
        self.model = model.eval()
        self.normalizer = normalizer
        self.sliders = sliders
        self.fps = float(fps)
        self._default_integrate = default_integrate(self.fps)
        self.integrate = integrate or self._default_integrate

    @property
    def latent_dim(self) -> int:
        return self.sliders.latent_dim

    def check_latent(self, latent: np.ndarray) -> np.ndarray:
        latent = np.asarray(latent, dtype=np.float64)
        if latent.shape[-1] != self.latent_dim or not np.all(np.isfinite(latent)):
            raise ValueError(f"latent must be finite with last axis {self.latent_dim}, got shape {latent.shape}")
        return latent

    def decode_normalised(self, latent: np.ndarray) -> np.ndarray:
        """The network's output ``[B, F, 66]`` (normalised) for latents ``[B, c]``."""
        return decode(self.model, self.check_latent(latent))

    def decode_features(self, latent: np.ndarray) -> np.ndarray:
        """De-normalised 66-dof features ``[B, F, 66]`` for latents ``[B, c]``."""
        return np.asarray(self.normalizer.invert(self.decode_normalised(latent)), dtype=np.float64)

    def positions(self, latent: np.ndarray) -> np.ndarray:
        """Global joint positions ``[B, F, 21, 3]`` (metres) for latents ``[B, c]``."""
        features = self.decode_features(np.atleast_2d(latent))
        return np.stack([np.asarray(self.integrate(f), dtype=np.float64) for f in features])

    def first_frames(self, features: np.ndarray) -> np.ndarray:
        """Global positions ``[B, 21, 3]`` of the first frame of each clip of ``features [B, F, 66]``, as
        :meth:`positions` would give them. The default integration starts at the origin facing +Z, so a
        first frame is its body-local joint channels (no integration of the rest of the clip)."""
        features = np.asarray(features, dtype=np.float64)
        if self.integrate is self._default_integrate:
            n = num_joints()
            return features[:, 0, : 3 * n].reshape(len(features), n, 3)
        return np.stack([np.asarray(self.integrate(f[:1]), dtype=np.float64)[0] for f in features])

    def clip_from_latent(self, latent: np.ndarray) -> np.ndarray:
        """Global joint positions ``[F, 21, 3]`` of one clip from a latent ``[c]``."""
        return self.positions(np.asarray(latent)[None])[0]

    def clip_from_sliders(self, sliders: np.ndarray) -> np.ndarray:
        """Global joint positions ``[F, 21, 3]`` of one clip from the sliders ``[k]``."""
        sliders = np.asarray(sliders, dtype=np.float64)
        if sliders.shape != (self.sliders.n_sliders,) or not np.all(np.isfinite(sliders)):
            raise ValueError(f"sliders must be {self.sliders.n_sliders} finite numbers, got shape {sliders.shape}")
        return self.clip_from_latent(self.sliders.to_latent(sliders))


ROLE_FACTORS = {"left": "step_left", "right": "step_right", "turning": "turning"}


def effect_label(effect: dict) -> str:
    """``"turning: +16.2 deg/s per unit, measured (left step +0.2 cm, right step -0.1 cm)"``: the role's own
    factor first, the others after it."""
    own = ROLE_FACTORS[effect["role"]]

    def change(factor: str) -> str:
        name, unit, per = FACTOR_LABELS[factor]
        value = effect.get(factor)
        return f"{name} ?" if value is None else f"{name} {value * per:+.1f} {unit}"

    others = ", ".join(change(f) for f in ROLE_FACTORS.values() if f != own)
    name, unit, per = FACTOR_LABELS[own]
    value = effect.get(own)
    head = f"{name}: ?" if value is None else f"{name}: {value * per:+.1f} {unit} per unit"
    return f"{head}, measured ({others})"


def measured_effects(slider_path: str | os.PathLike, metrics_path: str | os.PathLike | None) -> dict | None:
    """What the evaluation measured each slider of ``slider_path`` to do (``claims.effects`` of
    ``metrics.json``), or ``None`` when there is no such file or it measured another sliders file (its
    ``sliders.file_sha256`` differs): the app then shows the fitted labels."""
    import json

    from walkvae.files import file_sha256

    if metrics_path is None or not Path(metrics_path).is_file():
        return None
    try:
        metrics = json.loads(Path(metrics_path).read_text())
    except (OSError, ValueError):
        return None
    if (metrics.get("sliders") or {}).get("file_sha256") != file_sha256(slider_path):
        return None
    effects = (metrics.get("claims") or {}).get("effects")
    return effects if isinstance(effects, dict) and effects else None


def load_synthesizer(model_dir: str | os.PathLike, sliders: str | os.PathLike | None = None, fps: float = 60.0,
                     threads: int | None = 1, metrics: str | os.PathLike | None = None) -> Synthesizer:
    """A :class:`Synthesizer` from a trained model directory (``walkvae.models.directory.load_trained``).

    The normaliser stats are the directory's own ``stats.npz`` (the ones the model was trained with);
    ``sliders`` defaults to ``<model_dir>/sliders.npz``. ``threads`` sets torch's intra-op threads for the
    whole process (1 is fastest for batch-1 decodes); ``None`` leaves them alone. ``metrics``: an
    evaluation's ``metrics.json``; when it measured these sliders, the labels say what they do.
    """
    from walkvae.features.normalize import Normalizer
    from walkvae.models.directory import MODEL_FILES, load_trained

    model_dir = Path(model_dir)
    if not model_dir.is_dir():
        raise FileNotFoundError(f"{model_dir}: model directory not found (train it with `dvc repro pca`)")
    if threads is not None:
        torch.set_num_threads(int(threads))
    slider_path = Path(sliders) if sliders is not None else model_dir / MODEL_FILES["sliders"]
    if not slider_path.is_file():
        raise FileNotFoundError(f"{slider_path}: slider basis not found (run the pca stage: `dvc repro pca`)")
    model = load_trained(model_dir)
    bad = [name for name, value in model.state_dict().items()
           if value.is_floating_point() and not torch.isfinite(value).all()]
    if bad:
        raise ValueError(f"{model_dir}: the model's weights are not finite ({', '.join(bad[:3])}); retrain it")
    normalizer = Normalizer.load(model_dir / MODEL_FILES["stats"])
    basis = SliderBasis.load(slider_path)
    effects = measured_effects(slider_path, metrics)
    if effects:
        basis = replace(basis, effects=effects)
    return Synthesizer(model, normalizer, basis, fps=fps)


def load_synthesizer_from_mlflow(run_id: str, tracking_uri: str | None = None, **kwargs) -> Synthesizer:
    """A :class:`Synthesizer` from the model directory logged as artifacts of an MLflow run."""
    from walkvae.models import directory

    return load_synthesizer(directory.download(run_id, tracking_uri), **kwargs)
