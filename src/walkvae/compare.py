"""Compare the runs of an MLflow experiment: a table and a heatmap of one metric over two params.

    python -m walkvae.compare --experiment walkvae --metric val/recon
    python -m walkvae.compare --experiment walkvae-sweep --metric eval/test/recon/mpjpe_cm --stat last \\
        --rows model.latent_dim --cols model.filter_width --out reports/compare

Writes ``<out>/<experiment>__<metric>.csv`` (one row per run), ``.md`` (the same as a markdown table plus
the pivot) and ``.png`` (the pivot as a heatmap). When several runs share a cell (seeds, reruns) the cell
holds the ``--agg`` (min by default) of their values. ``--stat min`` takes each run's best value over its
metric history instead of its last one. Metric keys are the ones the train and evaluate stages log, the
same in every run, so MLflow's own compare view shows the same numbers.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from walkvae.errors import WalkvaeError


class CompareError(WalkvaeError, RuntimeError):
    """A comparison that cannot be made (no such experiment, no runs, no such metric or param)."""


@dataclass(frozen=True)
class RunRow:
    run_id: str
    run_name: str
    status: str
    params: Mapping[str, str]
    value: float


def _number(text: str | None) -> float | str | None:
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        return text
    return int(value) if value.is_integer() else value


def pivot(rows: Sequence[RunRow], row_key: str, col_key: str, agg: str = "min"):
    """``(row values, col values, matrix [R, C] (NaN where no run), counts [R, C])`` of the runs."""
    if agg not in ("min", "max", "mean"):
        raise CompareError(f"--agg must be min, max or mean, not {agg!r}")
    missing = [r.run_id for r in rows if row_key not in r.params or col_key not in r.params]
    if missing:
        raise CompareError(
            f"{len(missing)} run(s) lack param {row_key!r} or {col_key!r}: {', '.join(missing[:5])}"
            f"{' ...' if len(missing) > 5 else ''}"
        )
    key = lambda v: (isinstance(v, str), v)  # noqa: E731 — numbers first, in order, then strings
    r_vals = sorted({_number(r.params[row_key]) for r in rows}, key=key)
    c_vals = sorted({_number(r.params[col_key]) for r in rows}, key=key)
    cells: dict[tuple[int, int], list[float]] = {}
    for r in rows:
        i, j = r_vals.index(_number(r.params[row_key])), c_vals.index(_number(r.params[col_key]))
        if math.isfinite(r.value):
            cells.setdefault((i, j), []).append(r.value)
    matrix = np.full((len(r_vals), len(c_vals)), np.nan)
    counts = np.zeros_like(matrix, dtype=int)
    fn = {"min": np.min, "max": np.max, "mean": np.mean}[agg]
    for (i, j), values in cells.items():
        matrix[i, j], counts[i, j] = fn(values), len(values)
    return r_vals, c_vals, matrix, counts


def runs_csv(rows: Sequence[RunRow], metric: str, param_keys: Sequence[str]) -> str:
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(["run_id", "run_name", "status", *param_keys, metric])
    for r in rows:
        writer.writerow([r.run_id, r.run_name, r.status, *(r.params.get(k, "") for k in param_keys), r.value])
    return out.getvalue()


def markdown(
    rows: Sequence[RunRow], metric: str, row_key: str, col_key: str, pivoted, experiment: str, stat: str, agg: str
) -> str:
    r_vals, c_vals, matrix, counts = pivoted
    lines = [
        f"# {experiment}: {metric} ({stat} per run, {agg} per cell)",
        "",
        f"| {row_key} \\ {col_key} | " + " | ".join(map(str, c_vals)) + " |",
        "|---|" + "---|" * len(c_vals),
    ]
    for i, rv in enumerate(r_vals):
        cells = [
            f"{matrix[i, j]:.5g}" + (f" (n={counts[i, j]})" if counts[i, j] > 1 else "")
            if np.isfinite(matrix[i, j])
            else "–"
            for j in range(len(c_vals))
        ]
        lines.append(f"| {rv} | " + " | ".join(cells) + " |")
    lines += ["", f"| run | name | status | {row_key} | {col_key} | {metric} |", "|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: r.value if math.isfinite(r.value) else math.inf):
        lines.append(
            f"| {r.run_id[:8]} | {r.run_name} | {r.status} | {r.params.get(row_key, '')} | "
            f"{r.params.get(col_key, '')} | {r.value:.5g} |"
        )
    return "\n".join(lines) + "\n"


def heatmap_png(pivoted, row_key: str, col_key: str, metric: str, title: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from walkvae.files import save_figure

    r_vals, c_vals, matrix, _ = pivoted
    fig, ax = plt.subplots(figsize=(1.8 + 1.1 * len(c_vals), 1.4 + 0.8 * len(r_vals)))
    im = ax.imshow(np.ma.masked_invalid(matrix), cmap="viridis_r", origin="lower")
    ax.set_xticks(range(len(c_vals)), [str(c) for c in c_vals])
    ax.set_yticks(range(len(r_vals)), [str(r) for r in r_vals])
    ax.set_xlabel(col_key)
    ax.set_ylabel(row_key)
    finite = matrix[np.isfinite(matrix)]
    mid = (finite.min() + finite.max()) / 2 if finite.size else 0.0
    for i in range(len(r_vals)):
        for j in range(len(c_vals)):
            text = f"{matrix[i, j]:.4g}" if np.isfinite(matrix[i, j]) else "no run"
            ax.text(
                j,
                i,
                text,
                ha="center",
                va="center",
                fontsize=9,
                color="white" if np.isfinite(matrix[i, j]) and matrix[i, j] > mid else "black",
            )
    fig.colorbar(im, ax=ax, label=metric, shrink=0.85)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def fetch_runs(
    experiment: str, metric: str, tracking_uri: str, stat: str = "last", run_ids: Sequence[str] | None = None
) -> list[RunRow]:
    """The runs of ``experiment`` (or just ``run_ids``) with their params and the value of ``metric``."""
    import mlflow
    from mlflow.exceptions import MlflowException

    client = mlflow.MlflowClient(tracking_uri=tracking_uri)
    exp = client.get_experiment_by_name(experiment)
    if exp is None:
        names = sorted(e.name for e in client.search_experiments())
        raise CompareError(
            f"no MLflow experiment {experiment!r} in {tracking_uri} (experiments: {', '.join(names) or 'none'})"
        )
    if run_ids:
        runs = []
        for rid in run_ids:
            try:
                runs.append(client.get_run(rid))
            except MlflowException:
                raise CompareError(f"run id {rid!r} is not in {tracking_uri}") from None
            if runs[-1].info.experiment_id != exp.experiment_id:
                raise CompareError(f"run {rid} belongs to another experiment than {experiment!r}")
    else:
        runs = client.search_runs([exp.experiment_id], max_results=10000)
    if not runs:
        raise CompareError(f"MLflow experiment {experiment!r} has no runs (train one: dvc repro train, or a sweep)")
    with_metric = [r for r in runs if metric in r.data.metrics]
    if not with_metric:
        available = sorted({k for r in runs for k in r.data.metrics})
        raise CompareError(
            f"no run of {experiment!r} logged metric {metric!r}; metrics logged: "
            f"{', '.join(available[:40]) or 'none'}{' ...' if len(available) > 40 else ''}"
        )
    rows = []
    for r, params in _with_training_params(client, with_metric):
        if stat == "last":
            value = float(r.data.metrics[metric])
        elif stat in ("min", "max"):
            history = [m.value for m in client.get_metric_history(r.info.run_id, metric)]
            value = float(min(history) if stat == "min" else max(history))
        else:
            raise CompareError(f"--stat must be last, min or max, not {stat!r}")
        rows.append(RunRow(r.info.run_id, r.info.run_name or "", r.info.status, params, value))
    return rows


def _with_training_params(client, runs: list) -> list[tuple[object, dict[str, str]]]:
    """``(run, params)`` of each run: an evaluation run (nested under its training run by
    ``mlflow.parentRunId``) carries no params and gets its training run's; of several evaluations of one
    training run only the latest counts."""
    latest: dict[str, object] = {}
    out = []
    for r in runs:
        parent = r.data.tags.get("mlflow.parentRunId")
        if not parent:
            out.append((r, dict(r.data.params)))
        elif parent not in latest or r.info.start_time > latest[parent].info.start_time:
            latest[parent] = r
    for parent, r in latest.items():
        out.append((r, {**client.get_run(parent).data.params, **r.data.params}))
    return out


def metric_key(metric: str, split: str = "test") -> str:
    """The MLflow metric name of ``metric``: an MLflow name (``val/recon``) as it is, a dotted key of
    ``reports/metrics.json`` (``claims.C3.tests.enc_abs_rho.value``) as the evaluate stage logs it for ``split``."""
    if "/" in metric or "." not in metric:
        return metric
    return f"eval/{split}/" + metric.replace(".", "/")


def compare(
    experiment: str,
    metric: str,
    tracking_uri: str,
    out_dir: Path,
    row_key: str = "model.latent_dim",
    col_key: str = "model.filter_width",
    stat: str = "last",
    agg: str = "min",
    run_ids: Sequence[str] | None = None,
) -> dict[str, Path]:
    """Write the CSV, markdown and heatmap of ``metric`` for ``experiment``; returns their paths."""
    from walkvae.files import atomic_write_text

    rows = fetch_runs(experiment, metric, tracking_uri, stat, run_ids)
    pivoted = pivot(rows, row_key, col_key, agg)
    stem = f"{experiment}__{metric}".replace("/", "_").replace(" ", "_")
    paths = {"csv": out_dir / f"{stem}.csv", "md": out_dir / f"{stem}.md", "png": out_dir / f"{stem}.png"}
    atomic_write_text(paths["csv"], runs_csv(rows, metric, [row_key, col_key]))
    atomic_write_text(paths["md"], markdown(rows, metric, row_key, col_key, pivoted, experiment, stat, agg))
    heatmap_png(pivoted, row_key, col_key, metric, f"{experiment}: {metric} ({len(rows)} runs)", paths["png"])
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", required=True, help="MLflow experiment name")
    parser.add_argument(
        "--metric",
        default="val/recon",
        help="MLflow metric (default: val/recon) or a dotted metrics.json key, e.g. claims.C3.tests.enc_abs_rho.value",
    )
    parser.add_argument("--split", default="test", help="evaluated split of a dotted metrics.json key (default: test)")
    parser.add_argument("--rows", default="model.latent_dim", help="param for the heatmap rows")
    parser.add_argument("--cols", default="model.filter_width", help="param for the heatmap columns")
    parser.add_argument("--stat", default="last", choices=["last", "min", "max"], help="value per run")
    parser.add_argument("--agg", default="min", choices=["min", "max", "mean"], help="value per cell")
    parser.add_argument("--runs", default=None, help="comma-separated run ids (default: every run)")
    parser.add_argument("--tracking-uri", default=None, help="default: $MLFLOW_TRACKING_URI or the project's sqlite db")
    parser.add_argument("--out", default="reports/compare", help="output folder")
    args = parser.parse_args(argv)
    from walkvae.tracking import tracking_uri

    try:
        paths = compare(
            args.experiment,
            metric_key(args.metric, args.split),
            tracking_uri(args.tracking_uri),
            Path(args.out),
            args.rows,
            args.cols,
            args.stat,
            args.agg,
            args.runs.split(",") if args.runs else None,
        )
    except CompareError as err:
        print(f"compare: {err}", file=sys.stderr)
        return 2
    print(Path(paths["md"]).read_text())
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
