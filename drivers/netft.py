"""ATI Net F/T client: RDT records over UDP (port 49152), calibration from ``netftapi2.xml`` (HTTP).

The transport around the pure codec of ``drivers.netft_codec`` (re-exported here, so callers
import one module): one connected UDP socket for the RDT requests and records, one HTTP GET for
the calibration. As a context manager the client always sends *stop* on exit, because a Net F/T
streams to its last requester until told not to.
"""

from __future__ import annotations

import contextlib
import socket
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from types import TracebackType

from drivers.netft_codec import (
    HTTP_PORT,
    RDT_HEADER,
    RDT_PORT,
    RECORD_SIZE,
    STATUS_ERROR,
    STATUS_LATCH_ONLY,
    STATUS_MONITOR_LATCH,
    STATUS_SATURATION,
    Calibration,
    Command,
    NetFtError,
    RdtRecord,
    Reading,
    SequenceTracker,
    Status,
    StatusKind,
    decode_records,
    decode_request,
    decode_status,
    encode_records,
    encode_request,
    parse_calibration,
    to_reading,
)

__all__ = [
    "HTTP_PORT",
    "RDT_HEADER",
    "RDT_PORT",
    "RECORD_SIZE",
    "STATUS_ERROR",
    "STATUS_LATCH_ONLY",
    "STATUS_MONITOR_LATCH",
    "STATUS_SATURATION",
    "Calibration",
    "Command",
    "NetFtClient",
    "NetFtError",
    "RdtRecord",
    "Reading",
    "SequenceTracker",
    "Status",
    "StatusKind",
    "decode_records",
    "decode_request",
    "decode_status",
    "encode_records",
    "encode_request",
    "parse_calibration",
    "to_reading",
]


class NetFtClient:
    """One Net F/T box: calibration over HTTP, the RDT stream over UDP.

    Use it as a context manager: leaving the block (normally or by an exception, Ctrl-C
    included) sends *stop*, so the box does not keep streaming to this address.
    """

    def __init__(
        self,
        host: str,
        rdt_port: int = RDT_PORT,
        http_port: int = HTTP_PORT,
        *,
        timeout_s: float = 1.0,
        receive_buffer_bytes: int = 4 << 20,
    ) -> None:
        self.host = host
        self.rdt_port = rdt_port
        self.http_port = http_port
        self.timeout_s = timeout_s
        self.tracker = SequenceTracker()
        self.calibration: Calibration | None = None
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            # a deep buffer: a busy host must not lose records the box did send
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer_bytes)
            # connected: the kernel delivers datagrams from the box's address only
            self._sock.connect((host, rdt_port))
        except OSError as exc:
            self._sock.close()
            raise NetFtError(f"cannot open UDP to {host}:{rdt_port}: {exc}") from exc

    # -- context -------------------------------------------------------------------------------
    def __enter__(self) -> NetFtClient:
        return self

    def __exit__(
        self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        """Send stop (best effort: the box may be gone) and close the socket."""
        if self._sock.fileno() < 0:
            return
        with contextlib.suppress(OSError):
            self._sock.send(encode_request(Command.STOP))
        self._sock.close()

    # -- calibration ---------------------------------------------------------------------------
    def read_calibration(self) -> Calibration:
        url = f"http://{self.host}:{self.http_port}/netftapi2.xml"
        try:
            with urllib.request.urlopen(url, timeout=self.timeout_s) as resp:
                body = resp.read()
        except (urllib.error.URLError, OSError) as exc:
            reason = getattr(exc, "reason", exc)
            raise NetFtError(f"cannot read {url}: {reason}") from exc
        self.calibration = parse_calibration(body)
        return self.calibration

    # -- commands ------------------------------------------------------------------------------
    def send(self, command: Command, sample_count: int = 0) -> None:
        try:
            self._sock.send(encode_request(command, sample_count))
        except OSError as exc:
            raise NetFtError(f"cannot send to {self.host}:{self.rdt_port}: {exc}") from exc

    def start(self, sample_count: int = 0, *, buffered: bool = False) -> None:
        """Start streaming (``sample_count`` records, 0 = until stop); resets the accounting."""
        self.tracker = SequenceTracker()
        self.send(Command.START_BUFFERED if buffered else Command.START_REALTIME, sample_count)

    def stop(self) -> None:
        self.send(Command.STOP)

    def bias(self) -> None:
        """Software bias: the box zeroes its readings at the current load (unacknowledged)."""
        self.send(Command.SET_BIAS)

    def reset_latch(self) -> None:
        self.send(Command.RESET_LATCH)

    # -- receiving -----------------------------------------------------------------------------
    def receive(self, timeout_s: float | None = None) -> list[Reading] | None:
        """The new records of the next datagram (duplicates dropped, so possibly none), or None
        when no datagram came within ``timeout_s`` (default: the client's timeout)."""
        cal = self.calibration or self.read_calibration()
        self._sock.settimeout(self.timeout_s if timeout_s is None else timeout_s)
        try:
            data = self._sock.recv(65536)
        except TimeoutError:
            return None
        except ConnectionRefusedError as exc:
            raise NetFtError(
                f"nothing listens on UDP {self.host}:{self.rdt_port} (check address and port)"
            ) from exc
        now = time.monotonic_ns()
        accept = self.tracker.accept
        return [to_reading(r, cal, now) for r in decode_records(data) if accept(r.rdt_sequence)]

    def readings(self, *, idle_timeout_s: float | None = None) -> Iterator[Reading]:
        """Readings as they arrive, until no datagram came for ``idle_timeout_s``."""
        while (batch := self.receive(idle_timeout_s)) is not None:
            yield from batch
