"""TCP transport of the fake ADS target: accepts clients, cuts AMS/TCP frames, sends answers.

Touches TCP sockets only (binds 127.0.0.1 by default). Each client gets one ``Connection`` with
two threads: a reader that feeds the byte stream through ``StreamDeframer`` and hands complete AMS
packets to the packet handler, and a writer that drains a bounded send queue. Nothing that
produces frames ever blocks on a socket: ``Connection.send`` only appends to the queue, and a
client whose queue overflows (it reads too slowly) is disconnected and counted, so the PLC clock
that produces notifications never waits for a client.
"""

from __future__ import annotations

import contextlib
import itertools
import socket
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import structlog

from fakes.ads.codec import (
    DEFAULT_MAX_FRAME_BYTES,
    AmsPacket,
    FrameError,
    StreamDeframer,
    decode_packet,
)
from fakes.ads.constants import AMS_TCP_CMD_AMS

log = structlog.get_logger(__name__)

DEFAULT_QUEUE_BYTES = 8 * 1024 * 1024  # per client; a 1 kHz notification stream needs ~100 kB/s
MAX_CONNECTIONS = 128  # two threads each; further clients are closed at once (and counted)
RECV_CHUNK_BYTES = 256 * 1024

PacketHandler = Callable[["Connection", AmsPacket], bytes | None]
CloseHandler = Callable[["Connection"], None]


@dataclass
class TransportStats:
    accepted: int = 0
    closed: int = 0
    dropped_slow: int = 0  # clients disconnected because their send queue overflowed
    dropped_malformed: int = 0  # clients disconnected because their byte stream was unparsable
    dropped_injected: int = 0  # clients disconnected by fault injection
    refused_full: int = 0  # connections closed at accept because MAX_CONNECTIONS were open


class Connection:
    """One TCP client. ``send`` never blocks; ``close`` is idempotent and thread-safe."""

    _ids = itertools.count(1)

    def __init__(
        self,
        sock: socket.socket,
        peer: tuple[str, int],
        on_packet: PacketHandler,
        on_close: CloseHandler,
        stats: TransportStats,
        max_frame_bytes: int,
        queue_bytes: int,
    ) -> None:
        self.id = next(self._ids)
        self.peer = peer
        self._sock = sock
        self._on_packet = on_packet
        self._on_close = on_close
        self._stats = stats
        self._deframer = StreamDeframer(max_frame_bytes)
        self._queue: deque[bytes] = deque()
        self._queued_bytes = 0
        self._queue_limit = queue_bytes
        self._cond = threading.Condition()
        self._closed = False
        self._reader = threading.Thread(target=self._read_loop, name=f"ads-rx-{self.id}")
        self._writer = threading.Thread(target=self._write_loop, name=f"ads-tx-{self.id}")
        self._reader.daemon = self._writer.daemon = True

    def start(self) -> None:
        self._writer.start()
        self._reader.start()

    @property
    def closed(self) -> bool:
        return self._closed

    def send(self, frame: bytes) -> bool:
        """Queue a frame; returns False (and disconnects the client) when its queue is full."""
        with self._cond:
            if self._closed:
                return False
            # One frame larger than the bound (a big upload) still goes out on an idle link.
            if self._queue and self._queued_bytes + len(frame) > self._queue_limit:
                overflow = True
            else:
                overflow = False
                self._queue.append(frame)
                self._queued_bytes += len(frame)
                self._cond.notify()
        if overflow:
            self._stats.dropped_slow += 1
            log.warning("ads client too slow, disconnecting", peer=self.peer, conn=self.id)
            self.close()
            return False
        return True

    def close(self) -> None:
        with self._cond:
            if self._closed:
                return
            self._closed = True
            self._queue.clear()
            self._queued_bytes = 0
            self._cond.notify_all()
        # shutdown wakes the reader's recv; the fd itself is closed once both threads are done.
        with contextlib.suppress(OSError):
            self._sock.shutdown(socket.SHUT_RDWR)
        self._stats.closed += 1
        self._on_close(self)

    def join(self, timeout_s: float = 2.0) -> None:
        for thread in (self._reader, self._writer):
            if thread.is_alive() and thread is not threading.current_thread():
                thread.join(timeout_s)

    def _read_loop(self) -> None:
        try:
            while not self._closed:
                try:
                    chunk = self._sock.recv(RECV_CHUNK_BYTES)
                except OSError:
                    break
                if not chunk:
                    break
                try:
                    frames = self._deframer.feed(chunk)
                    for tcp_command, body in frames:
                        if tcp_command != AMS_TCP_CMD_AMS:
                            continue  # router commands (port connect/close) are not served here
                        packet = decode_packet(body)
                        answer = self._on_packet(self, packet)
                        if answer is not None and not self.send(answer):
                            return
                except FrameError as exc:
                    self._stats.dropped_malformed += 1
                    log.info("ads client sent a malformed frame", peer=self.peer, error=str(exc))
                    break
        finally:
            self.close()
            self._writer.join(2.0)
            with contextlib.suppress(OSError):
                self._sock.close()

    def _write_loop(self) -> None:
        while True:
            with self._cond:
                while not self._queue and not self._closed:
                    self._cond.wait()
                if self._closed:
                    return
                batch = b"".join(self._queue)
                self._queue.clear()
                self._queued_bytes = 0
            try:
                self._sock.sendall(batch)
            except OSError:
                self.close()
                return


