"""Several server processes on one port, each accepting on its own socket.

uvicorn's own supervisor hands every worker the same listening socket, and whichever worker wakes first
accepts the whole backlog: 200 clients that connect at once all land on one worker while the other idles
(measured: 205 open sockets in one worker, 5 in the other; 387 requests/s where two workers serve 750).
Connections are kept alive, so that split lasts as long as the clients do. Here each worker listens on a
socket of its own, all bound to the same address with ``SO_REUSEPORT``; the kernel then hashes every new
connection to one of them, so the workers get about equal shares, whenever the clients connect.

The sockets are bound once, in the supervising process, and stay open there: a worker that dies is
started again on its socket, and connections that arrive meanwhile wait in that socket's backlog.
"""

from __future__ import annotations

import logging
import signal
import socket
import threading

from walkvae.errors import WalkvaeError

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

logger = logging.getLogger("uvicorn.error")


class WorkerStartError(WalkvaeError, RuntimeError):
    """A worker process could not start serving (its app, or its socket, is broken)."""


def reuse_port_sockets(host: str, port: int, count: int) -> list[socket.socket]:
    """``count`` TCP sockets bound to ``(host, port)`` with ``SO_REUSEPORT`` (not yet listening: each
    worker listens on its own). An address that cannot be bound raises ``OSError`` naming it."""
    if not hasattr(socket, "SO_REUSEPORT"):
        raise OSError("this system has no SO_REUSEPORT: run the app with one worker")
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sockets = []
    try:
        for _ in range(count):
            sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
            sockets.append(sock)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
            try:
                sock.bind((host, port))
            except OSError as err:
                raise OSError(err.errno, f"cannot listen on {host}:{port}: {err.strerror}") from None
            sock.set_inheritable(True)
    except OSError:
        for sock in sockets:
            sock.close()
        raise
    return sockets


class WorkerPool:
    """One uvicorn worker process per socket (``config`` a uvicorn config whose app is a factory import
    string), kept alive until SIGINT or SIGTERM: a worker that dies or stops answering its health check
    is replaced on the same socket; one that fails before it starts serving stops the pool (it would fail
    the same way again)."""

    def __init__(self, config, sockets: list[socket.socket]):
        self.config, self.sockets = config, sockets
        self.processes: list = []
        self.stop = threading.Event()

    def _start(self, sock: socket.socket):
        from uvicorn.supervisors.multiprocess import Process

        process = Process(self.config, [sock])
        process.start()
        return process

    def _replace_dead(self) -> None:
        from uvicorn.config import STARTUP_FAILURE

        for index, process in enumerate(self.processes):
            if self.stop.is_set() or process.is_alive(timeout=self.config.timeout_worker_healthcheck):
                continue
            process.kill()
            process.join()
            if process.exitcode == STARTUP_FAILURE:
                self.stop.set()
                raise WorkerStartError(f"app worker {index + 1} of {len(self.processes)} failed to start "
                                       "(see its message above)")
            logger.warning("app worker %d (pid %s) died; starting it again", index + 1, process.pid)
            self.processes[index] = self._start(self.sockets[index])

    def run(self) -> None:
        previous = {sig: signal.signal(sig, lambda *_: self.stop.set()) for sig in STOP_SIGNALS}
        try:
            self.processes = [self._start(sock) for sock in self.sockets]
            while not self.stop.wait(0.5):
                self._replace_dead()
        finally:
            for process in self.processes:
                process.terminate()
            for process in self.processes:
                process.join()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
