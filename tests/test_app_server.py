"""The app's server process: connection timeouts and header limits of both guarded protocols (httptools,
h11) on a live uvicorn server, a model of NaN weights refused at start, and ``walkvae app --workers 2``
with the connections spread over its workers."""

from __future__ import annotations

import dataclasses
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from app_server import free_port, running_app
from conf_sections import app_settings

SETTINGS = app_settings(header_timeout_s=0.3, keep_alive_s=0.3, max_header_bytes=2048)
PIECES_STATUS = {"httptools": b"431", "h11": b"400"}  # headers in pieces: our count, h11's own bound


@pytest.fixture(scope="module", params=sorted(PIECES_STATUS))
def served(request):
    """``(http protocol, port)`` of the test app served with each guarded protocol."""
    with running_app(dataclasses.replace(SETTINGS, http=request.param)) as port:
        yield request.param, port


@pytest.fixture
def port(served):
    return served[1]


def closed_within(sock: socket.socket, seconds: float) -> tuple[bool, bytes]:
    """Whether the server closed the connection within ``seconds``, and what it sent before."""
    sock.settimeout(seconds)
    received = b""
    try:
        while chunk := sock.recv(4096):
            received += chunk
        return True, received
    except TimeoutError:
        return False, received


def request(host: str = "localhost") -> bytes:
    return f"GET /api/info HTTP/1.1\r\nHost: {host}\r\n\r\n".encode()


def test_a_silent_connection_is_closed(port):
    with socket.create_connection(("127.0.0.1", port)) as sock:
        closed, received = closed_within(sock, 5)
    assert closed and received == b""


def test_headers_sent_slowly_are_cut_off(port):
    """Slowloris: each header line in time to reset an idle timer, the whole never complete."""
    with socket.create_connection(("127.0.0.1", port)) as sock:
        sock.sendall(b"GET /api/info HTTP/1.1\r\nHost: localhost\r\n")
        t0 = time.monotonic()
        closed = False
        while time.monotonic() - t0 < 5 and not closed:
            try:
                sock.sendall(b"X-Slow: 1\r\n")
            except OSError:
                closed = True
                break
            closed, received = closed_within(sock, 0.1)
        assert closed and time.monotonic() - t0 < 5


def test_a_prompt_request_is_served_then_the_idle_connection_closed(port):
    with socket.create_connection(("127.0.0.1", port)) as sock:
        sock.sendall(request())
        closed, received = closed_within(sock, 5)
    assert closed and received.startswith(b"HTTP/1.1 200") and b"x-frame-options: DENY" in received


def test_oversized_headers_and_foreign_hosts_are_refused(served):
    http, port = served
    with socket.create_connection(("127.0.0.1", port)) as sock:
        sock.sendall(b"GET /api/info HTTP/1.1\r\nHost: localhost\r\nX-Big: " + b"a" * 4000 + b"\r\n\r\n")
        _, received = closed_within(sock, 5)
    assert received.startswith(b"HTTP/1.1 431")
    with socket.create_connection(("127.0.0.1", port)) as sock:  # headers that never end
        sock.sendall(b"GET /api/info HTTP/1.1\r\nHost: localhost\r\nX-Big: " + b"a" * 4000)
        _, received = closed_within(sock, 5)
    assert received.startswith(b"HTTP/1.1 " + PIECES_STATUS[http])
    with socket.create_connection(("127.0.0.1", port)) as sock:
        sock.sendall(request("evil.example"))
        _, received = closed_within(sock, 5)
    assert received.startswith(b"HTTP/1.1 400") and b"is not allowed" in received


def test_headers_are_bounded_across_reads_and_bodies_are_not_counted_as_headers(served):
    http, port = served
    with socket.create_connection(("127.0.0.1", port)) as sock:  # many small reads, none over the bound
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.sendall(b"GET /api/info HTTP/1.1\r\nHost: localhost\r\n")
        received = b""
        for _ in range(40):  # within the header deadline; until the server answers (sending on would reset)
            sock.sendall(b"X-Many: " + b"b" * 90 + b"\r\n")
            if received := closed_within(sock, 0.003)[1]:
                break
        received += closed_within(sock, 5)[1]
    assert received.startswith(b"HTTP/1.1 " + PIECES_STATUS[http])
    body = b'{"sliders": [0.5, 0.0, 0.0], "pad": "' + b"c" * 60000 + b'"}'  # refused by the app (422), not as headers
    post = (b"POST /api/clip HTTP/1.1\r\nHost: localhost\r\nContent-Type: application/json\r\n"
            b"Content-Length: %d\r\n\r\n%s" % (len(body), body))
    with socket.create_connection(("127.0.0.1", port)) as sock:  # two requests pipelined in one write
        sock.sendall(post + request())
        _, received = closed_within(sock, 5)
    assert received.startswith(b"HTTP/1.1 422") and received.count(b"HTTP/1.1 200") == 1


