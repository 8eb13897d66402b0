"""Conv VAE, β schedule, Lightning module, configs, MLflow tracking, resume after kill -9, a tiny multirun."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from walkvae.config import PROJECT_ROOT, compose
from walkvae.data.synthetic import write_synthetic
from walkvae.models.beta_schedule import sigmoid_beta
from walkvae.models.conv_vae import ConvVAE, kl_divergence, receptive_field, total_correlation
from walkvae.models.directory import load_trained
from walkvae.models.lit_vae import LitVAE, channel_weights, lr_factor
from walkvae.tracking import source_tags

PY = sys.executable
TINY = ["model.latent_dim=4", "model.filter_width=5", "model.channels=[8,8,8]", "train.data.batch_size=32",
        "train.warmup_steps=2", "train.mlflow.log_model=false"]


def tiny_overrides(tmp: Path, windows: Path, stats: Path, tag: str, epochs: int = 2) -> list[str]:
    """Hydra overrides for a tiny, fast, fully tmp-contained training run."""
    return [*TINY, f"trainer.max_epochs={epochs}", f"train.data.windows={windows}", f"train.data.stats={stats}",
            f"train.out_dir={tmp / tag / 'vae'}", f"train.metrics_file={tmp / tag / 'metrics.json'}",
            f"train.ckpt_root={tmp / tag / 'ckpt'}"]


@pytest.fixture(scope="module")
def synth(tmp_path_factory) -> tuple[Path, Path]:
    return write_synthetic(tmp_path_factory.mktemp("windows"), n=384, seed=1)


@pytest.fixture()
def mlflow_env(tmp_path, monkeypatch) -> str:
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    return uri


def run_cli(args: list[str], uri: str, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "MLFLOW_TRACKING_URI": uri, "OMP_NUM_THREADS": "1"}
    return subprocess.run([PY, "-m", "walkvae.train", *args], cwd=PROJECT_ROOT, env=env, capture_output=True,
                          text=True, timeout=timeout)


# ---------------------------------------------------------------------------------------------- model


# an even width pads unevenly: torch says so, and the shapes must still be exact
EVEN = pytest.mark.filterwarnings("ignore:Using padding='same' with even kernel lengths:UserWarning")


@pytest.mark.parametrize("width", [9, 15, 25, pytest.param(4, marks=EVEN)])
def test_shapes_exactly_61_frames(width):
    vae = ConvVAE(latent_dim=20, filter_width=width, channels=(8, 16, 16))
    x = torch.randn(3, 61, 66)
    mu, logvar = vae.encode(x)
    assert mu.shape == logvar.shape == (3, 20)
    assert vae.decode(mu).shape == (3, 61, 66)
    assert vae(x).shape == (3, 61, 66)


def test_odd_lengths_and_receptive_field():
    for t in (57, 61, 64, 65):
        assert ConvVAE(n_frames=t, channels=(4, 4, 4), filter_width=5).decode(torch.zeros(2, 20)).shape == (2, t, 66)
    assert receptive_field(25) == 176 and receptive_field(9) == 64  # every swept width covers 61 frames


def test_glorot_init_zero_bias_and_sampling_modes():
    torch.manual_seed(0)
    vae = ConvVAE(channels=(8, 8, 8), filter_width=5)
    conv = vae.encoder[1]
    fan_in, fan_out = conv.in_channels * 5, conv.out_channels * 5
    bound = math.sqrt(6.0 / (fan_in + fan_out))
    assert conv.weight.abs().max() <= bound and conv.weight.abs().max() > 0.8 * bound
    layers = [m for m in vae.modules() if isinstance(m, torch.nn.Conv1d | torch.nn.Linear)]
    assert all(float(m.bias.detach().abs().sum()) == 0.0 for m in layers)
    x = torch.randn(2, 61, 66)
    vae.eval()
    assert torch.equal(vae(x), vae(x))  # μ at evaluation, dropout off
    mu, _ = vae.encode(x)
    assert torch.allclose(vae(x), vae.decode(mu))
    vae.train()
    assert not torch.equal(vae(x), vae(x))  # sampling + dropout in training
    ae = ConvVAE(channels=(8, 8, 8), filter_width=5, variational=False, dropout=0.0).train()
    mu, logvar = ae.encode(x)
    assert torch.equal(logvar, torch.zeros_like(mu)) and torch.equal(ae.sample_latent(mu, logvar), mu)


def test_kl_matches_torch_distributions():
    mu, logvar = torch.randn(5, 7), torch.randn(5, 7)
    q = torch.distributions.Normal(mu, torch.exp(0.5 * logvar))
    p = torch.distributions.Normal(torch.zeros(5, 7), torch.ones(5, 7))
    assert torch.allclose(kl_divergence(mu, logvar), torch.distributions.kl_divergence(q, p).sum(1), atol=1e-5)


def test_sigmoid_beta_schedule():
    assert sigmoid_beta(0, 1e-3, 60, 0.08) == 0.0
    values = [sigmoid_beta(t, 1e-3, 60, 0.08) for t in range(0, 201, 10)]
    assert all(b > a for a, b in zip(values, values[1:], strict=False))
    assert 0.4e-3 < sigmoid_beta(60, 1e-3, 60, 0.08) < 0.6e-3
    assert sigmoid_beta(200, 1e-3, 60, 0.08) > 0.999e-3


def test_loss_terms_add_up_and_ae_drops_kl():
    torch.manual_seed(0)
    net = {"channels": [8, 8, 8], "filter_width": 5, "latent_dim": 4, "dropout": 0.0}
    lit = LitVAE(net=net, alpha=2.0, gamma=1e-4).eval()
    lit.beta.fill_(0.5)
    t = lit.losses(torch.randn(4, 61, 66))
    assert torch.allclose(t["total"], 2.0 * t["recon"] + 0.5 * t["kl"] + 1e-4 * t["l1"])
    ae = LitVAE(net={**net, "variational": False}, alpha=1.0, gamma=0.0).eval()
    ae.beta.fill_(0.5)
    t = ae.losses(torch.randn(4, 61, 66))
    assert float(t["beta"]) == 0.0 and torch.allclose(t["total"], t["recon"])


def test_total_correlation_separates_coupled_from_independent_codes():
    """Same batch size, posteriors and marginals; only the coupling of the dimensions differs. (The estimate
    carries a constant (c - 1)·log N, which no gradient sees, so only differences are compared.)"""
    g = torch.Generator().manual_seed(0)
    n, dims, sd = 512, 4, 0.3
    logvar = torch.full((n, dims), math.log(sd**2))
    independent = torch.randn(n, dims, generator=g)
    coupled = torch.randn(n, 1, generator=g).expand(n, dims) + 0.05 * torch.randn(n, dims, generator=g)

    def tc(mu):
        return float(total_correlation(mu + sd * torch.randn(n, dims, generator=g), mu, logvar, n))

    assert tc(coupled) - tc(independent) > 2.0
    rotated = independent @ torch.linalg.qr(torch.randn(dims, dims, generator=g))[0]  # still independent
    assert abs(tc(rotated) - tc(independent)) < 0.5


def test_tc_penalty_and_root_weight_enter_the_total():
    torch.manual_seed(0)
    net = {"channels": [8, 8, 8], "filter_width": 5, "latent_dim": 4, "dropout": 0.0}
    x = torch.randn(8, 61, 66)
    plain = LitVAE(net=net, gamma=0.0).eval()
    assert "tc" not in plain.losses(x)  # the default objective, unchanged
    lit = LitVAE(net=net, gamma=0.0, tc=0.3, root_weight=5.0, dataset_size=100).eval()
    lit.load_state_dict(plain.state_dict())
    lit.beta.fill_(0.5)
    t = lit.losses(x)
    x_hat = lit.net.decode(lit.net.encode(x)[0])
    weighted = ((x_hat - x).pow(2) * channel_weights(66, 5.0)).mean()
    assert torch.allclose(t["recon"], plain.losses(x)["recon"])  # recon stays the plain MSE that is logged
    assert torch.allclose(t["total"], weighted + 0.5 * t["kl"] + 0.3 * t["tc"])
    w = channel_weights(66, 5.0)
    assert torch.isclose(w.mean(), torch.tensor(1.0)) and torch.allclose(w[-3:], 5.0 * w[0])


def test_lr_schedule_warms_up_linearly_then_holds_or_decays_to_zero_at_the_last_step():
    assert [lr_factor(k, 4, 100, "none") for k in (0, 1, 3, 4, 99)] == [0.25, 0.5, 1.0, 1.0, 1.0]
    cosine = [lr_factor(k, 4, 15, "cosine") for k in range(15)]
    assert cosine[:5] == [0.25, 0.5, 0.75, 1.0, 1.0] and cosine[-1] == pytest.approx(0.0, abs=1e-12)
    assert cosine[9] == pytest.approx(0.5) and all(a >= b for a, b in zip(cosine[4:], cosine[5:], strict=False))
    assert lr_factor(0, 0, 3, "cosine") == 1.0 and lr_factor(2, 0, 3, "cosine") == pytest.approx(0.0, abs=1e-12)


def test_lr_schedule_is_stepped_per_optimiser_step_over_the_whole_fit():
    import lightning as L

    from walkvae.models.progress import quiet_training_log

    quiet_training_log()
    net = {"channels": [8, 8, 8], "filter_width": 5, "latent_dim": 4, "dropout": 0.0}
    adam = {"_target_": "torch.optim.Adam", "_partial_": True, "lr": 0.01}
    assert isinstance(LitVAE(net=net, optimizer=adam).configure_optimizers(), torch.optim.Adam)  # no scheduler

    def lrs(epochs: int, decay: str) -> list[float]:
        seen = []

        class Record(L.Callback):
            def on_train_batch_start(self, trainer, *_):
                seen.append(trainer.optimizers[0].param_groups[0]["lr"])

        lit = LitVAE(net=net, optimizer=adam, warmup_steps=4, lr_decay=decay)
        trainer = L.Trainer(max_epochs=epochs, accelerator="cpu", logger=False, enable_progress_bar=False,
                            enable_checkpointing=False, enable_model_summary=False, num_sanity_val_steps=0,
                            callbacks=[Record()])
        data = torch.utils.data.DataLoader(torch.randn(16, 61, 66), batch_size=2)  # 8 steps an epoch
        trainer.fit(lit, train_dataloaders=data, val_dataloaders=data)
        return seen

    held = lrs(1, "none")
    assert held == pytest.approx([0.0025, 0.005, 0.0075, 0.01, 0.01, 0.01, 0.01, 0.01])  # per step, not per epoch
    decayed = lrs(2, "cosine")  # 16 steps: the decay spans the fit, whatever its number of epochs
    assert decayed == pytest.approx([0.01 * lr_factor(k, 4, 16, "cosine") for k in range(16)])
    assert decayed[-1] == pytest.approx(0.0, abs=1e-12)


def test_turning_balance_draws_rare_turns_more_often_and_reproducibly():
    from walkvae.data.datamodule import EpochWeightedSampler, balancing_weights

    turning = np.r_[np.zeros(90), np.full(10, 50.0)]  # 90 straight windows, 10 turning ones
    assert np.allclose(balancing_weights(turning, 2, 0.0), 1.0)
    w = balancing_weights(turning, 2, 1.0)
    assert np.isclose(w.mean(), 1.0) and np.isclose(w[-1] / w[0], 9.0)
    draws = list(EpochWeightedSampler(w, seed=3))
    assert len(draws) == 100 and 0.35 < np.mean(np.array(draws) >= 90) < 0.65  # about half, not a tenth
    assert draws == list(EpochWeightedSampler(w, seed=3)) and draws != list(EpochWeightedSampler(w, seed=4))
    with pytest.raises(ValueError, match="finite"):
        balancing_weights(np.r_[turning, np.nan], 2, 1.0)


def test_datamodule_balances_turning_of_mirrored_windows_too(synth):
    from walkvae.data.datamodule import WindowsDataModule, balancing_weights

    windows, stats = synth
    dm = WindowsDataModule(windows, mirror_stats=stats, turning_balance=1.0, turning_bins=4)
    dm.setup()
    with np.load(windows) as npz:
        turning = npz["turning_deg"][npz["split"] == "train"].astype(float)
    assert len(dm.train_weights) == len(dm.data["train"]) == 2 * len(turning)
    np.testing.assert_allclose(dm.train_weights, balancing_weights(np.r_[turning, -turning], 4, 1.0))
    assert dm.summary["turning_balance_max_weight"] > 1.0


def test_steps_budget_becomes_whole_epochs():
    from walkvae.train import epochs_for_steps

    assert epochs_for_steps(4000, 28506, 64) == 9  # 446 batches an epoch: 9 epochs make 4,014 steps
    assert epochs_for_steps(4000, 2510, 64) == 100
    assert epochs_for_steps(1, 10, 64) == 1


# --------------------------------------------------------------------------------------------- config


def test_configs_compose_and_instantiate():
    from hydra.utils import instantiate

    cfg = compose()
    vae = instantiate(cfg["model"])
    assert isinstance(vae, ConvVAE) and vae.latent_dim == 20 and vae.filter_width == 25
    trainer = instantiate(cfg["trainer"], logger=False, enable_checkpointing=False)
    assert trainer.max_epochs == 200
    opt = instantiate(cfg["train"]["optimizer"])(params=vae.parameters())
    assert isinstance(opt, torch.optim.Adam)
    sweep = compose(["experiment=sweep", "model.latent_dim=3"])
    assert sweep["trainer"]["max_epochs"] < 200 and sweep["train"]["mlflow"]["experiment"] == "walkvae-sweep"
    assert sweep["model"]["latent_dim"] == 3
    ae = compose(["experiment=ae"])
    assert ae["model"]["variational"] is False and ae["train"]["beta"]["max"] == 0.0
    pipeline = compose()["train"]  # the baseline trains beside the pipeline's model, never over its outputs
    written = ("out_dir", "metrics_file")
    assert {ae["train"][k] for k in written}.isdisjoint({pipeline[k] for k in written})
    assert compose(["model=conv_ae"])["model"]["variational"] is False
    gpu, ddp = compose(["trainer=gpu"])["trainer"], compose(["trainer=ddp"])["trainer"]
    assert gpu["accelerator"] == "gpu" and ddp["strategy"] == "ddp" and ddp["devices"] >= 2
    # the DDP config builds a Trainer (on CPU here: the strategy is set up, nothing is launched)
    t = instantiate({**ddp, "accelerator": "cpu"}, logger=False, enable_checkpointing=False)
    assert type(t.strategy).__name__ == "DDPStrategy" and t.num_devices == ddp["devices"]


def test_launcher_config_composes():
    from hydra import compose as hcompose
    from hydra import initialize_config_dir

    from walkvae.config import CONF_DIR

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = hcompose("config", overrides=["hydra/launcher=parallel"], return_hydra_config=True)
    assert "JoblibLauncher" in cfg.hydra.launcher._target_ and cfg.hydra.launcher.n_jobs == 2
    assert cfg.hydra.job.chdir is False


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("model.latent_dim=0", "model.latent_dim"),
        ("model.filter_width=99", "model.filter_width"),
        ("model.channels=[8,8]", "model.channels"),
        ("train.data.windows=/nonexistent/windows.npz", "train.data.windows"),
        ("train.beta.max=nan", "train.beta.max"),
        ("train.loss.alpha=inf", "train.loss.alpha"),
        ("train.loss.gamma=-inf", "train.loss.gamma"),
        ("train.beta.midpoint=nan", "train.beta.midpoint"),
        ("train.optimizer.lr=-1", "train.optimizer.lr"),
        ("train.optimizer.lr=nan", "train.optimizer.lr"),
        ("+train.optimizer.betas=[0.9,nan]", "train.optimizer.betas"),
        ("train.loss.tc=nan", "train.loss.tc"),
        ("train.loss.root_weight=-1", "train.loss.root_weight"),
        ("train.data.turning_balance=inf", "train.data.turning_balance"),
        ("train.steps=0", "train.steps"),
        ("train.warmup_steps=-1", "train.warmup_steps"),
        ("train.lr_decay=linear", "train.lr_decay"),
        ("model.output_smoothing=-1", "model.output_smoothing"),
        ("train.loss.foot_skate.weight=-1", "train.loss.foot_skate.weight"),
        ("train.loss.foot_skate.left_foot=[LeftHoof]", "train.loss.foot_skate.left_foot"),
        ("train.warmup_steps=100", "train.warmup_steps = 100 is not shorter than the run"),
        ("train.mlflow.register.name=null", "train.mlflow.register"),
        ("+train.mlflow.log_modle=false", "train.mlflow.log_modle: unknown key"),
        ("~train.mlflow.experiment", "train.mlflow.experiment: missing"),
        ("train.resume=1", "train.resume"),
    ],
)
def test_bad_config_fails_before_training_naming_the_key(synth, mlflow_env, tmp_path, override, key):
    from walkvae.config import ParamsError
    from walkvae.train import ConfigError, train

    windows, stats = synth
    with pytest.raises((ConfigError, ParamsError), match=key.replace(".", r"\.")):  # NaN: refused composing
        train(compose([*tiny_overrides(tmp_path, windows, stats, "bad"), override]))
    assert not (tmp_path / "mlflow.db").exists()  # stopped before even touching the tracking store


def test_unreachable_tracking_server_stops_before_training(synth, tmp_path, monkeypatch):
    from walkvae.tracking import TrackingError
    from walkvae.train import train

    monkeypatch.setenv("MLFLOW_TRACKING_URI", "http://127.0.0.1:9")
    windows, stats = synth
    t0 = time.perf_counter()
    with pytest.raises(TrackingError, match="127.0.0.1:9"):
        train(compose(tiny_overrides(tmp_path, windows, stats, "nohost")))
    assert time.perf_counter() - t0 < 30 and not (tmp_path / "nohost" / "ckpt").exists()


# ------------------------------------------------------------------------------------------- training


@pytest.mark.slow
def test_train_writes_model_dir_and_mlflow_run(synth, mlflow_env, tmp_path):
    import mlflow
    from mlflow.tracking import MlflowClient

    from walkvae.train import train

    windows, stats = synth
    cfg = compose([*tiny_overrides(tmp_path, windows, stats, "one", epochs=3), "train.mlflow.log_model=true",
                   "train.beta.midpoint=1", "train.beta.steepness=3"])
    final = train(cfg)
    out = tmp_path / "one" / "vae"
    vae = load_trained(out)
    assert not vae.training and vae.latent_dim == 4
    x = torch.from_numpy(np.load(windows)["X"][:5])
    mu, logvar = vae.encode(x)
    assert vae.decode(mu).shape == (5, 61, 66)
    from walkvae.features.normalize import Normalizer
    from walkvae.models.directory import MODEL_FILES

    assert Normalizer.load(out / MODEL_FILES["stats"]).mean.shape == (66,)  # the stats it was trained with
    metrics = json.loads((tmp_path / "one" / "metrics.json").read_text())
    assert {"val/recon", "val/kl", "val/l1", "val/beta", "val/total"} <= set(metrics) and metrics["epochs"] == 3
    assert metrics == {k: v for k, v in final.items() if not isinstance(v, str)}
    assert not any((tmp_path / "one" / "ckpt").glob("*/last.ckpt"))  # resume state removed on success

    run_id = json.loads((out / "mlflow_run.json").read_text())["run_id"]
    client = MlflowClient(mlflow_env)
    run = client.get_run(run_id)
    assert run.info.status == "FINISHED" and run.data.params["model.latent_dim"] == "4"
    for key, value in source_tags().items():  # the commit the numbers come from (none outside git)
        assert run.data.tags[key] == value, key
    assert run.data.params["trainer.max_epochs"] == "3"
    for key in ("train/recon", "train/kl", "train/l1", "train/beta", "train/total", "val/recon", "val/total"):
        assert [m.step for m in client.get_metric_history(run_id, key)] == [0, 1, 2], key
    betas = [m.value for m in client.get_metric_history(run_id, "train/beta")]
    assert betas[0] < betas[1] < betas[2]
    arts = {a.path for a in client.list_artifacts(run_id, "model_dir")}
    assert {"model_dir/loss_curves.png", "model_dir/stats.npz", "model_dir/model.ckpt", "model_dir/vae.pt"} <= arts
    mlflow.set_tracking_uri(mlflow_env)
    logged = mlflow.pytorch.load_model(f"runs:/{run_id}/model")
    assert isinstance(logged, ConvVAE)
    assert torch.allclose(logged.eval().decode(mu.detach()), vae.decode(mu).detach(), atol=1e-6)
    version = client.get_model_version_by_alias("walkvae", "pipeline")  # train.mlflow.register
    assert version.run_id == run_id and run.data.tags["registered_model"] == f"models:/walkvae/{version.version}"
    registered = mlflow.pytorch.load_model("models:/walkvae@pipeline")
    assert torch.allclose(registered.eval().decode(mu.detach()), vae.decode(mu).detach(), atol=1e-6)


def train_stage_outs() -> list[str]:
    """The file names of the train stage's DVC outs (metrics and plots included), dvc.yaml resolved from
    params.yaml."""
    from dvc.repo import Repo

    stage = next(s for s in Repo(str(PROJECT_ROOT)).index.stages if s.name == "train")
    return sorted(Path(o.def_path).name for o in stage.outs)


@pytest.mark.slow
def test_model_dir_keeps_the_stats_the_training_read(synth, mlflow_env, tmp_path, monkeypatch):
    """A data stage that reruns while a model trains replaces the stats file under it: the model
    directory still gets the stats of the windows it was trained on."""
    import shutil

    import walkvae.train as train_module

    windows, stats = synth
    local_stats = tmp_path / "stats.npz"
    shutil.copyfile(stats, local_stats)
    original = local_stats.read_bytes()
    staged_files = train_module.staged_files

    def rerun_data_then_stage(out_dir):  # the newer data version lands just before the model files are written
        np.savez(local_stats, mean=np.full(66, 0.5, np.float32), std=np.full(66, 2.0, np.float32))
        return staged_files(out_dir)

    monkeypatch.setattr(train_module, "staged_files", rerun_data_then_stage)
    train_module.train(compose(tiny_overrides(tmp_path, windows, local_stats, "moved", epochs=1)))
    assert local_stats.read_bytes() != original
    assert (tmp_path / "moved" / "vae" / "stats.npz").read_bytes() == original


def test_training_twice_gives_byte_identical_stage_outputs(synth, mlflow_env, tmp_path):
    """Same data, params and output paths: every file the train stage hands to DVC has the same bytes, so a
    re-run leaves dvc.lock as it was. The run id (mlflow_run.json) differs, and is no DVC out."""
    import hashlib
    import shutil

    from walkvae.train import train

    windows, stats = synth
    # dropout and sampling on
    cfg = compose([*tiny_overrides(tmp_path, windows, stats, "run", epochs=2), "model.dropout=0.2"])
    runs = []
    for _ in range(2):
        train(cfg)
        out = tmp_path / "run" / "vae"
        runs.append({p.name: hashlib.md5(p.read_bytes()).hexdigest() for p in out.iterdir()})
        runs[-1]["train_metrics.json"] = hashlib.md5((tmp_path / "run" / "metrics.json").read_bytes()).hexdigest()
        shutil.rmtree(tmp_path / "run")
    first, second = runs
    assert set(first) == set(second) and set(train_stage_outs()) <= set(first)
    assert "mlflow_run.json" not in train_stage_outs() and first["mlflow_run.json"] != second["mlflow_run.json"]
    differ = [name for name in first if first[name] != second[name] and name != "mlflow_run.json"]
    assert differ == []


@pytest.mark.slow
def test_kill9_then_same_command_resumes_to_the_same_result(tmp_path):
    windows, stats = write_synthetic(tmp_path / "data", n=1000, seed=2)
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    common = [*TINY, "model.channels=[16,16,16]", "trainer.max_epochs=5", "train.data.batch_size=16",
              f"train.data.windows={windows}", f"train.data.stats={stats}"]

    def args(tag):
        return [*common, f"train.out_dir={tmp_path / tag}", f"train.metrics_file={tmp_path / tag / 'm.json'}",
                f"train.ckpt_root={tmp_path / tag / 'ckpt'}"]

    ref = run_cli(args("ref"), uri)
    assert ref.returncode == 0, ref.stderr[-3000:]

    env = {**os.environ, "MLFLOW_TRACKING_URI": uri, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen([PY, "-m", "walkvae.train", *args("kill")], cwd=PROJECT_ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 240
    while time.time() < deadline and proc.poll() is None and not any((tmp_path / "kill" / "ckpt").glob("*/last.ckpt")):
        time.sleep(0.05)
    assert proc.poll() is None, "training ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(30)
    assert not (tmp_path / "kill" / "m.json").exists()
    (last,) = (tmp_path / "kill" / "ckpt").glob("*/last.ckpt")
    assert torch.load(last, map_location="cpu", weights_only=False)["epoch"] < 3  # killed mid-training

    again = run_cli(args("kill"), uri)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "resuming from" in again.stdout + again.stderr
    a = json.loads((tmp_path / "ref" / "m.json").read_text())
    b = json.loads((tmp_path / "kill" / "m.json").read_text())
    assert b["epochs"] == a["epochs"] == 5
    for key in ("val/recon", "val/kl", "val/total", "train/recon", "train/total"):
        assert b[key] == pytest.approx(a[key], rel=1e-5, abs=1e-7), key
    hist = json.loads((tmp_path / "kill" / "history.json").read_text())
    assert [r["epoch"] for r in hist] == list(range(5))  # the history survived the kill too


@pytest.mark.slow
def test_tiny_multirun_writes_one_mlflow_run_per_job(synth, tmp_path):
    from mlflow.tracking import MlflowClient

    windows, stats = synth
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    res = run_cli(["-m", "hydra/launcher=parallel", "train.num_threads=1",  # 2 jobs in parallel processes
                   "model.latent_dim=2,3", "model.filter_width=5", "model.channels=[8,8,8]",
                   "trainer.max_epochs=1", "train.warmup_steps=2", "train.mlflow.log_model=false",
                   "train.mlflow.experiment=tiny-sweep",
                   f"train.data.windows={windows}", f"train.data.stats={stats}",
                   f"train.ckpt_root={tmp_path / 'ckpt'}", f"hydra.sweep.dir={tmp_path / 'multirun'}"], uri)
    assert res.returncode == 0, res.stderr[-3000:]
    client = MlflowClient(uri)
    exp = client.get_experiment_by_name("tiny-sweep")
    runs = client.search_runs([exp.experiment_id])
    assert len(runs) == 2
    assert sorted(r.data.params["model.latent_dim"] for r in runs) == ["2", "3"]
    assert {r.data.tags["sweep"] for r in runs} == {str(tmp_path / "multirun")}
    keys = [set(k for k in r.data.metrics if k.startswith(("train/", "val/"))) for r in runs]
    assert keys[0] == keys[1] and {"val/recon", "val/kl", "val/total"} <= keys[0]
    for job in ("0", "1"):  # each job's own model directory, not the DVC one
        assert (tmp_path / "multirun" / job / "vae" / "vae.pt").is_file()
        assert (tmp_path / "multirun" / job / "train_metrics.json").is_file()


@pytest.mark.slow
def test_dvc_stage_script_trains_from_params(synth, mlflow_env, tmp_path, monkeypatch, capsys):
    import importlib.util

    windows, stats = synth
    params = compose(tiny_overrides(tmp_path, windows, stats, "stage", epochs=1))
    spec = importlib.util.spec_from_file_location("stage_train", PROJECT_ROOT / "pipelines" / "train.py")
    stage = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(stage)
    monkeypatch.setattr(stage, "load_params", lambda: params)
    assert stage.main() == 0
    assert "train: 1 epochs" in capsys.readouterr().out
    assert load_trained(tmp_path / "stage" / "vae").latent_dim == 4
    params["model"]["latent_dim"] = 0
    with pytest.raises(SystemExit) as stopped:  # the script's runner: one line, exit 2
        stage.run_stage(stage.main)
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("train: model.latent_dim") and err.count("\n") == 1


@pytest.mark.slow
@pytest.mark.mocap
def test_fast_dev_run_on_real_windows(cmu_pipeline):
    """A fast_dev_run on normalised windows of real CMU walks (built by the pipeline, tests/conftest.py)."""
    import lightning as L

    from walkvae.data.datamodule import WindowsDataModule
    from walkvae.models.beta_schedule import BetaSigmoid
    from walkvae.models.progress import quiet_training_log

    quiet_training_log()  # as walkvae.train does: Lightning's own pytree FutureWarning is no news
    cfg = compose()
    dm = WindowsDataModule(cmu_pipeline / "data" / "normalize" / "windows.npz", batch_size=64, max_train_windows=512)
    lit = LitVAE(net=cfg["model"], optimizer=cfg["train"]["optimizer"], gamma=cfg["train"]["loss"]["gamma"])
    trainer = L.Trainer(fast_dev_run=2, accelerator="cpu", logger=False, enable_progress_bar=False,
                        callbacks=[BetaSigmoid(**cfg["train"]["beta"])])
    trainer.fit(lit, datamodule=dm)
    assert math.isfinite(float(trainer.callback_metrics["train/total"]))
    assert dm.summary["n_train"] > 0 and dm.summary["n_val"] > 0


def test_mirror_augmentation_doubles_the_train_windows_only(synth):
    from walkvae.data.datamodule import WindowsDataModule
    from walkvae.features.mirror import mirror_normalised
    from walkvae.features.normalize import Normalizer

    windows, stats = synth
    plain = WindowsDataModule(windows)
    plain.setup()
    mirrored = WindowsDataModule(windows, mirror_stats=stats)
    mirrored.setup()
    n = len(plain.data["train"])
    assert len(mirrored.data["train"]) == 2 * n and len(mirrored.data["val"]) == len(plain.data["val"])
    norm = Normalizer.load(stats)
    expected = mirror_normalised(plain.data["train"].numpy(), norm.mean, norm.std)
    np.testing.assert_allclose(mirrored.data["train"][n:].numpy(), expected, atol=1e-5)


# ------------------------------------------------------------------------------- failures after the start


def test_windows_file_of_random_bytes_or_cut_short_is_named(synth, tmp_path):
    from walkvae.data.datamodule import WindowsFileError, load_windows

    windows, _ = synth
    (tmp_path / "random.npz").write_bytes(np.random.default_rng(0).bytes(4096))
    (tmp_path / "cut.npz").write_bytes(windows.read_bytes()[: windows.stat().st_size // 2])
    for name in ("random.npz", "cut.npz"):
        with pytest.raises(WindowsFileError, match=rf"^{tmp_path / name}: not a readable windows npz"):
            load_windows(tmp_path / name)


def test_non_finite_loss_stops_the_step_with_the_terms():
    from walkvae.models.lit_vae import NonFiniteLossError

    lit = LitVAE(net=compose(TINY)["model"])
    lit.beta.fill_(float("nan"))
    x = torch.zeros(2, 61, 66)
    with pytest.raises(NonFiniteLossError, match=r"train loss is not finite at epoch 0 \(recon .*, beta nan"):
        lit.training_step(x, 0)


def failed_runs(uri: str) -> list:
    from mlflow.tracking import MlflowClient

    client = MlflowClient(uri)
    experiment = client.get_experiment_by_name("walkvae")
    return client.search_runs([experiment.experiment_id]) if experiment else []


def test_error_after_the_run_starts_marks_it_failed_and_leaves_nothing(synth, mlflow_env, tmp_path):
    """An optimizer that cannot be built fails inside fit: one line naming it, the MLflow run FAILED with
    the message, no resume folder, no model directory, no metrics file."""
    from walkvae.train import TrainingError, train

    windows, stats = synth
    cfg = compose([*tiny_overrides(tmp_path, windows, stats, "noopt", epochs=1),
                   "train.optimizer._target_=torch.optim.NoSuchOptimizer"])
    with pytest.raises(TrainingError) as info:
        train(cfg)
    message = str(info.value)
    assert "\n" not in message and "NoSuchOptimizer" in message and message.endswith("marked FAILED)")
    (run,) = failed_runs(mlflow_env)
    assert run.info.status == "FAILED" and "NoSuchOptimizer" in run.data.tags["error"]
    assert not list((tmp_path / "noopt" / "ckpt").glob("*"))
    assert not (tmp_path / "noopt" / "vae").exists() and not (tmp_path / "noopt" / "metrics.json").exists()


def test_non_finite_weights_are_never_written(synth, mlflow_env, tmp_path, monkeypatch):
    """Whatever made the weights NaN, the model directory is refused and the run marked FAILED; a model
    directory written before stays as it was."""
    import lightning as L

    from walkvae.train import TrainingError, train

    def nan_fit(self, model, datamodule=None, ckpt_path=None):
        with torch.no_grad():
            next(model.net.parameters()).fill_(float("nan"))

    monkeypatch.setattr(L.Trainer, "fit", nan_fit)
    windows, stats = synth
    out = tmp_path / "nan" / "vae"
    out.mkdir(parents=True)
    (out / "sliders.npz").write_bytes(b"written by the pca stage")
    with pytest.raises(TrainingError, match=r"the trained weights are not finite \(.+\); no model directory"):
        train(compose(tiny_overrides(tmp_path, windows, stats, "nan", epochs=1)))
    (run,) = failed_runs(mlflow_env)
    assert run.info.status == "FAILED" and "not finite" in run.data.tags["error"]
    assert [p.name for p in out.iterdir()] == ["sliders.npz"] and not list((tmp_path / "nan" / "ckpt").glob("*"))


@pytest.mark.slow
def test_cli_prints_one_line_for_an_error_after_the_run_starts(synth, tmp_path):
    windows, stats = synth
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    out = run_cli([*tiny_overrides(tmp_path, windows, stats, "cli", epochs=1),
                   "train.optimizer._target_=torch.optim.NoSuchOptimizer"], uri)
    assert out.returncode == 2, out.stderr[-3000:]
    lines = [line for line in out.stderr.splitlines() if line.startswith("walkvae.train:")]
    assert len(lines) == 1 and "NoSuchOptimizer" in lines[0] and "Traceback" not in out.stderr
