"""python -m walkvae.runs: finding the jobs of a multirun, and the claims summary over seeds."""

from __future__ import annotations

import json

import numpy as np
import pytest

from walkvae import runs
from walkvae.compare import metric_key


def _job(root, name, c3_value, status, effects):
    job = root / name
    (job / "vae").mkdir(parents=True)
    (job / "vae" / "config.json").write_text("{}")
    generation = {
        f"slider_{k + 1}": {f: {"change_sd": float(v)} for f, v in zip(runs.EFFECT_FACTORS, row, strict=True)}
        for k, row in enumerate(effects)
    }
    metrics = {
        "codes": {"vae_sliders": {"generation": generation, "roles": {"left": 1, "right": 2, "turning": 3}}},
        "claims": {
            "C3": {"status": status, "tests": {"enc_abs_rho": {"value": c3_value, "pass": c3_value >= 0.7}}},
            "C1": {"status": "not_identifiable", "tests": {}},
            "summary": {"n_pass": 1},
            "by_code": {"pca5": {"C3": {"status": "fail"}}},
        },
    }
    (job / "reports").mkdir()
    (job / "reports" / "metrics.json").write_text(json.dumps(metrics))
    return job


def test_summary_over_seeds(tmp_path):
    effects = np.eye(3, 4)
    _job(tmp_path, "0", 0.8, "pass", effects)
    other = effects * [[-2.0], [1.0], [1.0]]  # the left slider flipped and stronger: the same effect
    other[2] = [0, 0, 1, 1]  # the turning slider also changes speed: 45° off
    _job(tmp_path, "1", 0.6, "fail", other)
    files = [j / "reports" / "metrics.json" for j in runs.model_jobs(tmp_path)]
    summary = runs.summarize(files)
    assert list(summary["status"]["C3"].values()) == ["pass", "fail"]
    assert summary["status"]["C6"] == {str(tmp_path / "0"): "not_measured", str(tmp_path / "1"): "not_measured"}
    value = summary["values"]["C3.tests.enc_abs_rho.value"]
    assert value["mean"] == pytest.approx(0.7) and value["sd"] == pytest.approx(np.std([0.8, 0.6], ddof=1))
    assert summary["values"]["C3.tests.enc_abs_rho.pass"]["mean"] == pytest.approx(0.5)
    angles = summary["effect_angles_deg"]["0 vs 1"]
    assert angles["left"] == pytest.approx(0.0, abs=1e-6) and angles["turning"] == pytest.approx(45.0)
    assert "| C3 | pass | fail |" in runs.summary_markdown(summary)


def test_no_model_and_unevaluated_jobs_are_clear_errors(tmp_path, capsys):
    assert runs.main(["summary", str(tmp_path)]) == 2
    assert "no job folder with a trained model" in capsys.readouterr().err
    (tmp_path / "3" / "vae").mkdir(parents=True)
    (tmp_path / "3" / "vae" / "config.json").write_text("{}")
    assert runs.main(["summary", str(tmp_path)]) == 2
    assert "not evaluated yet" in capsys.readouterr().err


def test_compare_takes_a_dotted_metrics_key():
    assert metric_key("val/recon") == "val/recon"
    assert metric_key("claims.C3.tests.enc_abs_rho.value") == "eval/test/claims/C3/tests/enc_abs_rho/value"
    assert metric_key("recon.mpjpe_cm", "val") == "eval/val/recon/mpjpe_cm"
