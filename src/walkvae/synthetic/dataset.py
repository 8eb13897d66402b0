"""The synthetic gait data set: sample factors per clip, generate, write BVH clips and ``INDEX.tsv``.

Clip ``i`` is generated from its own random stream ``default_rng([seed, i])``, so a clip does not depend
on how many clips are made. Subjects (body variants of the rig template) take clips in turn, so
subject splits have every factor range in every split. The factors are drawn independently of each
other and of the subject (uniform in their configured ranges; turning is 0 for a configured fraction of
clips, category ``walk``, and otherwise uniform in ``±turning_deg_s``, category ``walk_turn``).
"""

from __future__ import annotations

import csv
import io
import os
import shutil
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from walkvae.motion.bvh import format_bvh
from walkvae.sections import strict_section
from walkvae.synthetic.gait import LEFT, RIGHT, GaitFactors, GaitStyle
from walkvae.synthetic.rig import PARTS, template_skeleton
from walkvae.synthetic.walker import WalkClip, leg_length, walk_clip

INDEX_COLUMNS = (
    "file", "subject", "clip", "category", "frames", "header_fps",
    "true_step_left", "true_step_right", "true_turning_deg_s", "true_cadence", "true_speed",
    "body_scale", "leg_length_m",
)  # fmt: skip
#: Style lengths scale with the body; angles and fractions do not.
_LENGTHS = ("step_width", "ankle_height", "swing_clearance", "bob", "sway")


def _range(cfg: Mapping, key: str, where: str) -> tuple[float, float]:
    value = cfg.get(key)
    if not isinstance(value, (list, tuple)) or len(value) != 2 or not float(value[0]) <= float(value[1]):
        raise ValueError(f"{where}.{key}: expected [low, high] with low <= high, got {value!r}")
    return float(value[0]), float(value[1])


#: A subject's body factors where its entry leaves them out: the template's size and proportions.
TEMPLATE_BODY = {"scale": 1.0, **dict.fromkeys(PARTS, 1.0)}


def _subject(value, where: str) -> dict[str, float]:
    """A subject's body: ``{scale, legs, torso, arms, width}`` factors (a bare number is ``scale``), each
    one it leaves out the template's (:data:`TEMPLATE_BODY`)."""
    body = {"scale": value} if isinstance(value, (int, float)) else value
    body = {k: float(v) for k, v in strict_section(body, (), where, TEMPLATE_BODY).items()}
    if any(not v > 0 for v in body.values()):
        raise ValueError(f"{where}: body factors must be positive, got {body}")
    return body


@dataclass(frozen=True)
class SyntheticConfig:
    """The ``synthetic`` config section (``conf/synthetic/default.yaml``)."""

    seed: int
    clips: int
    fps: float
    duration_s: tuple[float, float]
    unit_scale: float
    subjects: dict[str, dict[str, float]]
    step_length: tuple[float, float]
    cadence: tuple[float, float]
    turning_deg_s: float
    straight_fraction: float
    style: GaitStyle
    style_jitter: float

    @classmethod
    def from_config(cls, cfg: Mapping, where: str = "synthetic") -> SyntheticConfig:
        cfg = strict_section(cfg, SYNTHETIC_KEYS, where)
        factors = strict_section(cfg["factors"], ("step_length_m", "cadence_steps_s", "turning_deg_s",
                                                  "straight_fraction"), f"{where}.factors")  # fmt: skip
        subjects = {str(k): _subject(v, f"{where}.subjects.{k}") for k, v in dict(cfg["subjects"]).items()}
        if not subjects:
            raise ValueError(f"{where}.subjects: expected a non-empty map subject -> body (scale and part scales)")
        if int(cfg["clips"]) < 1 or float(cfg["fps"]) <= 0:
            raise ValueError(f"{where}: clips must be >= 1 and fps > 0")
        straight = float(factors["straight_fraction"])
        if not 0.0 <= straight <= 1.0:
            raise ValueError(f"{where}.factors.straight_fraction must be in [0, 1], got {straight}")
        return cls(
            seed=int(cfg["seed"]),
            clips=int(cfg["clips"]),
            fps=float(cfg["fps"]),
            duration_s=_range(cfg, "duration_s", where),
            unit_scale=float(cfg["unit_scale"]),
            subjects=subjects,
            step_length=_range(factors, "step_length_m", f"{where}.factors"),
            cadence=_range(factors, "cadence_steps_s", f"{where}.factors"),
            turning_deg_s=abs(float(factors["turning_deg_s"])),
            straight_fraction=straight,
            style=GaitStyle.from_config(cfg["style"], f"{where}.style"),
            style_jitter=float(cfg["style_jitter"]),
        )


