import os
from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parents[1]
# ../shared/mocap beside the checkout, or $WALKVAE_MOCAP_ROOT (a checkout elsewhere, e.g. a git worktree)
MOCAP_ROOT = Path(os.environ.get("WALKVAE_MOCAP_ROOT") or PROJECT_ROOT.parent / "shared" / "mocap")
DATA_DIR = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="session")
def mocap_root() -> Path:
    if not (MOCAP_ROOT / "cmu").is_dir():
        pytest.fail(f"real motion capture expected at {MOCAP_ROOT} (../shared/mocap beside the checkout)")
    return MOCAP_ROOT


# two clips of the val subject 12 and test subjects 05, 29, 49 besides four train subjects
CMU_SMOKE_CLIPS = [
    "02_01.bvh", "16_11.bvh", "35_01.bvh", "07_01.bvh", "12_01.bvh", "05_01.bvh", "29_01.bvh", "49_01.bvh",
]


def pipeline_env(dest: Path) -> dict[str, str]:
    """The environment commands run with in a project copy at ``dest`` (its own root and MLflow store), the
    venv running the tests activated (dvc.yaml's commands run ``python`` from PATH)."""
    import os
    import sys

    path = f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"
    return {**os.environ, "PATH": path, "VIRTUAL_ENV": sys.prefix,
            "WALKVAE_PROJECT_ROOT": str(dest), "MLFLOW_TRACKING_URI": f"sqlite:///{dest / 'mlflow.db'}",
            "GIT_AUTHOR_NAME": "walkvae", "GIT_AUTHOR_EMAIL": "walkvae@localhost",
            "GIT_COMMITTER_NAME": "walkvae", "GIT_COMMITTER_EMAIL": "walkvae@localhost"}


def run_in_copy(dest: Path, *cmd: str) -> str:
    """Run ``cmd`` in the project copy at ``dest``; its stdout (a failure shows the tail of both streams)."""
    import subprocess

    out = subprocess.run(cmd, cwd=dest, env=pipeline_env(dest), capture_output=True, text=True, timeout=1500)
    assert out.returncode == 0, f"{' '.join(cmd)} failed:\n{out.stdout[-4000:]}\n{out.stderr[-4000:]}"
    return out.stdout


def run_pipeline_copy(dest: Path, overrides: list[str]) -> Path:
    """A copy of the project (tracked files) at ``dest``, its params composed with ``overrides`` and the
    whole DVC pipeline run there by ``dvc repro``, as a newcomer would; returns the copy's root."""
    import shutil
    import subprocess
    import sys

    files = subprocess.run(["git", "ls-files", "-z"], cwd=PROJECT_ROOT, capture_output=True, check=True).stdout
    for name in filter(None, files.decode().split("\0")):
        src = PROJECT_ROOT / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)
    (dest / ".venv").symlink_to(Path(sys.prefix), target_is_directory=True)  # the venv running the tests
    run_in_copy(dest, "git", "init", "-q")
    run_in_copy(dest, sys.executable, "-m", "walkvae.config", *overrides)
    run_in_copy(dest, "git", "add", "-A")
    run_in_copy(dest, "git", "commit", "-qm", "copy")
    run_in_copy(dest, str(dest / ".venv" / "bin" / "dvc"), "repro")
    return dest


@pytest.fixture(scope="session")
def cmu_pipeline(tmp_path_factory, mocap_root) -> Path:
    """The pipeline at smoke size on eight real CMU walks (train, val and test subjects); their 24 training
    windows with every factor observed are too few for the phase coupling's 12 coefficients (36 needed),
    so it is off."""
    clips = "[" + ",".join(CMU_SMOKE_CLIPS) + "]"
    return run_pipeline_copy(
        tmp_path_factory.mktemp("cmu_pipeline"),
        ["data=cmu", "experiment=smoke", f"paths.mocap_root={mocap_root}", f"data.sources.cmu.clips={clips}",
         "analysis.pca.phase_coupling=false"],
    )
