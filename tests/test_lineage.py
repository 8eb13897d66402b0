"""A training run says which data and code it comes from (MLflow tags, its input dataset), and its log is
one readable line per epoch without the known noise."""

from __future__ import annotations

import hashlib
import re

import pytest
import yaml

from walkvae.config import compose
from walkvae.data.synthetic import write_synthetic
from walkvae.tracking import data_lineage, dvc_hash, source_tags

TINY = ["model.latent_dim=4", "model.filter_width=5", "model.channels=[8,8,8]", "train.data.batch_size=32",
        "train.warmup_steps=2", "train.mlflow.log_model=false"]


def write_lock(root, rel: str, md5: str) -> None:
    lock = {"schema": "2.0", "stages": {"normalize": {"cmd": "python pipelines/normalize.py",
                                                      "outs": [{"path": rel, "hash": "md5", "md5": md5}]}}}
    (root / "dvc.lock").write_text(yaml.safe_dump(lock))


def test_the_windows_hash_comes_from_dvc_lock_when_it_matches_the_file(tmp_path):
    windows = tmp_path / "data" / "normalize" / "windows.npz"
    windows.parent.mkdir(parents=True)
    windows.write_bytes(b"windows v1")
    md5 = hashlib.md5(b"windows v1").hexdigest()
    assert dvc_hash(windows, tmp_path) == (md5, "file")  # no dvc.lock
    write_lock(tmp_path, "data/normalize/windows.npz", md5)
    assert dvc_hash(windows, tmp_path) == (md5, "dvc.lock")
    windows.write_bytes(b"windows v2, not reproduced yet")  # the lock no longer describes the file
    assert dvc_hash(windows, tmp_path) == (hashlib.md5(b"windows v2, not reproduced yet").hexdigest(), "file")


def test_lineage_tags_name_the_source_and_the_windows(tmp_path):
    windows = tmp_path / "data" / "windows.npz"
    windows.parent.mkdir()
    windows.write_bytes(b"x")
    cfg = {"data": {"name": "cmu", "sources": {"cmu": {"root": "/data/mocap/cmu", "glob": "*.bvh"}}}}
    tags = data_lineage(cfg, windows, tmp_path)
    assert tags == {"data.name": "cmu", "data.sources": "cmu", "data.source.cmu.root": "/data/mocap/cmu",
                    "data.windows": "data/windows.npz", "data.windows.md5": hashlib.md5(b"x").hexdigest(),
                    "data.windows.hash_from": "file"}


@pytest.mark.slow
def test_a_training_run_records_its_data_and_code_and_logs_one_line_per_epoch(tmp_path, monkeypatch, capfd):
    from mlflow.tracking import MlflowClient

    from walkvae.train import train

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    windows, stats = write_synthetic(tmp_path / "windows", n=128, seed=1)
    cfg = compose([*TINY, "trainer.max_epochs=3", f"train.data.windows={windows}", f"train.data.stats={stats}",
                   f"train.out_dir={tmp_path / 'vae'}", f"train.metrics_file={tmp_path / 'metrics.json'}",
                   f"train.ckpt_root={tmp_path / 'ckpt'}"])
    capfd.readouterr()
    train(cfg)
    out, err = capfd.readouterr()
    lines = [line for line in out.splitlines() if line.startswith("train: epoch")]
    assert [line.split("  ")[0] for line in lines] == ["train: epoch 1/3", "train: epoch 2/3", "train: epoch 3/3"]
    assert all(re.search(r"val/recon \S+ .* s/epoch  \S+ left$", line) for line in lines), lines
    for noise in ("💡 Tip", "exists and is not empty", "is deprecated", "GPU available"):
        assert noise not in out + err, noise

    client = MlflowClient(uri)
    run = client.search_runs([client.get_experiment_by_name(cfg["train"]["mlflow"]["experiment"]).experiment_id])[0]
    tags = run.data.tags
    md5 = hashlib.md5(windows.read_bytes()).hexdigest()
    assert tags["data.name"] == cfg["data"]["name"] and tags["data.sources"] == ",".join(cfg["data"]["sources"])
    assert tags["data.windows.md5"] == md5 and tags["data.windows.hash_from"] == "file"
    for key, value in source_tags().items():  # git commit and dirty flag
        assert tags[key] == value
    (dataset,) = run.inputs.dataset_inputs
    assert dataset.dataset.digest == md5 and dataset.dataset.name == "windows"
    assert windows.name in dataset.dataset.source
    assert {t.key: t.value for t in dataset.tags}["mlflow.data.context"] == "train"


def test_a_fresh_sqlite_database_is_created_without_mlflow_info_lines(tmp_path):
    """MLflow's "Creating initial MLflow database tables..." lines are held back; its logger is restored."""
    import logging
    import subprocess
    import sys

    uri = f"sqlite:///{tmp_path / 'fresh' / 'mlflow.db'}"
    code = (f"import logging; from walkvae import tracking; tracking.check_tracking({uri!r}); "
            "print(logging.getLogger('mlflow.store.db.utils').level)")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert (tmp_path / "fresh" / "mlflow.db").is_file()
    assert "database tables" not in out.stderr and "INFO" not in out.stderr, out.stderr
    assert out.stdout.split() == [str(logging.NOTSET)]