def untrained_model_dir(tmp_path: Path) -> Path:
    from walkvae.config import compose
    from walkvae.features.local_frame import num_channels
    from walkvae.models.directory import write_untrained

    return write_untrained(tmp_path / "vae", compose()["model"], np.zeros(num_channels()),
                     np.ones(num_channels()))


def test_a_model_of_nan_weights_is_refused_at_load(tmp_path):
    from walkvae.models.directory import MODEL_FILES
    from walkvae.synthesis.decode import load_synthesizer

    model_dir = untrained_model_dir(tmp_path)
    weights = torch.load(model_dir / MODEL_FILES["weights"])
    name = next(iter(weights))
    weights[name].fill_(float("nan"))
    torch.save(weights, model_dir / MODEL_FILES["weights"])
    with pytest.raises(ValueError, match=rf"the model's weights are not finite \({name}"):
        load_synthesizer(model_dir)


def app_with_workers(tmp_path: Path, workers: int = 2) -> tuple[subprocess.Popen, int]:
    """``walkvae app --workers N`` on a free port with an untrained model: the process and the port."""
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "walkvae.cli", "app", "--model", str(untrained_model_dir(tmp_path)),
                             "--port", str(port), "--workers", str(workers)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return proc, port


def listening_workers(proc: subprocess.Popen) -> dict[int, str]:
    """Worker pid -> the listening socket it holds (``socket:[inode]``), for the workers listening now."""
    import psutil

    out = {}
    for child in psutil.Process(proc.pid).children():
        try:
            if "spawn_main" in " ".join(child.cmdline()):  # a worker, not the resource tracker
                for c in child.net_connections():
                    if c.status == psutil.CONN_LISTEN:
                        out[child.pid] = os.readlink(f"/proc/{child.pid}/fd/{c.fd}")
        except (psutil.NoSuchProcess, FileNotFoundError):
            continue
    return out


def wait_for_workers(proc: subprocess.Popen, workers: int, deadline: float, exclude: int | None = None) -> dict:
    """:func:`listening_workers` once ``workers`` of them (none of them ``exclude``) listen."""
    while True:
        found = listening_workers(proc)
        if len(found) == workers and exclude not in found:
            return found
        assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
        assert time.monotonic() < deadline, f"{len(found)} of {workers} workers listen"
        time.sleep(0.3)


@pytest.mark.slow
def test_workers_option_serves_from_several_processes(tmp_path):
    import httpx
    import psutil

    proc, port = app_with_workers(tmp_path)
    try:
        listening = wait_for_workers(proc, 2, time.monotonic() + 120)  # each loads the model first
        assert len(set(listening.values())) == 2, listening  # a socket each
        with httpx.Client(trust_env=False, timeout=5) as http:
            clip = http.post(f"http://127.0.0.1:{port}/api/clip", json={"sliders": [0, 0, 0]})
            assert clip.status_code == 200 and clip.json()["num_frames"] == 61
        clients = [socket.create_connection(("127.0.0.1", port)) for _ in range(40)]  # all at once, as a load
        try:
            for sock in clients:  # each connection served, so each has been accepted by a worker
                sock.sendall(b"GET /api/info HTTP/1.1\r\nHost: localhost\r\n\r\n")
                sock.settimeout(10)
                assert sock.recv(16).startswith(b"HTTP/1.1 200")
            served = [sum(c.status == psutil.CONN_ESTABLISHED and c.laddr.port == port
                          for c in psutil.Process(pid).net_connections()) for pid in listening]
            assert sum(served) == 40 and min(served) >= 8, served  # one shared socket gave one worker nearly all
        finally:
            for sock in clients:
                sock.close()
    finally:
        proc.terminate()
        proc.wait(timeout=30)


@pytest.mark.slow
def test_a_worker_that_dies_is_started_again_on_its_socket(tmp_path):
    import signal

    import httpx

    proc, port = app_with_workers(tmp_path)
    try:
        deadline = time.monotonic() + 120
        before = wait_for_workers(proc, 2, deadline)
        victim = min(before)
        os.kill(victim, signal.SIGKILL)
        after = wait_for_workers(proc, 2, deadline, exclude=victim)  # a new worker, on the dead one's socket
        assert set(after.values()) == set(before.values())
        with httpx.Client(trust_env=False, timeout=10) as http:
            for _ in range(20):  # new connections hash onto both sockets; every one is served
                assert http.get(f"http://127.0.0.1:{port}/api/info", headers={"Connection": "close"}).status_code == 200
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    assert b"died; starting it again" in proc.stderr.read()


def test_a_port_in_use_is_one_line_and_exit_2(tmp_path):
    model_dir = untrained_model_dir(tmp_path)
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        done = subprocess.run([sys.executable, "-m", "walkvae.cli", "app", "--model", str(model_dir), "--port",
                               str(port), "--workers", "2"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr[-2000:]
    assert f"app.port: cannot listen on 127.0.0.1:{port}" in done.stderr and "Traceback" not in done.stderr
