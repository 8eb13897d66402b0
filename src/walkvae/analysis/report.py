"""The evaluate stage end to end: load the model dir, compute the metrics, draw the figures, log to MLflow."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from walkvae import tracking
from walkvae.analysis import plots
from walkvae.analysis.evaluate import Body, EvalConfig, EvalResult, evaluate, integrate_all
from walkvae.analysis.latent import correlation_matrix
from walkvae.analysis.pca import Sliders, load_sliders, sliders_to_latent
from walkvae.analysis.windows import load_windows
from walkvae.common_skeleton import common_skeleton, require_common
from walkvae.config import section
from walkvae.features import local_frame as lf
from walkvae.features.windows import FeatureConfig
from walkvae.files import atomic_write_json, atomic_write_text, file_sha256
from walkvae.models import directory
from walkvae.sections import strict_section

#: Figures written into the plots folder (DVC plots; also MLflow artifacts).
FIGURES = {
    "loss": "loss_curves.png",
    "grid": "slider_grid_first_pose.png",
    "strips": "slider_strips.png",
    "scatter": "slider_vs_proxy.png",
    "corr": "latent_correlation.png",
    "spearman": "slider_proxy_spearman.png",
    "gif": "slider_extremes.gif",
    "sweeps": "slider_sweeps.png",
    "pca5_sweeps": "pca5_sweeps.png",
    "phase": "phase_circle.png",
}
#: Units of the factors in the figures.
UNITS = {
    "step_left": "m",
    "step_right": "m",
    "turning": "deg/s",
    "cadence": "steps/s",
    "speed": "m/s",
    "step_mean": "m",
    "step_asym": "m",
}


def parents_from_skeleton(skeleton: Mapping) -> list[int]:
    """Parent indices of the common skeleton's joints (the features' order) from the ``skeleton`` config
    section, which must be the common skeleton (:func:`walkvae.common_skeleton.require_common`)."""
    _, parents, _ = require_common(skeleton, "params.yaml skeleton")
    return parents.tolist()


def resting_setting(sliders: Sliders) -> tuple[np.ndarray, str]:
    """``([K], what it is)``: every slider at 0, but where the sliders have a phase dial the phase on it at
    0° (cos = radius, sin = 0): a walk's phase is never the circle's centre, where a decoded clip hardly
    steps. The figures sweep one or two sliders from it."""
    out = np.zeros(sliders.n_sliders)
    if sliders.phase_radius is None:
        return out, "the others 0"
    out[sliders.phase_columns[0]] = sliders.phase_radius
    return out, "the others 0, the stride phase on its dial at 0°"


def body_from_params(params: Mapping) -> Body:
    """The :class:`Body` (fps, parents, joint roles, contact thresholds) of the composed params."""
    fcfg = FeatureConfig.from_config(section(params, "features"))
    return Body(
        fps=fcfg.fps,
        parents=parents_from_skeleton(section(params, "skeleton")),
        roles=lf.JointRoles.from_names(common_skeleton().names, fcfg.roles),
        contacts=fcfg.contacts,
    )


@dataclass(frozen=True)
class Paths:
    model_dir: Path
    windows: Path
    stats: Path
    sliders: Path
    metrics: Path
    plots: Path
    ae_model_dir: Path | None = None
    claims_table: Path | None = None


#: The numbers a person compares between runs (``reports/headline.json``, the DVC metric of the evaluate
#: stage): headline key -> dotted key in ``metrics.json``. The claims come on top, 1 pass / 0 otherwise.
HEADLINE = {
    "recon.mpjpe_local_cm": "recon.mpjpe_local_cm",
    "recon.mpjpe_cm": "recon.mpjpe_cm",
    "ae.mpjpe_local_cm": "baseline.ae.mpjpe_local_cm",
    "pca_full_5.mpjpe_local_cm": "baseline.pca_full_5.mpjpe_local_cm",
    "latent.kl_total": "latent.kl_total",
    "latent.active_units": "latent.active_units",
    "latent.total_correlation": "latent.total_correlation",
    "sliders.mig": "disentanglement.vae_sliders.mig",
    "sliders.sap_excess": "disentanglement.vae_sliders.sap_excess",
    "sliders.true_mig_excess": "disentanglement_true.vae_sliders.mig_excess",
    "generated.foot_skating_cm_s": "quality.generated.foot_skating_cm_s",
}


def headline(metrics: Mapping) -> dict:
    """The dozen numbers of ``metrics`` a person compares (:data:`HEADLINE`) and every claim as 1 (pass) or
    0, with the counts of each status; a number the evaluation does not have is ``None``."""

    def get(dotted: str):
        node = metrics
        for part in dotted.split("."):
            if not isinstance(node, Mapping) or part not in node:
                return None
            node = node[part]
        return node if isinstance(node, (int, float)) and not isinstance(node, bool) else None

    out: dict = {}
    for key, dotted in HEADLINE.items():
        group, name = key.split(".", 1)
        out.setdefault(group, {})[name] = get(dotted)
    summary = (metrics.get("claims") or {}).get("summary") or {}
    claims = {claim: int(status == "pass") for claim, status in (summary.get("status") or {}).items()}
    claims.update({k: v for k, v in summary.items() if k.startswith("n_")})
    return {"claims": claims, **out}


def headline_path(metrics_file: Path) -> Path:
    """``headline.json`` beside ``metrics.json``."""
    return Path(metrics_file).with_name("headline.json")


def load_model(model_dir: Path, stats: Path):
    """``walkvae.models.directory.load_trained`` after checking the model was trained on these normaliser stats."""

    directory.check_stats(model_dir, stats)
    return directory.load_trained(model_dir)


def run_evaluation(
    paths: Paths,
    body: Body,
    cfg: EvalConfig,
    plot_cfg: Mapping,
    fail_on_nan: bool = False,
    artifact_path: str | None = None,
    tracking_uri: str | None = None,
    log: Callable[[str], None] = print,
) -> dict:
    """Evaluate, write ``metrics.json``, its :func:`headline` and the figures, log them to an MLflow run of
    their own nested under the model's training run (:func:`log_evaluation`); the metrics."""
    from walkvae.features.normalize import Normalizer

    model = load_model(paths.model_dir, paths.stats)
    ae = load_model(paths.ae_model_dir, paths.stats) if paths.ae_model_dir else None
    normalizer = Normalizer.load(paths.stats)
    sliders = load_sliders(paths.sliders)
    if sliders.latent_dim != getattr(model, "latent_dim", sliders.latent_dim):
        raise ValueError(
            f"{paths.sliders}: sliders are for a {sliders.latent_dim}-d latent, "
            f"the model in {paths.model_dir} has {model.latent_dim}: rerun the pca stage"
        )
    windows = load_windows(paths.windows)  # X, split, source, clip, and the true factors where there are any
    result = evaluate(model, normalizer, sliders, windows, body, cfg, ae_model=ae, log=log)
    result.metrics["sliders"]["file_sha256"] = file_sha256(paths.sliders)  # the app's measured labels check it
    _, figure_errors = make_figures(result, model, normalizer, sliders, body, paths, plot_cfg, log)
    result.metrics["failed_metrics"] += figure_errors
    atomic_write_json(paths.metrics, result.metrics)
    atomic_write_json(headline_path(paths.metrics), headline(result.metrics))
    log(f"evaluate: wrote {paths.metrics} and {headline_path(paths.metrics).name}")
    if paths.claims_table is not None and result.metrics.get("claims"):
        atomic_write_text(paths.claims_table, claims_markdown(result.metrics["claims"], result.metrics))
        log(f"evaluate: wrote {paths.claims_table}")
    for failure in result.metrics["failed_metrics"]:
        print(f"evaluate: metric FAILED {failure['key']}: {failure['reason']}", file=sys.stderr)

    log_evaluation(paths, result.metrics, cfg.splits, tracking_uri, log)
    if fail_on_nan and result.metrics["failed_metrics"]:
        raise RuntimeError(f"{len(result.metrics['failed_metrics'])} metric(s) failed (see {paths.metrics})")
    return result.metrics