#: The keys of ``synthetic``: :class:`SyntheticConfig`'s, the stage's output folder and its figure.
SYNTHETIC_KEYS = ("out_dir", "plot", "seed", "clips", "fps", "duration_s", "unit_scale", "subjects", "factors", "style",
                  "style_jitter")  # fmt: skip


@dataclass(frozen=True)
class ClipSpec:
    """Everything random about one clip."""

    name: str
    subject: str
    body: dict[str, float]
    factors: GaitFactors
    duration: float
    heading0: float
    phase: float
    first_side: int
    style: GaitStyle

    @property
    def category(self) -> str:
        return "walk" if self.factors.turning_deg_s == 0.0 else "walk_turn"


def clip_spec(cfg: SyntheticConfig, index: int) -> ClipSpec:
    """The random draws of clip ``index`` (its own stream, independent of the clip count)."""
    rng = np.random.default_rng([cfg.seed, index])
    subjects = list(cfg.subjects)
    subject = subjects[index % len(subjects)]
    body = cfg.subjects[subject]
    scale = body["scale"]
    step_left, step_right = rng.uniform(*cfg.step_length, size=2)
    cadence = rng.uniform(*cfg.cadence)
    straight = rng.uniform() < cfg.straight_fraction
    turning = 0.0 if straight else rng.uniform(-cfg.turning_deg_s, cfg.turning_deg_s)
    style = cfg.style.jittered(rng, cfg.style_jitter) if cfg.style_jitter > 0 else cfg.style
    style = replace(style, **{k: getattr(style, k) * scale for k in _LENGTHS})
    clip_number = index // len(subjects) + 1
    return ClipSpec(
        name=f"{subject}_{clip_number:03d}",
        subject=subject,
        body=body,
        factors=GaitFactors(float(step_left), float(step_right), float(turning), float(cadence)),
        duration=float(rng.uniform(*cfg.duration_s)),
        heading0=float(rng.uniform(-np.pi, np.pi)),
        phase=float(rng.uniform()),
        first_side=LEFT if rng.uniform() < 0.5 else RIGHT,
        style=style,
    )


def generate_clip(cfg: SyntheticConfig, spec: ClipSpec) -> WalkClip:
    body = dict(spec.body)
    skeleton = template_skeleton(body.pop("scale"), body)
    return walk_clip(
        skeleton, spec.factors, spec.style, spec.duration, cfg.fps,
        heading0=spec.heading0, phase=spec.phase, first_side=spec.first_side, source=f"{spec.name}.bvh",
    )  # fmt: skip


def index_row(spec: ClipSpec, clip: WalkClip, fps: float) -> dict[str, object]:
    f = spec.factors
    return {
        "file": f"{spec.name}.bvh",
        "subject": spec.subject,
        "clip": spec.name,
        "category": spec.category,
        "frames": clip.motion.num_frames,
        "header_fps": f"{fps:.1f}",
        "true_step_left": f"{f.step_left:.6f}",
        "true_step_right": f"{f.step_right:.6f}",
        "true_turning_deg_s": f"{f.turning_deg_s:.6f}",
        "true_cadence": f"{f.cadence:.6f}",
        "true_speed": f"{clip.speed:.6f}",
        "body_scale": f"{spec.body['scale']:.4f}",
        "leg_length_m": f"{leg_length(clip.motion.skeleton):.6f}",
    }


def index_text(rows: list[dict[str, object]]) -> str:
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=INDEX_COLUMNS, delimiter="\t", lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return out.getvalue()


def generate_dataset(cfg: SyntheticConfig, out_dir: str | os.PathLike) -> list[dict[str, object]]:
    """Write ``cfg.clips`` BVH clips and ``INDEX.tsv`` into ``out_dir``, replacing it as a whole: the clips
    go to a temporary folder beside it that is renamed into place once complete. Returns the index rows."""
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_dir.parent / f".{out_dir.name}.tmp-{os.getpid()}"
    old = out_dir.parent / f".{out_dir.name}.old-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        rows = []
        for i in range(cfg.clips):
            spec = clip_spec(cfg, i)
            clip = generate_clip(cfg, spec)
            (tmp / f"{spec.name}.bvh").write_text(format_bvh(clip.motion, cfg.unit_scale))
            rows.append(index_row(spec, clip, cfg.fps))
        (tmp / "INDEX.tsv").write_text(index_text(rows))
        if out_dir.exists():
            os.replace(out_dir, old)
        os.replace(tmp, out_dir)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.rmtree(old, ignore_errors=True)
    return rows
