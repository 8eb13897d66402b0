"""Calibrated sliders: each factor slider's value in its factor's own unit, measured by decoding.

A person thinks of a walk as "left step 62 cm, turning 20 deg/s", not "slider 1 at +0.7". A factor slider
(``regression`` / ``decoded``, decoupled) changes its factor by about the same amount per unit from any
setting of the others (claim C4), so the decoded factor is, to first order, a line in the slider's value:
``factor ≈ unit_offset + effect_per_unit · s``. Both are fitted here on decoded sweeps, the way the claims
measure a slider: from ``bases`` random settings of the sliders (the phase on its dial, as the claims and
the app set it; another seed than the evaluation's), each factor slider is swept over ``values`` with the
others held, every setting is decoded and measured (:func:`walkvae.analysis.gait.measure`), and the line is
fitted by least squares over every base and value at which the factor was observed. Its residual SD is what
the line cannot say: how far the other sliders move the factor at one value of this one.

``sliders.npz`` keeps the line (``unit_offset``, ``effect_per_unit``), the app shows each factor slider in
its unit through it, and the evaluate stage checks it on its own bases (:func:`check_block`): a value asked
for in cm against the value the decoded clip has.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np

from walkvae.analysis import decouple, gait
from walkvae.analysis.pca import Sliders, dial_settings
from walkvae.sections import field_names, strict_section

SEED_OFFSET = 20_000  # the calibration's bases: never the evaluation's or the decoupling's


@dataclass(frozen=True)
class CalibrationConfig:
    """``analysis.pca.calibration`` (see ``conf/analysis/default.yaml``); ``bases`` 0 leaves it out."""

    bases: int
    values: tuple[float, ...]
    base_range: float

    @classmethod
    def from_config(cls, cfg: Mapping) -> CalibrationConfig:
        where = "analysis.pca.calibration"
        cfg = strict_section(cfg, field_names(cls), where)
        out = cls(int(cfg["bases"]), tuple(float(v) for v in cfg["values"]), float(cfg["base_range"]))
        if out.bases < 0:
            raise ValueError(f"{where}.bases must be >= 0 (0 = no calibration), got {out.bases}")
        if out.bases and (len(set(out.values)) < 2 or not np.all(np.isfinite(out.values))):
            raise ValueError(f"{where}.values: need two or more distinct finite values, got {list(out.values)}")
        return out


@dataclass(frozen=True)
class Line:
    """``factor ≈ offset + per_unit · value``, fitted on ``n`` decoded settings; ``residual_sd`` around it."""

    offset: float
    per_unit: float
    residual_sd: float
    n: int


def observed_points(values: np.ndarray, decoded: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(value, factor)`` of every setting of ``decoded [B, V]`` (swept over ``values [V]``) at which the
    factor was observed (not NaN)."""
    x = np.broadcast_to(np.asarray(values, dtype=np.float64)[None, :], np.shape(decoded))
    y = np.asarray(decoded, dtype=np.float64)
    seen = np.isfinite(y)
    return x[seen], y[seen]


def can_fit_line(values: np.ndarray, decoded: np.ndarray) -> bool:
    """Whether the factor was observed at two or more of the swept values (a model that does not walk yet
    decodes clips with no step)."""
    return len(np.unique(observed_points(values, decoded)[0])) >= 2


def fit_line(values: np.ndarray, decoded: np.ndarray) -> Line:
    """The least-squares line of ``decoded [B, V]`` (NaN where the factor was not observed) against the
    swept ``values [V]``, pooled over the bases ``B``."""
    if not can_fit_line(values, decoded):
        raise ValueError("a calibration line needs the factor observed at two or more values, got "
                         f"{int(np.isfinite(decoded).sum())} point(s)")
    x, y = observed_points(values, decoded)
    per_unit, offset = np.polyfit(x, y, 1)
    residual = y - (offset + per_unit * x)
    return Line(float(offset), float(per_unit), float(np.sqrt(np.mean(residual**2))), int(len(x)))


def calibration_sweeps(sliders: Sliders, model, normalizer, body: gait.Body, cfg: CalibrationConfig, seed: int,
                       batch_size: int) -> list[dict[str, np.ndarray]]:  # fmt: skip
    """Per claimed factor slider, ``{factor: [B, V]}`` decoded over ``cfg.values`` from ``cfg.bases`` dial
    settings of the others (:func:`walkvae.analysis.decouple.slider_sweeps`: along a straightened slider's
    curve)."""
    settings = dial_settings(sliders, cfg.bases, cfg.base_range, seed + SEED_OFFSET)
    return decouple.slider_sweeps(model, normalizer, body, sliders, settings, range(len(gait.CLAIMED_FACTORS)),
                                  np.asarray(cfg.values), batch_size)  # fmt: skip


