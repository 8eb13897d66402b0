"""One base class for walkvae's expected errors, and one runner that makes a stage stop on one with one
line on stderr and exit status 2 (anything else keeps its traceback)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from walkvae.compare import CompareError
from walkvae.config import PROJECT_ROOT, compose, params_text
from walkvae.data.datamodule import WindowsFileError
from walkvae.data.ingest import SourceConfigError
from walkvae.errors import ANALYSIS_INPUT_ERRORS, WalkvaeError, run_stage
from walkvae.models.lit_vae import NonFiniteLossError
from walkvae.motion.bvh import BVHError
from walkvae.motion.retarget import RetargetError
from walkvae.runs import RunsError
from walkvae.tracking import TrackingError
from walkvae.train import ConfigError, TrainingError


@pytest.mark.parametrize(
    ("cls", "builtin"),
    [(ConfigError, ValueError), (TrainingError, RuntimeError), (TrackingError, RuntimeError),
     (WindowsFileError, ValueError), (SourceConfigError, ValueError), (RetargetError, ValueError),
     (NonFiniteLossError, RuntimeError), (CompareError, RuntimeError), (RunsError, RuntimeError)],
)
def test_each_expected_error_is_a_walkvae_error_and_still_what_it_was(cls, builtin):
    assert issubclass(cls, WalkvaeError) and issubclass(cls, builtin)  # old except clauses still catch it
    with pytest.raises(builtin):
        raise cls("x")


def test_a_bvh_error_keeps_its_file_and_line():
    err = BVHError("walk.bvh", 7, "bad channel count")
    assert isinstance(err, WalkvaeError) and isinstance(err, ValueError)
    assert str(err).startswith("walk.bvh:7:")


def stop(main, **kwargs) -> int:
    with pytest.raises(SystemExit) as exit_:
        run_stage(main, **kwargs)
    return exit_.value.code


def test_run_stage_prints_an_expected_error_as_one_line_and_exits_2(capsys):
    def main():
        raise ConfigError("model.latent_dim must be an integer,\n  got 'x'")

    assert stop(main, name="train") == 2
    captured = capsys.readouterr()
    assert captured.err == "train: model.latent_dim must be an integer, got 'x'\n" and captured.out == ""


def test_run_stage_names_the_stage_by_its_script(capsys):
    assert stop(lambda: (_ for _ in ()).throw(TrackingError("no server"))) == 2
    assert capsys.readouterr().err == "test_errors: no server\n"  # this file's name: the stage's script


def test_run_stage_passes_the_status_through_and_keeps_bugs_loud():
    assert stop(lambda: 0) == 0
    assert stop(lambda: None) == 0
    assert stop(lambda: 1) == 1  # "ran, but found nothing to work on" stays 1

    def bug():
        return 1 / 0

    with pytest.raises(ZeroDivisionError):  # not an expected error: the traceback stays
        run_stage(bug)
    with pytest.raises(KeyError):
        run_stage(lambda: {}["x"])


def test_run_stage_also_reports_the_builtin_errors_a_stage_names(capsys):
    def main():
        raise ValueError("sliders are for a 3-d latent")

    assert stop(main, name="evaluate", also=ANALYSIS_INPUT_ERRORS) == 2
    assert capsys.readouterr().err == "evaluate: sliders are for a 3-d latent\n"


def test_a_stage_script_stopped_by_a_bad_config_says_one_line(tmp_path):
    params = compose(["data=cmu", "data.sources.cmu.rig=no_such_rig"])
    (tmp_path / "params.yaml").write_text(params_text(params))
    run = subprocess.run([sys.executable, "pipelines/retarget.py", str(tmp_path / "params.yaml")], cwd=PROJECT_ROOT,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 2, run.stderr[-2000:]
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("retarget: data.sources.cmu.rig: ") and "no_such_rig" in lines[0]
    assert "Traceback" not in run.stderr