class TcpServer:
    """Listens on host:port (port 0 picks a free port) and runs one ``Connection`` per client."""

    def __init__(
        self,
        host: str,
        port: int,
        on_packet: PacketHandler,
        on_close: CloseHandler,
        max_frame_bytes: int = DEFAULT_MAX_FRAME_BYTES,
        queue_bytes: int = DEFAULT_QUEUE_BYTES,
    ) -> None:
        self._host = host
        self._port = port
        self._on_packet = on_packet
        self._on_close = on_close
        self._max_frame_bytes = max_frame_bytes
        self._queue_bytes = queue_bytes
        self.stats = TransportStats()
        self._connections: dict[int, Connection] = {}
        self._lock = threading.Lock()
        self._listener: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()

    @property
    def address(self) -> tuple[str, int]:
        if self._listener is None:
            raise RuntimeError("server not started")
        host, port = self._listener.getsockname()[:2]
        return str(host), int(port)

    def connections(self) -> list[Connection]:
        with self._lock:
            return list(self._connections.values())

    def start(self) -> None:
        listener = socket.create_server((self._host, self._port), backlog=64, reuse_port=False)
        listener.settimeout(0.1)  # lets the accept loop notice stop() without a wake-up socket
        self._listener = listener
        self._thread = threading.Thread(target=self._accept_loop, name="ads-accept", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stopping.set()
        if self._thread is not None:
            self._thread.join(2.0)
        if self._listener is not None:
            self._listener.close()
        for conn in self.connections():
            conn.close()
            conn.join()

    def drop_all(self) -> int:
        """Disconnect every client (fault injection); returns how many were dropped."""
        conns = self.connections()
        for conn in conns:
            self.stats.dropped_injected += 1
            conn.close()
        return len(conns)

    def _accept_loop(self) -> None:
        assert self._listener is not None
        while not self._stopping.is_set():
            try:
                sock, peer = self._listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            if len(self.connections()) >= MAX_CONNECTIONS:
                self.stats.refused_full += 1
                sock.close()
                continue
            sock.settimeout(None)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            conn = Connection(
                sock,
                (str(peer[0]), int(peer[1])),
                self._on_packet,
                self._closed,
                self.stats,
                self._max_frame_bytes,
                self._queue_bytes,
            )
            with self._lock:
                self._connections[conn.id] = conn
            self.stats.accepted += 1
            conn.start()

    def _closed(self, conn: Connection) -> None:
        with self._lock:
            self._connections.pop(conn.id, None)
        self._on_close(conn)
