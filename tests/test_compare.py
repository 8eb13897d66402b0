"""Sweep comparison from an MLflow experiment, and analysis logging into an existing run."""

from __future__ import annotations

import numpy as np
import pytest

from walkvae import compare, tracking

pytestmark = pytest.mark.slow  # an sqlite MLflow store


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    import mlflow

    root = tmp_path_factory.mktemp("mlflow")
    uri = f"sqlite:///{root / 'mlflow.db'}"
    client = mlflow.MlflowClient(tracking_uri=uri)
    exp = client.create_experiment("sweep", artifact_location=(root / "mlruns").as_uri())
    client.create_experiment("empty", artifact_location=(root / "mlruns").as_uri())
    ids = {}
    for latent in (10, 20):
        for width in (9, 25):
            for seed in (0, 1):
                run = client.create_run(exp, run_name=f"c{latent}_w{width}_s{seed}")
                client.log_param(run.info.run_id, "model.latent_dim", latent)
                client.log_param(run.info.run_id, "model.filter_width", width)
                for epoch, value in enumerate([1.0, 0.5, 0.6]):
                    client.log_metric(
                        run.info.run_id, "val/recon", value * 20 / latent + width / 100 + seed, step=epoch
                    )
                client.set_terminated(run.info.run_id)
                ids[(latent, width, seed)] = run.info.run_id
    return uri, ids, root


def test_table_and_heatmap_over_latent_dim_and_filter_width(store, tmp_path):
    uri, ids, _ = store
    paths = compare.compare("sweep", "val/recon", uri, tmp_path)
    assert all(p.is_file() and p.stat().st_size > 0 for p in paths.values())
    rows = compare.fetch_runs("sweep", "val/recon", uri)
    r_vals, c_vals, matrix, counts = compare.pivot(rows, "model.latent_dim", "model.filter_width")
    assert r_vals == [10, 20] and c_vals == [9, 25]
    # last value 0.6 * 20 / latent + width / 100, min over the two seeds (seed 0)
    assert matrix == pytest.approx(np.array([[1.29, 1.45], [0.69, 0.85]]))
    assert counts.tolist() == [[2, 2], [2, 2]]
    best = compare.pivot(
        compare.fetch_runs("sweep", "val/recon", uri, stat="min"), "model.latent_dim", "model.filter_width"
    )[2]
    assert best[0, 0] == pytest.approx(0.5 * 2 + 0.09)
    text = paths["md"].read_text()
    assert "| 10 | 1.29 (n=2) | 1.45 (n=2) |" in text
    assert len(paths["csv"].read_text().strip().splitlines()) == 1 + 8


def test_clear_errors(store, tmp_path):
    uri, ids, _ = store
    with pytest.raises(compare.CompareError, match="has no runs"):
        compare.compare("empty", "val/recon", uri, tmp_path)
    with pytest.raises(compare.CompareError, match="no MLflow experiment 'nope'.*sweep"):
        compare.compare("nope", "val/recon", uri, tmp_path)
    with pytest.raises(compare.CompareError, match="metrics logged: val/recon"):
        compare.compare("sweep", "val/kl", uri, tmp_path)
    with pytest.raises(compare.CompareError, match="run id 'deadbeef' is not in"):
        compare.compare("sweep", "val/recon", uri, tmp_path, run_ids=["deadbeef"])
    with pytest.raises(compare.CompareError, match="lack param 'model.channels'"):
        compare.compare("sweep", "val/recon", uri, tmp_path, row_key="model.channels")
    assert compare.main(["--experiment", "empty", "--tracking-uri", uri, "--out", str(tmp_path)]) == 2


def test_log_to_run_adds_metrics_tags_and_artifacts(store, tmp_path):
    import mlflow

    uri, ids, _ = store
    run_id = ids[(20, 25, 0)]
    (tmp_path / "sliders.npz").write_bytes(b"x")
    metrics = tracking.numeric_metrics(
        {"recon": {"mpjpe_cm": 3.5, "bad": float("nan")}, "kl": [0.1, 0.2]}, "eval/test/"
    )
    assert metrics == {"eval/test/recon/mpjpe_cm": 3.5, "eval/test/kl/00": 0.1, "eval/test/kl/01": 0.2}
    tracking.log_to_run(run_id, uri, metrics, {"analysis.pca.n_components": 3}, [tmp_path / "sliders.npz"], "model_dir")
    client = mlflow.MlflowClient(tracking_uri=uri)
    run = client.get_run(run_id)
    assert run.data.metrics["eval/test/recon/mpjpe_cm"] == 3.5
    assert run.data.tags["analysis.pca.n_components"] == "3"
    assert [a.path for a in client.list_artifacts(run_id, "model_dir")] == ["model_dir/sliders.npz"]
    with pytest.raises(LookupError, match="not in the tracking store"):
        tracking.log_to_run("0" * 32, uri, metrics)
