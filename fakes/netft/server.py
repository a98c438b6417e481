"""A fake Net F/T on the network: RDT over UDP and ``/netftapi2.xml`` over HTTP, on loopback.

One thread owns the UDP socket: it applies requests and sends the box's datagrams at the RDT
rate (paced by the monotonic clock; a late thread catches up in a burst, as a busy host would
see). The stream goes to the address of the last start request, like the real box (one stream
owner). A second thread serves HTTP with the standard library's server.
"""

from __future__ import annotations

import contextlib
import select
import socket
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from types import TracebackType
from typing import Any

from fakes.netft.box import CMD_START_BUFFERED, CMD_START_REALTIME, NetFtBox

_STARTS = (CMD_START_REALTIME, CMD_START_BUFFERED)
_IDLE_POLL_S = 0.05  # select timeout while not streaming: how fast close() is noticed


class NetFtServer:
    """Serves ``box``; ``rdt_port``/``http_port`` 0 pick free ports (see ``rdt_address``)."""

    def __init__(
        self, box: NetFtBox, host: str = "127.0.0.1", rdt_port: int = 0, http_port: int = 0
    ) -> None:
        self.box = box
        self._udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._udp.bind((host, rdt_port))
        self._http = ThreadingHTTPServer((host, http_port), _handler_for(box))
        self._http.daemon_threads = True
        self._peer: tuple[str, int] | None = None
        self.datagrams_out = 0  # datagrams passed to sendto (on loopback: queued at the peer)
        self._closing = threading.Event()
        self._threads = [
            threading.Thread(target=self._serve_rdt, name="netft-rdt", daemon=True),
            threading.Thread(target=self._serve_http, name="netft-http", daemon=True),
        ]

    @property
    def rdt_address(self) -> tuple[str, int]:
        host, port = self._udp.getsockname()[:2]
        return str(host), int(port)

    @property
    def http_address(self) -> tuple[str, int]:
        host, port = self._http.server_address[:2]
        return str(host), int(port)

    def drained(self) -> bool:
        """The box has stopped streaming and every datagram it made has been sent."""
        return not self.box.stream.active and self.datagrams_out == self.box.stats.datagrams

    def start(self) -> NetFtServer:
        for t in self._threads:
            t.start()
        return self

    def close(self) -> None:
        self._closing.set()
        self._http.shutdown()
        for t in self._threads:
            t.join(timeout=5.0)
        self._http.server_close()
        self._udp.close()

    def __enter__(self) -> NetFtServer:
        return self.start()

    def __exit__(
        self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def _serve_http(self) -> None:
        self._http.serve_forever(poll_interval=_IDLE_POLL_S)

    # -- the RDT thread ------------------------------------------------------------------------
    def _serve_rdt(self) -> None:
        box, sock = self.box, self._udp
        started = 0.0
        datagrams_done = 0
        while not self._closing.is_set():
            streaming = box.stream.active
            period_s = box.records_per_datagram / box.rdt_rate_hz
            wait = _IDLE_POLL_S
            if streaming:
                due_at = started + datagrams_done * period_s
                wait = max(0.0, due_at - time.monotonic())
            readable, _, _ = select.select([sock], [], [], wait)
            if readable:
                data, addr = sock.recvfrom(2048)
                before = len(box.requests)
                box.handle_request(data)
                if len(box.requests) > before and box.requests[-1][0] in _STARTS:
                    self._peer = addr  # a start redirects the stream to its sender
                    started, datagrams_done = time.monotonic(), 0
                    self.datagrams_out = 0  # counts this stream, like the box's stats
                continue
            if not streaming or self._peer is None:
                continue
            # send every datagram that is due (a burst if this thread was late)
            now = time.monotonic()
            while box.stream.active and started + datagrams_done * period_s <= now:
                for out in box.next_datagrams():
                    with contextlib.suppress(OSError):  # the client went away: serve on
                        sock.sendto(out, self._peer)
                    self.datagrams_out += 1
                datagrams_done += 1


def _handler_for(box: NetFtBox) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            if self.path.split("?")[0] != "/netftapi2.xml":
                self.send_error(404, "the fake Net F/T serves /netftapi2.xml only")
                return
            body = box.netftapi2_xml().encode()
            self.send_response(200)
            self.send_header("Content-Type", "text/xml")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, format: str, *args: Any) -> None:
            pass  # quiet: a test or a bench run does not want access logs on stderr

    return Handler