def calibrate(sliders: Sliders, model, normalizer, body: gait.Body, cfg: CalibrationConfig, seed: int,
              batch_size: int = 512, log: Callable[[str], None] = print) -> Sliders:  # fmt: skip
    """The sliders with each claimed factor slider's :class:`Line` (``unit_offset``, ``effect_per_unit`` in
    the factor's unit: m, deg/s) measured on decoded sweeps. A slider whose factor the decoded clips do not
    show at two or more values is left uncalibrated (``unit_offset`` NaN, its ``effect_per_unit`` as it was)."""
    names = gait.CLAIMED_FACTORS
    if tuple(sliders.factors[: len(names)]) != names:
        raise ValueError(f"analysis.pca.calibration needs sliders fitted to {names} (a regression or decoded "
                         f"method), got method {sliders.method!r} with factors {sliders.factors}")  # fmt: skip
    sweeps = calibration_sweeps(sliders, model, normalizer, body, cfg, seed, batch_size)
    before = np.full(len(names), np.nan) if sliders.effect_per_unit is None else sliders.effect_per_unit
    offset, per_unit = np.full(len(names), np.nan), np.array(before[: len(names)], dtype=np.float64)
    for k, (sweep, name) in enumerate(zip(sweeps, names, strict=True)):
        if not can_fit_line(cfg.values, sweep[name]):
            log(f"pca: slider {k + 1} ({name}) left uncalibrated: the decoded clips show its factor at fewer than "
                f"two of the values {list(cfg.values)}")  # fmt: skip
            continue
        line = fit_line(cfg.values, sweep[name])
        offset[k], per_unit[k] = line.offset, line.per_unit
        log(f"pca: calibrated slider {k + 1} ({name}, m or deg/s): {line.offset:.3f} {line.per_unit:+.3f} per unit, "
            f"residual SD {line.residual_sd:.3f} over {line.n} decoded settings of {cfg.bases} bases")  # fmt: skip
    return replace(sliders, unit_offset=offset, effect_per_unit=per_unit)


def check_line(asked: np.ndarray, decoded: np.ndarray) -> dict[str, float]:
    """How the decoded factor ``[B, V]`` meets the value asked for ``[B, V]`` (same unit): mean absolute and
    mean signed error, the slope and R² of decoded against asked, over the settings where it was observed."""
    asked, decoded = np.asarray(asked, dtype=np.float64), np.asarray(decoded, dtype=np.float64)
    seen = np.isfinite(decoded)
    a, d = asked[seen], decoded[seen]
    varied = len(a) > 2 and np.std(a) > 0
    slope = float(np.polyfit(a, d, 1)[0]) if varied else float("nan")
    r2 = float(np.corrcoef(a, d)[0, 1] ** 2) if varied and np.std(d) > 0 else float("nan")
    error = d - a
    mae, bias = (float(np.mean(np.abs(error))), float(np.mean(error))) if len(a) else (float("nan"), float("nan"))
    return {"mae": mae, "bias": bias, "slope": slope, "r2": r2, "n": int(len(a))}


def check_block(sliders: Sliders, sweeps: Mapping[int, Mapping[str, np.ndarray]], values) -> dict[str, dict]:
    """``calibration.<factor>``: :func:`check_line` of each calibrated factor slider that the claims swept
    (``sweeps``: slider index -> ``{factor: [B, V]}`` over ``values``), in the factor's unit; ``{}`` for
    sliders without a calibration, and no entry for a slider left uncalibrated."""
    if sliders.unit_offset is None or sliders.effect_per_unit is None:
        return {}
    values = np.asarray(values, dtype=np.float64)
    out = {}
    for k, name in enumerate(gait.CLAIMED_FACTORS):
        if k in sweeps and np.isfinite(sliders.unit_offset[k]) and np.isfinite(sliders.effect_per_unit[k]):
            decoded = np.asarray(sweeps[k][name], dtype=np.float64)
            asked = np.broadcast_to(sliders.unit_offset[k] + sliders.effect_per_unit[k] * values, decoded.shape)
            out[name] = {"slider": k + 1, **check_line(asked, decoded)}
    return out
