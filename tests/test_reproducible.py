"""Byte-reproducible outputs: the same content written twice, a day apart, in other folders, gives the same bytes
(DVC compares stage outputs by hash); the training run's own files are covered in test_train.py."""

from __future__ import annotations

import hashlib
import json
import subprocess
import time
import zipfile

import numpy as np
import pytest
import torch

from walkvae.files import ZIP_EPOCH, atomic_torch_save, save_figure, write_npz
from walkvae.io import ClipReader, write_motions
from walkvae.models import ConvVAE
from walkvae.models.callbacks import EpochHistory, ResumeCheckpoint, portable_checkpoint
from walkvae.models.directory import MODEL_FILES, load_trained
from walkvae.motion.skeleton import Motion, Skeleton
from walkvae.tracking import source_tags


def digest(path) -> str:
    return hashlib.md5(path.read_bytes()).hexdigest()


@pytest.fixture()
def clock(monkeypatch):
    """``clock.later()`` moves the wall clock a day ahead (what ``zipfile`` and figure writers would stamp)."""
    real = time.time

    class Clock:
        @staticmethod
        def later() -> None:
            monkeypatch.setattr(time, "time", lambda: real() + 86_400)

    return Clock()


def two_clips() -> list[tuple[str, Motion, dict]]:
    sk = Skeleton(("root", "a"), np.array([-1, 0]), np.array([[0.0, 0, 0], [0, 1, 0]]),
                  (("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation"), ("Zrotation",)))
    rot = np.tile([1.0, 0, 0, 0], (5, 2, 1))
    return [(name, Motion(sk, rot, np.zeros((5, 2, 3)), fps=60.0, source=f"{name}.bvh"), {"subject": "s1"})
            for name in ("c1", "c2")]


def test_clip_store_bytes_do_not_depend_on_the_time_of_writing(tmp_path, clock):
    write_motions(tmp_path / "a" / "s.npz", iter(two_clips()), meta={"source": "x"})
    clock.later()
    write_motions(tmp_path / "b" / "s.npz", iter(two_clips()), meta={"source": "x"})
    assert digest(tmp_path / "a" / "s.npz") == digest(tmp_path / "b" / "s.npz")
    with zipfile.ZipFile(tmp_path / "a" / "s.npz") as zf:
        assert {info.date_time for info in zf.infolist()} == {ZIP_EPOCH}  # the index member too
    with ClipReader(tmp_path / "b" / "s.npz") as store:
        assert store.names == ["c1", "c2"] and store.meta["source"] == "x"


def test_write_npz_is_np_savez_without_platform_or_clock(tmp_path, clock):
    arrays = {"X": np.arange(12, dtype=np.float32).reshape(3, 4), "split": np.array(["train", "val", "test"])}
    write_npz(tmp_path / "a.npz", arrays)
    np.savez(tmp_path / "numpy.npz", **arrays)
    clock.later()
    write_npz(tmp_path / "b.npz", arrays)
    assert digest(tmp_path / "a.npz") == digest(tmp_path / "b.npz") == digest(tmp_path / "numpy.npz")
    with np.load(tmp_path / "b.npz", allow_pickle=False) as back:
        assert list(back.files) == ["X", "split"] and np.array_equal(back["split"], arrays["split"])


def test_torch_files_do_not_depend_on_the_file_they_are_written_to(tmp_path):
    state = ConvVAE(latent_dim=4, filter_width=5, channels=(4, 4, 4)).state_dict()
    atomic_torch_save(state, tmp_path / "a" / "vae.pt")
    atomic_torch_save(state, tmp_path / "b" / "other_name.pt")
    assert digest(tmp_path / "a" / "vae.pt") == digest(tmp_path / "b" / "other_name.pt")
    back = torch.load(tmp_path / "b" / "other_name.pt", weights_only=True)
    assert all(torch.equal(back[k], v) for k, v in state.items())
    assert not list((tmp_path / "a").glob(".*"))  # no temporary file left behind


