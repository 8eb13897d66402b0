"""The README's DVC experiment grid: experiments queued with ``dvc exp run --queue`` and run by
``dvc queue start`` in temporary copies of the project (no .venv there, workers spawned as ``dvc`` from
PATH), each running the code of its copy, then compared by ``dvc exp show``."""

from __future__ import annotations

import json
import subprocess
import time

import pytest

from conftest import pipeline_env, run_pipeline_copy
from walkvae.config import PROJECT_ROOT

pytestmark = pytest.mark.slow


def run(root, *cmd: str, env: dict) -> str:
    out = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True, timeout=1500)
    assert out.returncode == 0, f"{' '.join(cmd)} failed:\n{out.stdout[-4000:]}\n{out.stderr[-4000:]}"
    return out.stdout


def test_two_queued_smoke_experiments_run_and_show(tmp_path):
    root = run_pipeline_copy(tmp_path, ["experiment=smoke"])
    # As a user runs it: in the project, the environment activated, no project root forced by the
    # environment (each queued experiment must read the params.yaml of its own temporary copy).
    env = {k: v for k, v in pipeline_env(root).items() if k != "WALKVAE_PROJECT_ROOT"}
    # each experiment must run the code of its own copy, not the checkout the environment has installed
    (root / "src" / "walkvae" / "__init__.py").write_text('print(f"walkvae code: {__file__}")\n')
    run(root, "git", "add", "-A", env=env)
    run(root, "git", "commit", "-qm", "smoke pipeline", env=env)
    params_before = (root / "params.yaml").read_text()
    # DVC's Hydra composition (.dvc/config) writes each experiment's params.yaml from conf/ and its -S
    # overrides alone: these run the default config, whose 200 warm-up steps do not fit in 1 epoch (53 steps)
    for epochs in (1, 2):
        run(root, "dvc", "exp", "run", "--queue", "-n", f"epochs{epochs}", "-S", f"trainer.max_epochs={epochs}",
            "-S", "train.warmup_steps=10", env=env)
    run(root, "dvc", "queue", "start", "-j", "1", env=env)
    deadline = time.monotonic() + 1500
    while True:
        status = run(root, "dvc", "queue", "status", env=env)
        if "Queued" not in status and "Running" not in status:
            break
        assert time.monotonic() < deadline, status
        time.sleep(5)
    logs = run(root, "dvc", "queue", "logs", "epochs1", env=env)
    assert status.count("Success") == 2, status + logs
    ran = {line.split("walkvae code: ", 1)[1].strip() for line in logs.splitlines() if "walkvae code: " in line}
    assert ran and not any(path.startswith((str(PROJECT_ROOT / "src"), str(root / "src"))) for path in ran), ran
    shown = json.loads(run(root, "dvc", "exp", "show", "--json", env=env))
    runs = {}
    for commit in shown:
        for exp in commit.get("experiments") or []:
            for rev in exp.get("revs") or []:
                runs[rev.get("name")] = rev["data"]
    assert {"epochs1", "epochs2"} <= set(runs), sorted(runs)
    for epochs in (1, 2):
        data = runs[f"epochs{epochs}"]
        assert data["params"]["params.yaml"]["data"]["trainer"]["max_epochs"] == epochs
        metrics = data["metrics"]
        assert metrics["reports/train_metrics.json"]["data"]["epochs"] == epochs, metrics
        headline = metrics["reports/headline.json"]["data"]
        assert headline["recon"]["mpjpe_local_cm"] > 0 and "n_pass" in headline["claims"], headline
    assert (root / "params.yaml").read_text() == params_before  # the workspace is left as it was
    table = run(root, "dvc", "exp", "show", "--csv", env=env)
    header = table.splitlines()[0].split(",")
    assert {"trainer.max_epochs", "recon.mpjpe_local_cm", "claims.n_pass"} <= set(header), header
    assert "epochs1" in table and "epochs2" in table
