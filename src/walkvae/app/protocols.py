"""uvicorn's HTTP protocols with the guards the app needs at the connection level.

uvicorn alone waits for ever on a slow or silent client, and its httptools protocol buffers request
headers of any size. Both guarded protocols close a connection whose request headers are not complete
``header_timeout_s`` after their first byte (or after the connection opened). Header size: h11 bounds
headers that arrive in pieces itself (``h11_max_incomplete_event_size``: 400); the httptools protocol
counts the bytes of incomplete headers and answers 431 over ``max_header_bytes``. Headers that arrive
whole are bounded by the app's ``Guard`` (431). Both settings are attributes of the uvicorn config,
set by :func:`walkvae.app.server.uvicorn_config` (they are pickled to worker processes with it).

``PROTOCOLS`` maps the ``app.http`` setting to its class: ``httptools`` (C parser, the default: 15 % less
server CPU per request than h11) or ``h11`` (pure Python).
"""

from __future__ import annotations

import asyncio
import json

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol
from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

SECURITY_HEADERS = [
    (b"x-content-type-options", b"nosniff"),
    (b"x-frame-options", b"DENY"),
    (b"content-security-policy", b"default-src 'self'; img-src 'self' data: blob:; object-src 'none'; "
                                 b"base-uri 'none'; form-action 'none'; frame-ancestors 'none'"),
    (b"referrer-policy", b"no-referrer"),
    (b"cross-origin-opener-policy", b"same-origin"),
]
DEFAULT_HEADER_TIMEOUT_S = 10.0
DEFAULT_MAX_HEADER_BYTES = 16384


class HeaderDeadline:
    """The header deadline of a uvicorn protocol (a mixin before it): armed when the connection opens and
    at a request's first byte, disarmed once its headers are complete; when it expires the connection is
    closed. Also reads ``max_header_bytes`` from the config."""

    header_deadline: asyncio.TimerHandle | None = None

    def __init__(self, config, *args, **kwargs):
        super().__init__(config, *args, **kwargs)
        self.header_timeout_s = float(getattr(config, "header_timeout_s", DEFAULT_HEADER_TIMEOUT_S))
        self.max_header_bytes = int(getattr(config, "max_header_bytes", DEFAULT_MAX_HEADER_BYTES))

    def connection_made(self, transport) -> None:
        super().connection_made(transport)
        self._arm_header_deadline()

    def connection_lost(self, exc) -> None:
        self._disarm_header_deadline()
        super().connection_lost(exc)

    def _arm_header_deadline(self) -> None:
        if self.header_deadline is None:
            self.header_deadline = self.loop.call_later(self.header_timeout_s, self._headers_too_slow)

    def _disarm_header_deadline(self) -> None:
        if self.header_deadline is not None:
            self.header_deadline.cancel()
            self.header_deadline = None

    def _headers_too_slow(self) -> None:
        self.header_deadline = None
        if not self.transport.is_closing():
            self.transport.close()


class GuardedH11Protocol(HeaderDeadline, H11Protocol):
    """uvicorn's h11 protocol with the header deadline."""

    def data_received(self, data: bytes) -> None:
        if self.conn.their_state is h11.IDLE:
            self._arm_header_deadline()  # the first bytes of the next request on a kept-alive connection
        super().data_received(data)
        if self.conn.their_state is not h11.IDLE:
            self._disarm_header_deadline()


def headers_too_large_response(limit: int) -> bytes:
    """A complete ``431`` response that closes the connection (JSON ``detail``, as the app's errors)."""
    body = json.dumps({"detail": f"request headers larger than {limit} bytes"}).encode()
    return (b"HTTP/1.1 431 Request Header Fields Too Large\r\ncontent-type: application/json\r\n"
            b"content-length: %d\r\nconnection: close\r\n%s\r\n%s"
            % (len(body), b"".join(b"%s: %s\r\n" % header for header in SECURITY_HEADERS), body))


class GuardedHttpToolsProtocol(HeaderDeadline, HttpToolsProtocol):
    """uvicorn's httptools protocol with the header deadline and a bound on the bytes of incomplete
    headers: the bytes received while a request's headers are incomplete are counted, and over
    ``max_header_bytes`` the connection gets 431 and is closed (httptools would buffer them all)."""

    def __init__(self, config, *args, **kwargs):
        super().__init__(config, *args, **kwargs)
        self.awaiting_headers, self.header_bytes, self.requests_ended, self.refused = True, 0, 0, False

    def data_received(self, data: bytes) -> None:
        if self.refused:
            return
        ended = self.requests_ended
        if self.awaiting_headers:
            self._arm_header_deadline()
        super().data_received(data)
        if not self.awaiting_headers:
            self._disarm_header_deadline()
        elif self.requests_ended == ended:  # still the same request's headers (a next one's: not counted)
            self.header_bytes += len(data)
            if self.header_bytes > self.max_header_bytes:
                self._refuse_headers()

    def on_headers_complete(self) -> None:
        self.awaiting_headers = False
        self._disarm_header_deadline()
        super().on_headers_complete()

    def on_message_complete(self) -> None:
        self.awaiting_headers, self.header_bytes = True, 0
        self.requests_ended += 1
        super().on_message_complete()

    def _refuse_headers(self) -> None:
        self.refused = True
        self._disarm_header_deadline()
        if not self.transport.is_closing():
            self.transport.write(headers_too_large_response(self.max_header_bytes))
            self.transport.close()


PROTOCOLS = {"httptools": GuardedHttpToolsProtocol, "h11": GuardedH11Protocol}
