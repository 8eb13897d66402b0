"""Loading a Synthesizer the real way: a model directory (train + pca outputs), an MLflow run, the CLI."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from dataclasses import replace

import httpx
import numpy as np
import pytest

import synthesis_doubles as doubles
from walkvae.models.directory import write_untrained
from walkvae.synthesis.decode import load_synthesizer, load_synthesizer_from_mlflow

TINY = {"n_frames": 61, "n_channels": 66, "latent_dim": 20, "filter_width": 5, "channels": [4, 4, 4],
        "dropout": 0.0, "variational": True}


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    feats = doubles.encode_features(doubles.walker_positions(0.0))
    return write_untrained(tmp_path_factory.mktemp("vae"), TINY, feats.mean(0), feats.std(0) + 1e-3)


def test_load_from_model_dir_decodes_metres(model_dir):
    synth = load_synthesizer(model_dir, threads=None)
    clip = synth.clip_from_sliders(np.zeros(3))
    assert clip.shape == (61, 21, 3) and np.all(np.isfinite(clip))
    assert 0.5 < clip[:, 0, 1].mean() < 1.5  # the hips about a metre up: de-normalised into metres
    assert not np.allclose(clip, synth.clip_from_sliders(np.array([2.0, -1.0, 1.0])))


def test_missing_pieces_are_named(model_dir, tmp_path):
    with pytest.raises(FileNotFoundError, match="model directory not found"):
        load_synthesizer(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="sliders.npz"):
        load_synthesizer(tmp_path / "empty")


@pytest.mark.slow
def test_load_from_an_mlflow_run(model_dir, tmp_path):
    mlflow = pytest.importorskip("mlflow")
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    mlflow.set_tracking_uri(uri)
    experiment = mlflow.create_experiment("walkvae-test", artifact_location=(tmp_path / "artifacts").as_uri())
    with mlflow.start_run(experiment_id=experiment) as run:
        mlflow.log_artifacts(str(model_dir), artifact_path="model_dir")
    synth = load_synthesizer_from_mlflow(run.info.run_id, uri, threads=None)
    assert synth.clip_from_sliders(np.zeros(3)).shape == (61, 21, 3)


@pytest.mark.slow
def test_cli_serves_the_app(model_dir):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    command = [sys.executable, "-m", "walkvae.cli", "app", "--model", str(model_dir), "--port", str(port)]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env)
    http = httpx.Client(trust_env=False, timeout=10)  # never through a proxy: the app is on loopback
    try:
        deadline = time.monotonic() + 90
        while True:
            try:
                info = http.get(f"http://127.0.0.1:{port}/api/info").json()
                break
            except httpx.HTTPError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    pytest.fail(f"walkvae app did not come up: {proc.stdout.read().decode()[-2000:]}")
                time.sleep(0.2)
        assert info["latent_dim"] == 20
        clip = http.post(f"http://127.0.0.1:{port}/api/clip", json={"sliders": [0, 0, 0]}).json()
        assert clip["num_frames"] == 61
    finally:
        http.close()
        proc.terminate()
        proc.wait(timeout=20)


def test_cli_reports_a_missing_model(tmp_path):
    from walkvae.cli import main

    assert main(["app", "--model", str(tmp_path / "missing")]) == 2


def test_the_stats_are_the_model_directorys_own(model_dir, tmp_path):
    import shutil

    from walkvae.config import compose
    from walkvae.models.directory import MODEL_FILES

    target = tmp_path / "vae"
    shutil.copytree(model_dir, target)
    with np.load(target / MODEL_FILES["stats"]) as npz:
        mean, std = npz["mean"], npz["std"]
    np.savez(target / MODEL_FILES["stats"], mean=mean, std=2 * std)
    assert load_synthesizer(target, threads=None).normalizer.std == pytest.approx(2 * std)
    assert load_synthesizer(model_dir, threads=None).normalizer.std == pytest.approx(std)
    synthesis = compose()["synthesis"]
    assert "stats" not in synthesis and "clip_frames" not in synthesis  # no second source of stats, no dead length


def test_sliders_written_by_the_pca_stage_map_as_the_pca_stage_does(model_dir, tmp_path):
    import shutil

    from walkvae.analysis import pca

    rng = np.random.default_rng(3)
    basis = np.linalg.qr(rng.normal(size=(20, 3)))[0].T
    sliders = pca.Sliders(basis, rng.normal(size=20), np.array([2.0, 1.0, 0.5]), np.array([4.0, 1.0, 0.25]),
                          np.array([0.4, 0.1, 0.05]))
    target = tmp_path / "vae"
    shutil.copytree(model_dir, target)
    pca.save_sliders(sliders, target / "sliders.npz")
    synth = load_synthesizer(target, threads=None)
    values = np.array([0.5, -1.5, 2.0])
    np.testing.assert_allclose(synth.sliders.to_latent(values), pca.sliders_to_latent(sliders, values), atol=1e-5)
    z = rng.normal(size=20)
    np.testing.assert_allclose(synth.sliders.from_latent(z), pca.latent_to_sliders(sliders, z), atol=1e-4)


def test_slider_labels_say_what_each_slider_was_made_for(tmp_path):
    from walkvae.analysis import pca
    from walkvae.synthesis.decode import SliderBasis

    rng = np.random.default_rng(3)
    mu, factors, phase = rng.normal(size=(400, 20)), rng.normal(size=(400, 3)), rng.normal(size=(400, 2))
    factors[:, 0] = 0.6 + 0.094 * factors[:, 0]  # left step: SD 9.4 cm
    names = ("step_left", "step_right", "turning", "cos_phase", "sin_phase")
    pca.save_sliders(pca.fit_regression_sliders(mu, factors, phase, names), tmp_path / "regression.npz")
    labels = SliderBasis.load(tmp_path / "regression.npz").labels()
    assert labels[0].startswith("1 · left step (+9.") and labels[0].endswith("cm per unit)")
    assert labels[2].startswith("3 · turning (") and labels[3] == "4 · stride phase, cos"
    pca.save_sliders(pca.fit_sliders(mu, 3), tmp_path / "pca.npz")
    assert SliderBasis.load(tmp_path / "pca.npz").labels() == [f"{k} · pca component {k}" for k in (1, 2, 3)]
    decoupled = replace(pca.fit_regression_sliders(mu, factors, phase, names), method="regression+decoupled",
                        effect_per_unit=np.array([0.036, 0.017, 17.2]),  # what decoding measured, not the fit
                        readout=rng.normal(size=(20, 5)))  # a latent reads as the fitted sliders read it
    pca.save_sliders(decoupled, tmp_path / "decoupled.npz")
    loaded = SliderBasis.load(tmp_path / "decoupled.npz")
    z = rng.normal(size=(4, 20))
    np.testing.assert_allclose(loaded.from_latent(z), (z - decoupled.mean) @ decoupled.readout, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(pca.load_sliders(tmp_path / "decoupled.npz").readout, decoupled.readout, rtol=1e-6)
    labels = loaded.labels()
    assert labels[:3] == ["1 · left step (+3.6 cm per unit decoded)", "2 · right step (+1.7 cm per unit decoded)",
                          "3 · turning (+17.2 deg/s per unit decoded)"]
    assert labels[3] == "4 · stride phase, cos"


def test_labels_say_what_an_evaluation_measured_these_sliders_to_do(model_dir, tmp_path):
    import json
    import shutil

    from walkvae.files import file_sha256

    own = tmp_path / "vae"
    shutil.copytree(model_dir, own)
    effects = {"1": {"role": "turning", "step_left": 0.002, "step_right": -0.001, "turning": 16.24},
               "2": {"role": "left", "step_left": 0.081, "step_right": 0.004, "turning": None}}
    metrics = tmp_path / "metrics.json"
    metrics.write_text(json.dumps({"sliders": {"file_sha256": file_sha256(own / "sliders.npz")},
                                   "claims": {"effects": effects}}))
    labels = load_synthesizer(own, threads=None, metrics=metrics).sliders.labels()
    assert labels[0] == "1 · turning: +16.2 deg/s per unit, measured (left step +0.2 cm, right step -0.1 cm)"
    assert labels[1] == "2 · left step: +8.1 cm per unit, measured (right step +0.4 cm, turning ?)"
    assert labels[2] == "3 · pca component 3"  # not swept: the fit's label
    fitted = load_synthesizer(own, threads=None).sliders.labels()
    (own / "sliders.npz").write_bytes((own / "sliders.npz").read_bytes() + b"\0")  # other sliders than measured
    assert load_synthesizer(own, threads=None, metrics=metrics).sliders.labels() == fitted
    assert load_synthesizer(own, threads=None, metrics=tmp_path / "none.json").sliders.labels() == fitted


def test_from_latent_projects_as_the_pca_module_does_bit_for_bit():
    from walkvae.analysis import pca
    from walkvae.synthesis.decode import SliderBasis

    rng = np.random.default_rng(5)
    basis = np.linalg.qr(rng.normal(size=(20, 3)))[0].T
    sliders = SliderBasis(basis, rng.normal(size=20), np.array([2.0, 1.0, 0.5]))
    z = rng.normal(size=(7, 20))
    for latent in (z, z[0]):  # the pseudo-inverse computed once gives the numbers computed each time
        np.testing.assert_array_equal(sliders.from_latent(latent), pca.latent_to_sliders(sliders, latent))
    with pytest.raises(ValueError, match="latents of size 20"):
        sliders.from_latent(np.zeros(19))
