"""Shared by the benchmarks: a model directory (given, or a freshly initialised one), a server process."""

from __future__ import annotations

import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from walkvae.config import PROJECT_ROOT, compose, load_params
from walkvae.features.local_frame import num_channels
from walkvae.motion import quat
from walkvae.motion.fk import fk
from walkvae.synthesis.export import skeleton_conf_parts


def project_params() -> dict:
    params_file = PROJECT_ROOT / "params.yaml"
    return load_params(params_file) if params_file.is_file() else compose()


def tpose_stats(params: dict) -> tuple[np.ndarray, np.ndarray]:
    """Normaliser stats centred on the common skeleton's T-pose (so an untrained model draws a person)."""
    _, parents, offsets = skeleton_conf_parts(params.get("skeleton"))
    if offsets is None:
        return np.zeros(num_channels()), np.ones(num_channels())
    local = offsets[None].copy()
    _, pos = fk(quat.identity((1, len(parents))), local, parents)
    pos = pos[0] - pos[0, :, 1].min() * np.array([0.0, 1.0, 0.0])  # feet on the ground
    mean = np.concatenate([pos.ravel(), [0.0, 1.2, 0.0]])
    return mean, np.full(num_channels(), 0.05)


def model_dir_or_untrained(model: str | None, params: dict) -> tuple[Path, str]:
    """``(directory, description)``: the given trained model, or a fresh one of the default model config."""
    if model:
        return Path(model), f"trained model {model}"
    from walkvae.models.directory import write_untrained

    mean, std = tpose_stats(params)
    path = write_untrained(Path(tempfile.mkdtemp(prefix="walkvae-bench-")), params["model"], mean, std)
    return path, f"freshly initialised model of the default config ({params['model'].get('channels')} channels)"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def listening(proc: subprocess.Popen, workers: int) -> bool:
    """Whether each of the ``workers`` worker processes of ``walkvae app`` listens (one worker: the server
    itself). Each worker has a socket of its own, and connections made before one listens all go to the
    others, so a load must not start before all of them do."""
    import psutil

    if workers == 1:
        return True
    children = [c for c in psutil.Process(proc.pid).children() if "spawn_main" in " ".join(c.cmdline())]
    return len(children) == workers and all(
        any(c.status == psutil.CONN_LISTEN for c in child.net_connections()) for child in children)


def start_server(model_dir: Path, port: int, timeout_s: float = 120.0, workers: int = 1,
                 extra_args: tuple[str, ...] = ()) -> subprocess.Popen:
    """``walkvae app`` (``--workers``, then ``extra_args``) in a child process, returned once ``/api/info``
    answers and every worker listens."""
    import httpx

    log = tempfile.TemporaryFile()  # a file, not a pipe: a full pipe would stall the server
    command = [sys.executable, "-m", "walkvae.cli", "app", "--model", str(model_dir), "--port", str(port),
               "--workers", str(workers), *extra_args]
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=log)
    deadline = time.monotonic() + timeout_s
    with httpx.Client(trust_env=False, timeout=2) as http:
        while True:
            try:
                if http.get(f"http://127.0.0.1:{port}/api/info").status_code == 200 and listening(proc, workers):
                    return proc
            except httpx.HTTPError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                stop_server(proc)
                log.seek(0)
                raise RuntimeError(f"walkvae app did not start: {log.read().decode()[-2000:]}")
            time.sleep(0.2)


def stop_server(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()


def percentiles(values_ms, qs=(50, 95, 99)) -> dict[str, float]:
    values = np.asarray(values_ms, dtype=np.float64)
    return {f"p{q}": float(np.percentile(values, q)) for q in qs} | {"mean": float(values.mean()), "n": len(values)}