def log_evaluation(paths: Paths, metrics: Mapping, splits: Sequence[str], tracking_uri: str | None = None,
                   log: Callable[[str], None] = print) -> str | None:
    """Log an evaluation to its own MLflow run, nested under the model's training run (the run the model
    directory records) and tagged with the evaluated windows (path and DVC hash) and the code: evaluating
    the model again, or on other data, adds a run beside it. The metrics (``eval/<split>/…``), the reports
    and the figures (artifacts under ``evaluation/``); returns the run id (None when the model directory
    records no run)."""
    parent = directory.find_run_id(paths.model_dir)
    if not parent:
        log(f"evaluate: {paths.model_dir} records no MLflow run id; nothing logged to MLflow")
        return None
    uri = directory.find_tracking_uri(paths.model_dir) or tracking_uri
    split_names = set(splits[1:])
    top = {k: v for k, v in metrics.items() if k not in split_names}
    numbers = tracking.numeric_metrics(top, f"eval/{splits[0]}/", bools=True)
    for name in split_names & set(metrics):
        numbers.update(tracking.numeric_metrics(metrics[name], f"eval/{name}/"))
    lineage = tracking.windows_lineage(paths.windows)
    tags = {**lineage, **tracking.source_tags(), "model_dir": str(paths.model_dir), "evaluates": parent}
    run_id = tracking.start_child_run(parent, uri, run_name="evaluate", tags=tags)
    import mlflow

    client = mlflow.MlflowClient(tracking_uri=uri)
    try:
        if "data.windows.md5" in lineage:
            tracking.log_dataset(client, run_id, paths.windows, lineage["data.windows.md5"], context="evaluation")
        tracking.log_to_run(
            run_id, uri, numbers, {"eval.failed_metrics": len(metrics["failed_metrics"])},
            [p for p in (paths.metrics, headline_path(paths.metrics), paths.claims_table, paths.plots)
             if p is not None and p.exists()],
            artifact_path="evaluation",
        )
    except BaseException:
        client.set_terminated(run_id, "FAILED")
        raise
    client.set_terminated(run_id, "FINISHED")
    log(f"evaluate: logged {len(numbers)} metrics and the figures to MLflow run {run_id} "
        f"(nested under the training run {parent})")
    return run_id


