"""The Model Registry (a registered model's URI loads in the app like a model directory) and evaluation as
its own MLflow run, nested under the training run and naming the data it evaluated."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

import synthesis_doubles as doubles
from walkvae import cli, compare, tracking
from walkvae.analysis import report
from walkvae.models.directory import resolve, write_untrained
from walkvae.synthesis.decode import load_synthesizer

pytestmark = pytest.mark.slow  # an sqlite MLflow store

TINY = {"n_frames": 61, "n_channels": 66, "latent_dim": 20, "filter_width": 5, "channels": [4, 4, 4],
        "dropout": 0.0, "variational": True}


@pytest.fixture()
def store(tmp_path):
    import mlflow

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    client = mlflow.MlflowClient(tracking_uri=uri)
    exp = client.create_experiment("walkvae", artifact_location=(tmp_path / "mlruns").as_uri())
    return uri, client, exp


def training_run(client, exp: str, model_dir, uri: str, **params) -> str:
    """A finished run as training leaves one: params, the model directory as artifacts, its id recorded."""
    run_id = client.create_run(exp, run_name="train").info.run_id
    for key, value in params.items():
        client.log_param(run_id, key, value)
    (model_dir / "mlflow_run.json").write_text(json.dumps({"run_id": run_id, "tracking_uri": uri}))
    client.log_artifacts(run_id, str(model_dir), "model_dir")
    client.set_terminated(run_id, "FINISHED")
    return run_id


def model_dir(path, seed: int = 0):
    feats = doubles.encode_features(doubles.walker_positions(0.0))
    return write_untrained(path, TINY, feats.mean(0), feats.std(0) + 1e-3, seed=seed)


# ------------------------------------------------------------------------------------------- registry


def test_a_registered_model_loads_by_alias_version_and_run_uri(store, tmp_path):
    uri, client, exp = store
    first = training_run(client, exp, model_dir(tmp_path / "a", seed=0), uri)
    second = training_run(client, exp, model_dir(tmp_path / "b", seed=1), uri)
    assert tracking.register_model(client, "walkvae", f"runs:/{first}/model_dir", first, "pipeline") == "1"
    assert client.get_model_version_by_alias("walkvae", "pipeline").run_id == first
    assert tracking.register_model(client, "walkvae", f"runs:/{second}/model_dir", second, "pipeline") == "2"
    assert client.get_model_version_by_alias("walkvae", "pipeline").run_id == second  # the alias moved on

    assert tracking.run_of_model_uri("models:/walkvae@pipeline", uri) == second
    assert tracking.run_of_model_uri("models:/walkvae/1", uri) == first
    assert tracking.run_of_model_uri(f"runs:/{first}/model", uri) == first
    z = np.array([1.0, -0.5, 0.25])
    by_alias = load_synthesizer(resolve("models:/walkvae@pipeline", uri, tmp_path / "dl1"), threads=None)
    by_run = load_synthesizer(resolve(f"runs:/{second}/model", uri, tmp_path / "dl2"), threads=None)
    local = load_synthesizer(tmp_path / "b", threads=None)
    assert np.allclose(by_alias.clip_from_sliders(z), local.clip_from_sliders(z))
    assert np.allclose(by_run.clip_from_sliders(z), local.clip_from_sliders(z))
    old = load_synthesizer(resolve("models:/walkvae/1", uri, tmp_path / "dl3"), threads=None)
    assert not np.allclose(old.clip_from_sliders(z), local.clip_from_sliders(z))  # version 1: the other model
    assert resolve(tmp_path / "b") == tmp_path / "b"  # a folder stays a folder

    with pytest.raises(LookupError, match="not in the Model Registry"):
        tracking.run_of_model_uri("models:/walkvae@nope", uri)
    with pytest.raises(LookupError, match="not a model URI"):
        tracking.run_of_model_uri("models:/walkvae", uri)


def test_the_app_command_takes_a_model_uri(store, tmp_path, monkeypatch, capsys):
    from walkvae.app import server

    uri, client, exp = store
    run_id = training_run(client, exp, model_dir(tmp_path / "a"), uri)
    tracking.register_model(client, "walkvae", f"runs:/{run_id}/model_dir", run_id, "pipeline")
    served = {}
    monkeypatch.setattr(server, "serve", lambda synth, settings, **kw: served.update(synth=synth, **kw))
    assert cli.main(["app", "--model", "models:/walkvae@pipeline", "--tracking-uri", uri]) == 0
    out = capsys.readouterr().out
    assert "models:/walkvae@pipeline (" in out and served["synth"].clip_from_sliders(np.zeros(3)).shape == (61, 21, 3)
    downloaded = Path(served["worker_spec"]["model_dir"])
    assert downloaded != tmp_path / "a"
    assert (downloaded / "vae.pt").read_bytes() == (tmp_path / "a" / "vae.pt").read_bytes()

    assert cli.main(["app", "--model", "models:/walkvae@nope", "--tracking-uri", uri]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("walkvae app: models:/walkvae@nope: not in the Model Registry") and "\n" not in err


# ----------------------------------------------------------------------------------- evaluation runs


def evaluation_paths(tmp_path, model, windows_bytes: bytes) -> report.Paths:
    windows = tmp_path / f"windows-{hashlib.md5(windows_bytes).hexdigest()[:6]}.npz"
    windows.write_bytes(windows_bytes)
    metrics = tmp_path / "reports" / "metrics.json"
    metrics.parent.mkdir(exist_ok=True)
    metrics.write_text("{}")
    return report.Paths(model_dir=model, windows=windows, stats=model / "stats.npz", sliders=model / "sliders.npz",
                        metrics=metrics, plots=tmp_path / "reports" / "plots")


def test_an_evaluation_is_its_own_run_nested_under_the_training_run(store, tmp_path):
    uri, client, exp = store
    model = model_dir(tmp_path / "vae")
    parent = training_run(client, exp, model, uri)
    first = evaluation_paths(tmp_path, model, b"windows of data set A")
    metrics = {"recon": {"mpjpe_cm": 3.5}, "claims": {"C1": {"pass": True}}, "failed_metrics": [],
               "val": {"recon": {"mpjpe_cm": 2.5}}}
    run_a = report.log_evaluation(first, metrics, ("test", "val"), log=lambda _: None)
    second = evaluation_paths(tmp_path, model, b"windows of data set B")
    run_b = report.log_evaluation(second, {**metrics, "recon": {"mpjpe_cm": 9.0}}, ("test", "val"),
                                  log=lambda _: None)
    assert len({parent, run_a, run_b}) == 3

    for run_id, paths, mpjpe in ((run_a, first, 3.5), (run_b, second, 9.0)):
        run = client.get_run(run_id)
        tags = run.data.tags
        assert tags["mlflow.parentRunId"] == parent and run.info.experiment_id == exp
        assert tags["data.windows.md5"] == hashlib.md5(paths.windows.read_bytes()).hexdigest()
        assert tags["data.windows"].endswith(paths.windows.name)
        assert run.data.metrics["eval/test/recon/mpjpe_cm"] == mpjpe  # each evaluation keeps its own numbers
        assert run.data.metrics["eval/val/recon/mpjpe_cm"] == 2.5
        assert run.data.metrics["eval/test/claims/C1/pass"] == 1.0
        assert run.info.status == "FINISHED"
        assert "evaluation/metrics.json" in {a.path for a in client.list_artifacts(run_id, "evaluation")}
        (dataset,) = run.inputs.dataset_inputs
        assert dataset.dataset.digest == tags["data.windows.md5"]
        assert {t.key: t.value for t in dataset.tags}["mlflow.data.context"] == "evaluation"
    assert not [k for k in client.get_run(parent).data.metrics if k.startswith("eval/")]  # the training run untouched


def test_no_run_recorded_means_nothing_logged(tmp_path):
    model = model_dir(tmp_path / "vae")
    said = []
    assert report.log_evaluation(evaluation_paths(tmp_path, model, b"w"), {"failed_metrics": []}, ("test",),
                                 log=said.append) is None
    assert "records no MLflow run id" in said[0]


def test_compare_reads_evaluation_runs_with_their_training_runs_params(store, tmp_path):
    uri, client, exp = store
    for latent in (3, 10):
        model = model_dir(tmp_path / f"vae{latent}")
        training_run(client, exp, model, uri, **{"model.latent_dim": latent, "model.filter_width": 9})
        for value in (100.0, float(latent)):  # evaluated twice: the later evaluation counts
            report.log_evaluation(evaluation_paths(tmp_path, model, b"w"),
                                  {"recon": {"mpjpe_cm": value}, "failed_metrics": []}, ("test",),
                                  log=lambda _: None)
    rows = compare.fetch_runs("walkvae", "eval/test/recon/mpjpe_cm", uri)
    assert sorted((r.params["model.latent_dim"], r.value) for r in rows) == [("10", 10.0), ("3", 3.0)]


def test_downloading_a_model_prints_nothing(store, tmp_path, capfd):
    """No MLflow progress bar (``Downloading artifacts: 100%|...``) in the app's log."""
    uri, client, exp = store
    run = training_run(client, exp, model_dir(tmp_path / "a"), uri)
    capfd.readouterr()
    assert (resolve(f"runs:/{run}/model", uri, tmp_path / "dl") / "sliders.npz").is_file()
    out = capfd.readouterr()
    assert out.err == "" and out.out == "", out
