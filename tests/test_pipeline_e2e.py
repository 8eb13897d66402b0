"""The whole DVC pipeline, end to end, in a copy of the project: on the synthetic set (no mocap files, the
README's main job at smoke size) and on real CMU walks."""

from __future__ import annotations

import difflib
import json
import math
import re
import subprocess

import numpy as np
import pytest

from conftest import run_in_copy, run_pipeline_copy
from walkvae.models.directory import load_trained

pytestmark = pytest.mark.slow

REQUIRED_KEYS = [
    "recon.mpjpe_cm",
    "recon.mpjpe_local_cm",
    "baseline.pca_full_5.mpjpe_cm",
    "baseline.pca_full_20.mpjpe_cm",
    "latent.active_units",
    "latent.total_correlation",
    "latent.mean_abs_offdiag_corr",
    "disentanglement.latents.mig",
    "disentanglement.latents.mig_null95",
    "disentanglement.vae_sliders.sap_excess",
    "disentanglement.pca5.dci.disentanglement",
    "quality.generated.foot_skating_cm_s",
    "stability.max_angle_deg",
    "claims.identifiability.r_left_right",
    "claims.C3.tests.gen_change_sd.value",
    "claims.C3.tests.enc_abs_rho.value",
    "claims.summary.n_pass",
]


def lookup(tree: dict, dotted: str):
    for part in dotted.split("."):
        tree = tree[part]
    return tree


def check_pipeline_outputs(root) -> dict:
    metrics = json.loads((root / "reports" / "metrics.json").read_text())
    for key in REQUIRED_KEYS:
        value = lookup(metrics, key)
        assert isinstance(value, (int, float)) and math.isfinite(value), (key, value)
    assert len(metrics["latent"]["kl_per_dim"]) == 20
    vae = load_trained(root / "models" / "vae")
    sliders = np.load(root / "models" / "vae" / "sliders.npz")
    # the default slider method: left step, right step, turning and the two stride-phase directions,
    # re-mixed by the decoupling when one of its rounds leaks less than the fitted sliders, then phase-free,
    # with the phase on a dial of the training windows' radius, each step turned by the phase (phase-coupled,
    # where there are windows enough), and straightened where a round bends less
    assert re.fullmatch(r"regression(\+decoupled)?\+phase-free(\+phase-coupled)?(\+straightened)?",
                        str(sliders["method"]))
    if "+phase-coupled" in str(sliders["method"]):
        assert sliders["phase_coupling"].shape == (5, 2, vae.latent_dim)
        assert np.isfinite(sliders["phase_coupling"]).all() and np.any(sliders["phase_coupling"][:3] != 0)
    assert sliders["basis"].shape == (5, vae.latent_dim)
    if str(sliders["method"]).endswith("+straightened"):
        assert sliders["curvature"].shape == (5, vae.latent_dim) and np.isfinite(sliders["curvature"]).all()
    assert 0.5 < float(sliders["phase_radius"]) < 3.0
    roles = {effect["role"] for effect in metrics["claims"]["effects"].values()}  # what the app labels with
    assert roles == {"left", "right", "turning"}
    for name in ("loss_curves.png", "slider_grid_first_pose.png", "retarget.png", "slider_sweeps.png"):
        assert (root / "reports" / "plots" / name).stat().st_size > 10_000, name
    claims = (root / "reports" / "claims.md").read_text()
    for claim in ("C1", "C2", "C3", "C4", "C5", "C6", "R", "Q"):
        assert f"| {claim} | {metrics['claims']['summary']['status'][claim]}" in claims, claim
    dvc = str(root / ".venv" / "bin" / "dvc")
    shown = subprocess.run([dvc, "metrics", "show", "--json"], cwd=root, capture_output=True, text=True, check=True)
    assert "recon" in shown.stdout
    assert_up_to_date(root)  # every stage is up to date after one repro
    return metrics


def assert_up_to_date(root) -> None:
    status = run_in_copy(root, str(root / ".venv" / "bin" / "dvc"), "status")
    assert "Data and pipelines are up to date" in status, status


def assert_forced_rerun_keeps_the_lock(root, *targets: str) -> None:
    """``dvc repro -f [-s stage …]`` with nothing changed: every output gets the hash it had (dvc.lock is
    byte for byte the same) and no stage downstream of a re-run one has a changed dep (``dvc status``)."""
    before = (root / "dvc.lock").read_text()
    run_in_copy(root, str(root / ".venv" / "bin" / "dvc"), "repro", "-f", *(["-s", *targets] if targets else []))
    after = (root / "dvc.lock").read_text()
    diff = "".join(difflib.unified_diff(before.splitlines(True), after.splitlines(True), "before", "after"))
    assert after == before, f"re-running {' '.join(targets) or 'every stage'} changed dvc.lock:\n{diff[:6000]}"
    assert_up_to_date(root)


def test_pipeline_on_the_synthetic_set(tmp_path):
    root = run_pipeline_copy(tmp_path, ["experiment=smoke"])
    metrics = check_pipeline_outputs(root)
    assert "+phase-coupled" in str(np.load(root / "models" / "vae" / "sliders.npz")["method"])  # the default
    # the fitted sliders' regression steps on two halves of the training clips (too few windows on CMU's eight)
    halves = metrics["stability"]["regression_halves"]
    assert set(halves["angles_deg"]) == {"step_left", "step_right", "turning"}
    assert 0.0 <= halves["max_angle_deg"] <= 180.0 and len(halves["subspace_angles_deg"]) == 3
    truth = metrics["disentanglement_true"]
    assert truth["vae_sliders"]["factors"][0] == "true_step_left"
    assert {"latents", "vae_sliders", "pca5"} <= set(truth)
    # The factors measured on each window alone recover the generator's factors.
    assert truth["measured_vs_true"]["step_left"]["pearson"] > 0.95
    assert truth["measured_vs_true"]["step_left"]["mae"] < 0.02
    assert truth["measured_vs_true"]["turning"]["pearson"] > 0.95
    manifest = json.loads((root / "data" / "ingest" / "manifest.json").read_text())
    assert manifest["totals"]["ok"] == 32
    # Reproducible: one stage re-run alone leaves its downstream stages' deps as they were; every stage
    # run a second time on the same inputs writes outputs with the same hashes (training included).
    assert_forced_rerun_keeps_the_lock(root, "ingest")
    assert_forced_rerun_keeps_the_lock(root)


@pytest.mark.mocap
def test_pipeline_on_real_cmu_walks(cmu_pipeline):
    metrics = check_pipeline_outputs(cmu_pipeline)
    assert "disentanglement_true" not in metrics  # CMU has no true factors
    manifest = json.loads((cmu_pipeline / "data" / "ingest" / "manifest.json").read_text())
    assert manifest["totals"]["ok"] == 8