def _encoding(result: EvalResult, code: str) -> dict:
    return (((result.metrics.get("codes") or {}).get(code) or {}).get("encoding")) or {}


def _fmt(value) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def claims_markdown(claims: Mapping, metrics: Mapping | None = None) -> str:
    """``reports/claims.md``: every claim's verdict and each of its tests (value, 95% interval, threshold)."""
    idf = claims.get("identifiability") or {}
    lines = [
        "# The paper's claims on the held-out windows",
        "",
        f"Code under test: `{claims.get('code')}`; thresholds from `../shared/EVALUATION.md`"
        " (`analysis.evaluate.claims.thresholds`). Intervals: 95% bootstrap (clips for encoding, base settings"
        " for generation).",
        "",
        f"Left/right identifiability: r(step_left, step_right) = {_fmt(idf.get('r_left_right'))} "
        f"(CI {_fmt((idf.get('ci') or [None])[0])} … {_fmt((idf.get('ci') or [None, None])[1])}) over "
        f"{idf.get('n_windows')} windows: {'identifiable' if idf.get('identifiable') else 'NOT identifiable'}.",
        "",
        "| claim | status | test | value | 95% CI | threshold | pass |",
        "|---|---|---|---|---|---|---|",
    ]
    for claim in ("C1", "C2", "C3", "C4", "C5", "C6", "R", "Q"):
        entry = claims.get(claim) or {"status": "not_measured"}
        tests = entry.get("tests") or {}
        status = entry["status"] + (f" (slider {entry['slider']})" if "slider" in entry else "")
        if not tests:
            extra = entry.get("reason") or ", ".join(
                f"{c}: {r.get(claims.get('code'))} vs pca5 {r.get('pca5')}"
                for c, r in (entry.get("per_claim") or {}).items()
            )
            lines.append(f"| {claim} | {status} | {extra} | | | | |")
        for i, (name, t) in enumerate(tests.items()):
            ci = t.get("ci") or [None, None]
            lines.append(
                f"| {claim if i == 0 else ''} | {status if i == 0 else ''} | {name} | {_fmt(t['value'])} | "
                f"{_fmt(ci[0])} … {_fmt(ci[1])} | {t['threshold']} | {'yes' if t['pass'] else 'no'} |"
            )
    lines += [
        "",
        "## C1–C4 for every code",
        "",
        "| code | reading | roles (left, right, turning) | C1 | C2 | C3 | C4 |",
        "|---|---|---|---|---|---|---|",
    ]
    for code, entry in (claims.get("by_code") or {}).items():
        if not entry:
            continue
        roles = entry.get("roles") or {}
        lines.append(
            f"| {code} | {entry.get('reading')} | {roles.get('left')}, {roles.get('right')}, "
            f"{roles.get('turning')} | " + " | ".join(entry[c]["status"] for c in ("C1", "C2", "C3", "C4")) + " |"
        )
    metrics = metrics or {}
    for key, title in (("disentanglement", "Disentanglement against the measured factors (held out)"),
                       ("disentanglement_true", "Disentanglement against the true factors (held out, the clip as "
                                                "the sample)")):  # fmt: skip
        if metrics.get(key):
            lines += ["", f"## {title}", "", *disentanglement_rows(metrics[key])]
    if metrics.get("calibration"):
        lines += ["", "## Calibrated sliders: the factor asked for against the decoded one (m, deg/s)", "",
                  "| factor | slider | MAE | bias | slope | R² | settings |",
                  "|---|---|---|---|---|---|---|"]  # fmt: skip
        lines += [f"| {factor} | {c['slider']} | {_fmt(c['mae'])} | {_fmt(c['bias'])} | {_fmt(c['slope'])} | "
                  f"{_fmt(c['r2'])} | {c['n']} |" for factor, c in metrics["calibration"].items()]  # fmt: skip
    return "\n".join(lines) + "\n"


