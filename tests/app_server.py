"""The app served for real on a free loopback port, in a thread, for the tests that talk HTTP to it."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

import synthesis_doubles as doubles
from walkvae.app.server import AppSettings, asgi_app, uvicorn_config


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def running_app(settings: AppSettings, synth=None) -> Iterator[int]:
    """The app of ``synth`` (default: the procedural test walker) with ``settings``, served until the block
    ends; its port."""
    import uvicorn

    port = free_port()
    synth = doubles.make_synthesizer() if synth is None else synth
    server = uvicorn.Server(uvicorn_config(asgi_app(synth, settings), settings, "127.0.0.1", port))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started:
        if time.monotonic() > deadline or not thread.is_alive():
            pytest.fail("the app server did not start")
        time.sleep(0.05)
    try:
        yield port
    finally:
        server.should_exit = True
        thread.join(timeout=10)