@pytest.mark.parametrize("save_weights", ["torch.save to the path", "atomic_torch_save"])
def test_model_dirs_of_either_weights_writer_load(tmp_path, save_weights):
    """Model directories written before weights were serialised in memory still load, as do new ones."""
    kwargs = {"latent_dim": 4, "filter_width": 5, "channels": [4, 4, 4]}
    vae = ConvVAE(**kwargs)
    if save_weights == "atomic_torch_save":
        atomic_torch_save(vae.state_dict(), tmp_path / MODEL_FILES["weights"])
    else:
        torch.save(vae.state_dict(), tmp_path / MODEL_FILES["weights"])
    np.savez(tmp_path / MODEL_FILES["stats"], mean=np.zeros(66, np.float32), std=np.ones(66, np.float32))
    (tmp_path / MODEL_FILES["config"]).write_text(json.dumps({"model": kwargs, "timing": {}, "mlflow": {}}))
    back = load_trained(tmp_path)
    assert all(torch.equal(back.state_dict()[k], v) for k, v in vae.state_dict().items())


def draw():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot([0, 1, 4], label="x")
    ax.legend()
    return fig


@pytest.mark.parametrize("suffix", [".png", ".pdf"])
def test_figures_carry_no_date_or_library_version(tmp_path, clock, suffix):
    save_figure(draw(), tmp_path / f"a{suffix}", dpi=60)
    clock.later()
    save_figure(draw(), tmp_path / f"b{suffix}", dpi=60)
    assert digest(tmp_path / f"a{suffix}") == digest(tmp_path / f"b{suffix}")
    assert b"atplotlib" not in (tmp_path / f"a{suffix}").read_bytes()  # no "Software: Matplotlib version …"


def test_figures_in_formats_that_cannot_be_reproduced_are_refused(tmp_path):
    with pytest.raises(ValueError, match="svg"):
        save_figure(draw(), tmp_path / "a.svg")
    assert not (tmp_path / "a.svg").exists()


class FakeTrainer:
    def __init__(self, epoch: int):
        self.current_epoch = epoch
        self.callback_metrics = {"train/recon": torch.tensor(0.5), "val/recon": torch.tensor(0.25)}


def test_epoch_history_keeps_timings_out_of_the_history():
    logged = []
    history = EpochHistory(on_epoch=logged.append)
    for epoch in (0, 1):
        history.on_train_epoch_start(FakeTrainer(epoch), None)
        history.on_train_epoch_end(FakeTrainer(epoch), None)
    assert history.history == [{"epoch": e, "train/recon": 0.5, "val/recon": 0.25} for e in (0, 1)]
    assert history.state_dict()["history"] == history.history  # what the checkpoint keeps
    assert [row["epoch"] for row in logged] == [0, 1] and all(row["time/epoch_s"] >= 0 for row in logged)


def test_portable_checkpoint_drops_the_resume_folder_paths(tmp_path):
    resume = ResumeCheckpoint(tmp_path / "ckpt" / "abc123")
    checkpoint = {"epoch": 2, "state_dict": {"w": torch.ones(2)},
                  "callbacks": {resume.state_key: resume.state_dict(), "EpochHistory": {"history": []}}}
    assert str(tmp_path) in repr(checkpoint)
    portable = portable_checkpoint(checkpoint)
    assert portable["callbacks"] == {"EpochHistory": {"history": []}} and portable["epoch"] == 2
    assert str(tmp_path) not in repr(portable)
    assert resume.state_key in checkpoint["callbacks"]  # the original is left as it was


def test_runs_are_tagged_with_the_commit_and_whether_code_differs_from_it(tmp_path):
    assert source_tags(tmp_path) == {}  # not a git checkout

    def git(*args):
        env = {"GIT_AUTHOR_NAME": "walkvae", "GIT_AUTHOR_EMAIL": "walkvae@localhost",
               "GIT_COMMITTER_NAME": "walkvae", "GIT_COMMITTER_EMAIL": "walkvae@localhost", "PATH": "/usr/bin:/bin"}
        return subprocess.run(["git", *args], cwd=tmp_path, env=env, capture_output=True, text=True, check=True).stdout

    git("init", "-q")
    (tmp_path / "train.py").write_text("x = 1\n")
    (tmp_path / "dvc.lock").write_text("stages: {}\n")
    git("add", "-A")
    git("commit", "-qm", "code")
    head = git("rev-parse", "HEAD").strip()
    (tmp_path / "dvc.lock").write_text("stages: {train: {}}\n")  # dvc repro rewrites the lock as it goes
    (tmp_path / "notes.txt").write_text("untracked\n")
    assert source_tags(tmp_path) == {"mlflow.source.git.commit": head, "git.dirty": "false"}
    (tmp_path / "train.py").write_text("x = 2\n")
    assert source_tags(tmp_path) == {"mlflow.source.git.commit": head, "git.dirty": "true"}