def disentanglement_rows(block: Mapping) -> list[str]:
    """The table of a ``disentanglement`` block: MIG and SAP with their null, DCI, per code."""
    rows = ["| code | factors | MIG | MIG null95 | MIG excess | SAP | SAP excess | DCI D | DCI I |",
            "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for code, d in block.items():
        if d and "mig" in d:
            dci = d.get("dci") or {}
            rows.append(
                f"| {code} | {len(d['factors'])} | {_fmt(d['mig'])} | {_fmt(d['mig_null95'])} | "
                f"{_fmt(d['mig_excess'])} | {_fmt(d['sap'])} | {_fmt(d['sap_excess'])} | "
                f"{_fmt(dci.get('disentanglement'))} | {_fmt(dci.get('informativeness'))} |"
            )
    return rows


#: ``analysis.evaluate.plots_cfg``: the slider values of the grid figure, the frames of the strips, the
#: slider value of the GIF's extremes and its frame rate.
PLOT_KEYS = ("grid_values", "strip_frames", "gif_fps", "gif_extreme")


def make_figures(
    result: EvalResult,
    model,
    normalizer,
    sliders: Sliders,
    body: Body,
    paths: Paths,
    plot_cfg: Mapping,
    log: Callable[[str], None] = print,
) -> tuple[dict[str, str], list[dict[str, str]]]:
    """Draw every figure into ``paths.plots``; ``({figure: path}, [{"key", "reason"} of figures that failed])``."""
    from walkvae.analysis.encoding import decode

    plot_cfg = strict_section(plot_cfg, PLOT_KEYS, "analysis.evaluate.plots_cfg")
    out_dir = paths.plots
    out_dir.mkdir(parents=True, exist_ok=True)
    names = common_skeleton().names
    values = [float(v) for v in plot_cfg["grid_values"]]
    frames = [int(f) for f in plot_cfg["strip_frames"]]
    k = sliders.n_sliders
    written: dict[str, str] = {}
    errors: list[dict[str, str]] = []

    def positions_of(settings: np.ndarray) -> np.ndarray:
        feats = normalizer.invert(decode(model, sliders_to_latent(sliders, settings)))
        return integrate_all(feats, body.fps)

    def attempt(key: str, fn) -> None:
        try:
            fn(out_dir / FIGURES[key])
            written[key] = str(out_dir / FIGURES[key])
        except Exception as err:  # noqa: BLE001 — one figure failing must not lose the metrics
            log(f"evaluate: figure {FIGURES[key]} failed: {type(err).__name__}: {err}")
            errors.append({"key": f"figures.{FIGURES[key]}", "reason": f"{type(err).__name__}: {err}"})

    history_file = paths.model_dir / directory.MODEL_FILES["history"]

    def loss(path):
        from walkvae.models.plots import plot_loss_curves

        if not history_file.is_file():
            raise FileNotFoundError(f"{history_file}: no training history")
        plot_loss_curves(json.loads(history_file.read_text()), path)

    rest, others = resting_setting(sliders)

    def grid(path):
        settings = np.tile(rest, (len(values), len(values), 1))
        settings[..., 0] = np.asarray(values)[None, :]
        settings[..., 1] = np.asarray(values)[:, None]
        pos = positions_of(settings.reshape(-1, k))[:, 0]
        plots.pose_grid(pos.reshape(len(values), len(values), *pos.shape[1:]), values, body.parents, names, path,
                        others=others)  # fmt: skip

    def strips(path):
        settings = np.tile(rest, (k, len(values), 1))
        for s in range(k):
            settings[s, :, s] = values
        pos = positions_of(settings.reshape(-1, k))
        plots.slider_strips(pos.reshape(k, len(values), *pos.shape[1:]), values, frames, body.parents, names, path,
                            others)  # fmt: skip

    def scatter(path):
        rho = {k: {f: v.get(f"rho_{f}") for f in UNITS} for k, v in _encoding(result, "vae_sliders").items()}
        shown = {f: result.factors[f] for f in ("step_left", "step_right", "turning", "cadence", "speed")}
        plots.slider_proxy_scatter(result.slider_values, shown, path, rho)

    def corr(path):
        c = result.mu.shape[1]
        plots.heatmap(
            correlation_matrix(result.mu),
            path,
            [f"z{i}" for i in range(c)],
            [f"z{i}" for i in range(c)],
            "Correlation of the latent means μ (test windows)",
        )

    def spearman(path):
        factors = ["step_left", "step_right", "turning", "cadence", "speed", "step_mean", "step_asym"]
        rows, labels = [], []
        for code, tag in (("vae_sliders", "slider"), ("pca5", "PCA-5 #")):
            for name, entry in _encoding(result, code).items():
                rows.append([entry.get(f"rho_{f}") for f in factors] + [entry.get("rho_signed_lead")])
                labels.append(f"{tag} {name.split('_')[-1]}" if code == "pca5" else name.replace("_", " "))
        matrix = np.array([[np.nan if v is None else v for v in row] for row in rows], dtype=float)
        plots.heatmap(
            matrix,
            path,
            labels,
            [*factors, "lead (signed)"],
            "Spearman ρ with the factors, held-out windows (|slider| for steps)",
            annotate=True,
        )

    def sweeps(path, code="vae_sliders"):
        ev = result.evidence.get(code)
        if ev is None:
            raise ValueError(f"no generation sweeps of {code} (see failed_metrics)")
        role_of = {k: role for role, k in ev.roles.items()}
        labelled = {f"{code} slider {k + 1} ({role_of[k]})": sw for k, sw in ev.sweeps.items()}
        bases = len(next(iter(ev.sweeps.values()))["turning"])
        plots.slider_sweeps(
            labelled,
            result.sweep_values,
            ["step_left", "step_right", "turning", "cadence"],
            UNITS,
            path,
            f"{code}: decoded factors against each slider, {bases} random settings of the others",
        )

    def phase(path):
        plots.phase_circle(
            result.slider_values,
            result.factors["phase"],
            path,
            "VAE sliders 1-2 of the held-out windows, coloured by the stride phase",
        )

    def gif(path):
        ext = float(plot_cfg["gif_extreme"])
        settings = np.zeros((2 * k, k))
        labels = []
        for s in range(k):
            settings[s, s], settings[k + s, s] = -ext, ext
        labels = [f"slider {s + 1} = {-ext:+.0f}" for s in range(k)] + [
            f"slider {s + 1} = {ext:+.0f}" for s in range(k)
        ]
        pos = positions_of(settings)
        plots.clip_gif(
            list(pos),
            labels,
            body.parents,
            names,
            path,
            fps=body.fps,
            gif_fps=float(plot_cfg["gif_fps"]),
            columns=k,
        )

    for key, fn in (
        ("loss", loss),
        ("grid", grid),
        ("strips", strips),
        ("scatter", scatter),
        ("corr", corr),
        ("spearman", spearman),
        ("gif", gif),
        ("sweeps", sweeps),
        ("pca5_sweeps", lambda path: sweeps(path, "pca5")),
        ("phase", phase),
    ):
        attempt(key, fn)
    log(f"evaluate: {len(written)} of {len(FIGURES)} figures in {out_dir}")
    return written, errors
