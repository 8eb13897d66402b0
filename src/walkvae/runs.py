"""Evaluate every model of a finished multirun (a sweep, the seeds experiment) and summarise the seeds.

    python -m walkvae.runs evaluate multirun/seeds [hydra overrides, e.g. data=cmu]
    python -m walkvae.runs summary multirun/seeds [--out DIR]

``evaluate`` finds each job folder under the given folder that holds a trained model (``<job>/vae/``),
fits its sliders (the pca stage, into ``<job>/vae/sliders.npz``) and evaluates it (the evaluate stage,
into ``<job>/reports/``: ``metrics.json``, ``claims.md``, ``plots/``) with the settings composed from
``conf/`` and the overrides — the same data as the jobs were trained on, so pass the same data overrides.
Each job's claims go into its own MLflow run, so ``python -m walkvae.compare --experiment walkvae-sweep
--metric claims.C3.tests.enc_abs_rho.value`` puts them on the latent-dim × filter-width grid.

``summary`` reads every job's ``reports/metrics.json`` and writes ``summary.json`` and ``summary.md`` beside
them: per claim the status of each job, and per claim test the mean, SD, min and max over jobs; and the
stability of what the sliders do across seeds: per role (left, right, turning), the angle between two
jobs' effect vectors of the slider in that role (its decoded change of step_left, step_right, turning
and speed, in factor SDs) — the latent spaces of two trainings are not aligned, their effects on
the gait are. (Principal angles between whole 3-slider effect subspaces in a 5-factor space would say
little: two 3-d subspaces of a 5-d space always share a direction.)
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from walkvae.analysis.evaluate import CLAIM_IDS
from walkvae.errors import WalkvaeError

# Cadence is left out: a decoded clip with a spurious contact onset measures tens of steps per second, and
# one such base setting dominates the mean change (a CMU + Bandai seed: cadence -5.3 SD from the turning
# slider, the other factors within 0.4 SD of the other seeds').
EFFECT_FACTORS = ("step_left", "step_right", "turning", "speed")


class RunsError(WalkvaeError, RuntimeError):
    """Nothing to evaluate or summarise where asked."""


def model_jobs(root: Path) -> list[Path]:
    """The job folders under ``root`` (itself included) that hold a trained model ``vae/``, sorted."""
    root = Path(root)
    if not root.is_dir():
        raise RunsError(f"{root}: no such folder")
    jobs = sorted({p.parent.parent for p in root.glob("**/vae/config.json")})
    if not jobs:
        raise RunsError(f"{root}: no job folder with a trained model (<job>/vae/config.json)")
    return jobs


def evaluate_jobs(root: Path, overrides: Sequence[str] = ()) -> list[Path]:
    """pca + evaluate of every job under ``root``; the metrics files written."""
    from walkvae.config import compose
    from walkvae.models.directory import MODEL_FILES
    from walkvae.stages.evaluate import evaluate_stage, evaluation_paths
    from walkvae.stages.pca import fit_sliders_stage

    params = compose(list(overrides))
    written = []
    for job in model_jobs(root):
        model_dir, reports = job / "vae", job / "reports"
        print(f"runs: evaluating {job}")
        fit_sliders_stage(params, model_dir, model_dir / MODEL_FILES["sliders"])
        evaluate_stage(params, evaluation_paths(params, model_dir, reports))
        written.append(reports / "metrics.json")
    return written


def _numbers(tree, prefix: str = "") -> dict[str, float]:
    """The numeric leaves (bools as 0 / 1) of a nested dict, keyed ``a.b.c``."""
    out: dict[str, float] = {}
    if isinstance(tree, Mapping):
        for k, v in tree.items():
            out.update(_numbers(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(tree, bool | int | float) and tree is not None:
        out[prefix] = float(tree)
    return out


def role_effects(metrics: Mapping) -> dict[str, np.ndarray]:
    """Per role (left, right, turning) the decoded change (factor SDs) of :data:`EFFECT_FACTORS` when the VAE
    slider that takes that role is swept."""
    block = metrics["codes"]["vae_sliders"]
    out = {}
    for role, slider in block["roles"].items():
        effect = block["generation"][f"slider_{slider}"]
        out[role] = np.array([np.nan if effect[f]["change_sd"] is None else effect[f]["change_sd"]
                              for f in EFFECT_FACTORS])  # fmt: skip
    return out


def effect_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (degrees, 0–90: a slider's sign is arbitrary) between two effect vectors over their finite factors."""
    keep = np.isfinite(a) & np.isfinite(b)
    a, b = a[keep], b[keep]
    norm = np.linalg.norm(a) * np.linalg.norm(b)
    if not norm > 0:
        return float("nan")
    return float(np.degrees(np.arccos(np.clip(abs(a @ b) / norm, 0.0, 1.0))))


def summarize(metrics_files: Sequence[Path]) -> dict:
    """Statuses per claim per job, the spread of every claims number, the effect-subspace angles."""
    jobs = {}
    for path in metrics_files:
        data = json.loads(Path(path).read_text())
        if not data.get("claims"):
            raise RunsError(f"{path}: no claims section (evaluate the job first: python -m walkvae.runs evaluate)")
        jobs[str(Path(path).parent.parent)] = data
    statuses = {c: {job: (m["claims"].get(c) or {}).get("status", "not_measured") for job, m in jobs.items()}
                for c in CLAIM_IDS}  # fmt: skip
    values: dict[str, list[float]] = {}
    for m in jobs.values():
        claims = {k: v for k, v in m["claims"].items() if k not in ("by_code", "summary")}
        for key, v in _numbers(claims).items():
            values.setdefault(key, []).append(v)
    spread = {
        key: {"mean": float(np.mean(v)), "sd": float(np.std(v, ddof=1)) if len(v) > 1 else 0.0,
              "min": float(np.min(v)), "max": float(np.max(v)), "n": len(v)}
        for key, v in values.items() if not key.endswith(".ci")
    }  # fmt: skip
    angles = {}
    effects = {job: role_effects(m) for job, m in jobs.items()}
    for a, b in itertools.combinations(effects, 2):
        angles[f"{Path(a).name} vs {Path(b).name}"] = {
            role: effect_angle_deg(effects[a][role], effects[b][role]) for role in effects[a] if role in effects[b]
        }
    return {"jobs": list(jobs), "status": statuses, "values": spread, "effect_angles_deg": angles}


def summary_markdown(summary: Mapping) -> str:
    jobs = [Path(j).name for j in summary["jobs"]]
    lines = [f"# Claims over {len(jobs)} runs", "", "| claim | " + " | ".join(jobs) + " |",
             "|---|" + "---|" * len(jobs)]  # fmt: skip
    for claim, per_job in summary["status"].items():
        lines.append(f"| {claim} | " + " | ".join(per_job.values()) + " |")
    lines += ["", "| claim test | mean | SD | min | max | n |", "|---|---|---|---|---|---|"]
    for key, s in summary["values"].items():
        if ".tests." in key and key.endswith(".value"):
            lines.append(f"| {key[: -len('.value')]} | {s['mean']:.3g} | {s['sd']:.3g} | {s['min']:.3g} | "
                         f"{s['max']:.3g} | {s['n']} |")  # fmt: skip
    lines += ["", "Angle between the two runs' effects of the slider in each role (decoded change of "
              f"{', '.join(EFFECT_FACTORS)} in factor SDs; 0° = the same effect), degrees:", ""]  # fmt: skip
    for pair, angles in summary["effect_angles_deg"].items():
        lines.append(f"- {pair}: " + ", ".join(f"{role} {a:.1f}" for role, a in angles.items()))
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    ev = sub.add_parser("evaluate", help="pca + evaluate every job with a trained model")
    ev.add_argument("root", type=Path)
    ev.add_argument("overrides", nargs="*", help="Hydra overrides of conf/ (the data the jobs were trained on)")
    sm = sub.add_parser("summary", help="claims over the jobs: statuses, spread, effect-subspace angles")
    sm.add_argument("root", type=Path)
    sm.add_argument("--out", type=Path, default=None, help="folder for summary.json / .md (default: root)")
    args = parser.parse_args(argv)
    from walkvae.files import atomic_write_json, atomic_write_text

    try:
        if args.command == "evaluate":
            for path in evaluate_jobs(args.root, args.overrides):
                print(f"runs: wrote {path}")
            return 0
        files = [job / "reports" / "metrics.json" for job in model_jobs(args.root)]
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            raise RunsError(f"not evaluated yet: {', '.join(missing)} (python -m walkvae.runs evaluate {args.root})")
        summary = summarize(files)
        out = args.out or args.root
        atomic_write_json(out / "summary.json", summary)
        atomic_write_text(out / "summary.md", summary_markdown(summary))
        print(summary_markdown(summary))
        print(f"runs: wrote {out / 'summary.json'} and {out / 'summary.md'}")
        return 0
    except (RunsError, FileNotFoundError, KeyError, ValueError) as err:
        print(f"runs: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
