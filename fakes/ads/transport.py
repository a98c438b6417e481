"""TCP transport of the fake ADS target: accepts clients, cuts AMS/TCP frames, sends answers.

Touches TCP sockets only (binds 127.0.0.1 by default). Each client gets one ``Connection`` with
two threads: a reader that feeds the byte stream through ``StreamDeframer``, hands each complete
AMS packet (header and data, as bytes) to the frame handler and sends its answer itself, and a
writer that drains a bounded send queue of notification frames. The two take turns on the socket
(one lock around ``sendall``); ``Connection.send`` only appends to the queue, and a client whose
queue overflows (it reads too slowly) is disconnected and counted, so the PLC clock that
produces notifications never waits for a client. Readers run at the PLC clock's fallback
priority (``clock.raise_nice``): one that the OS preempts while holding the interpreter lock
would hold up the PLC's next cycle.

Careless and hostile clients (``TransportLimits``): a frame must be complete within
``frame_deadline_s`` of its first byte (a client dribbling a frame is closed); unfinished frames
of all clients together may buffer ``max_buffered_bytes`` (the client that would exceed it is
closed); at ``max_connections`` a new client closes the longest-idle one (no complete frame for
``idle_after_s``, or none yet) so that it always gets in, and is refused only when every
connection is busy.

Native front end (``fakes.ads.native``, when the server has one): each connection also gets a
native ``link`` on its socket. Between frames the reader hands the socket to ``link.pump``,
which answers the reads it can serve from the snapshot without the interpreter lock and
returns the bytes from the first frame it cannot, which go through the deframer as above (and
a frame left unfinished is waited for here, with its deadline). Every send then goes through
the link's send lock.
"""

from __future__ import annotations

import contextlib
import itertools
import select
import socket
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import structlog

from fakes.ads.codec import (
    DEFAULT_MAX_FRAME_BYTES,
    FrameError,
    StreamDeframer,
)
from fakes.ads.constants import AMS_TCP_CMD_AMS
from fakes.ads.native import Front, new_link
from fakes.ads.priority import NICE_STEPS, RequestBoost, raise_nice
from fakes.ads.routes import is_loopback

log = structlog.get_logger(__name__)

DEFAULT_QUEUE_BYTES = 8 * 1024 * 1024  # per client; a 1 kHz notification stream needs ~100 kB/s
MAX_CONNECTIONS = 128  # two threads each
RECV_CHUNK_BYTES = 256 * 1024


@dataclass(frozen=True)
class TransportLimits:
    max_connections: int = MAX_CONNECTIONS
    frame_deadline_s: float = 5.0  # from a frame's first byte to its last
    max_buffered_bytes: int = 32 * 1024 * 1024  # unfinished input of all clients together
    idle_after_s: float = 2.0  # no complete frame for this long: may make room for a new client


class _InputBudget:
    """Bytes of unfinished frames buffered by all connections, against one cap."""

    def __init__(self, cap: int) -> None:
        self.cap = cap
        self.total = 0
        self._lock = threading.Lock()

    def change(self, delta: int) -> bool:
        """Apply ``delta``; False (and nothing applied) when a growth would exceed the cap."""
        with self._lock:
            if delta > 0 and self.total + delta > self.cap:
                return False
            self.total += delta
            return True


# The body of one AMS/TCP frame (AMS header + data) -> the answer frame, if any; raises
# ``FrameError`` for a packet that cannot be trusted (the connection is then closed).
FrameHandler = Callable[["Connection", bytes], bytes | None]
CloseHandler = Callable[["Connection"], None]


@dataclass
class TransportStats:
    accepted: int = 0
    closed: int = 0
    dropped_slow: int = 0  # clients disconnected because their send queue overflowed
    dropped_malformed: int = 0  # clients disconnected because their byte stream was unparsable
    dropped_injected: int = 0  # clients disconnected by fault injection
    refused_full: int = 0  # connections closed at accept: the maximum were open, none idle
    evicted_idle: int = 0  # idle connections closed to make room for a new client
    dropped_deadline: int = 0  # clients whose frame did not complete within the deadline
    dropped_buffer: int = 0  # clients whose unfinished input would exceed the buffer cap


class Connection:
    """One TCP client. ``send`` never blocks; ``close`` is idempotent and thread-safe."""

    _ids = itertools.count(1)

    def __init__(
        self,
        sock: socket.socket,
        peer: tuple[str, int],
        on_frame: FrameHandler,
        on_close: CloseHandler,
        stats: TransportStats,
        max_frame_bytes: int,
        queue_bytes: int,
        limits: TransportLimits | None = None,
        budget: _InputBudget | None = None,
        front: Front | None = None,
    ) -> None:
        self.id = next(self._ids)
        self.peer = peer
        self.peer_is_loopback = is_loopback(peer[0])
        self._limits = limits if limits is not None else TransportLimits()
        if budget is None:
            budget = _InputBudget(self._limits.max_buffered_bytes)
        self._budget = budget
        self._buffered = 0  # this connection's share of the budget
        self._last_frame_ns = time.monotonic_ns()  # accept time until the first frame
        self._frames = 0
        self._sock = sock
        # The native side of the socket: answers the reads it can, hands back the rest.
        self.link = None if front is None else new_link(front, sock.fileno(), max_frame_bytes)
        self._on_frame = on_frame
        self._on_close = on_close
        self._stats = stats
        self._deframer = StreamDeframer(max_frame_bytes)
        self._queue: deque[bytes] = deque()
        self._queued_bytes = 0
        self._queue_limit = queue_bytes
        self._cond = threading.Condition(threading.Lock())
        self._send_lock = threading.Lock()  # one sendall at a time: the reader's or the writer's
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

    @property
    def last_frame_ns(self) -> int:
        """When the last complete frame arrived (monotonic; accept time before the first)."""
        if self.link is None:
            return self._last_frame_ns
        return max(self._last_frame_ns, int(self.link.last_frame_ns))

    @property
    def frames_received(self) -> int:
        return self._frames + (0 if self.link is None else int(self.link.frames))

    def _sendall(self, data: bytes) -> None:
        if self.link is not None:
            self.link.sendall(data)  # under the link's send lock, without the interpreter
        else:
            with self._send_lock:
                self._sock.sendall(data)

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

    def answer(self, frame: bytes) -> bool:
        """Send an answer from the reader thread, directly (no hand-over to the writer thread);
        blocks only this client's reader when the client does not read its answers."""
        if self._closed:
            return False
        try:
            self._sendall(frame)
        except OSError:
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

    def idle_ns(self, now_ns: int) -> int:
        return now_ns - self.last_frame_ns

    def _wait_readable(self, frame_started_ns: int | None) -> bool:
        """Wait for input; False when an unfinished frame ran past its deadline."""
        if frame_started_ns is None:
            return True  # between frames a client may stay silent (it may be evicted)
        deadline_ns = frame_started_ns + int(self._limits.frame_deadline_s * 1e9)
        remaining_ms = max(0, (deadline_ns - time.monotonic_ns()) // 1_000_000)
        poller = select.poll()  # not select(): descriptors above 1023 are fine with poll
        poller.register(self._sock, select.POLLIN)
        return bool(poller.poll(remaining_ms))

    def _read_loop(self) -> None:
        # A reader that the OS preempts while it holds the interpreter lock keeps the PLC thread
        # (which waits for that lock) from its cycle: at the PLC's fallback priority it gets
        # back sooner on a busy machine, and it serves requests in Python boosted above every
        # client (``priority.RequestBoost``). It sleeps in recv (or the native pump) between them.
        raise_nice(NICE_STEPS)
        boost = RequestBoost()
        frame_started_ns: int | None = None
        budget, deframer, recv, link = self._budget, self._deframer, self._sock.recv, self.link
        try:
            while not self._closed:
                try:
                    if link is not None and frame_started_ns is None:
                        # Between frames the native side reads first (and drops the boost).
                        chunk = link.pump(boost.hand_over())
                    else:
                        boost.drop()
                        if frame_started_ns is not None and not self._wait_readable(
                            frame_started_ns
                        ):
                            self._stats.dropped_deadline += 1
                            log.info("ads client frame timed out", peer=self.peer, conn=self.id)
                            break
                        chunk = recv(RECV_CHUNK_BYTES)
                except (OSError, ValueError):  # ValueError: poll on a closed socket
                    break
                if not chunk:
                    break
                try:
                    frames = deframer.feed(chunk)
                except FrameError as exc:
                    self._stats.dropped_malformed += 1
                    log.info("ads client sent a malformed frame", peer=self.peer, error=str(exc))
                    break
                pending = deframer.pending_bytes
                if pending != self._buffered:  # (whole frames, the usual case, skip the lock)
                    if not budget.change(pending - self._buffered):
                        self._stats.dropped_buffer += 1
                        log.warning("ads input buffers full, disconnecting", peer=self.peer)
                        break
                    self._buffered = pending
                if frames:
                    self._last_frame_ns = now_ns = time.monotonic_ns()
                    self._frames += len(frames)
                    # A frame's clock starts with its first byte (a chunk may end inside one).
                    frame_started_ns = now_ns if pending else None
                    with boost:
                        served = self._dispatch(frames)
                    if not served:
                        return
                elif frame_started_ns is None:
                    frame_started_ns = time.monotonic_ns()
        finally:
            boost.drop()
            self._budget.change(-self._buffered)
            self._buffered = 0
            self.close()
            self._writer.join(2.0)
            if link is not None:
                link.detach()  # (a send by a writer still running fails rather than misdirects)
            with contextlib.suppress(OSError):
                self._sock.close()

    def _dispatch(self, frames: list[tuple[int, bytes]]) -> bool:
        """Hand complete frames to the frame handler; False when the connection ended."""
        for tcp_command, body in frames:
            if tcp_command != AMS_TCP_CMD_AMS:
                continue  # router commands (port connect/close) are not served here
            try:
                answer = self._on_frame(self, body)
            except FrameError as exc:
                self._stats.dropped_malformed += 1
                log.info("ads client sent a malformed frame", peer=self.peer, error=str(exc))
                return False
            if self._closed:
                return False
            if answer is not None and not self.answer(answer):
                return False
        return True

    def _write_loop(self) -> None:
        raise_nice(NICE_STEPS)  # (see _read_loop)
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
                self._sendall(batch)
            except OSError:
                self.close()
                return


class TcpServer:
    """Listens on host:port (port 0 picks a free port) and runs one ``Connection`` per client."""

    def __init__(
        self,
        host: str,
        port: int,
        on_frame: FrameHandler,
        on_close: CloseHandler,
        max_frame_bytes: int = DEFAULT_MAX_FRAME_BYTES,
        queue_bytes: int = DEFAULT_QUEUE_BYTES,
        limits: TransportLimits | None = None,
        front: Front | None = None,
    ) -> None:
        self.front = front
        self.limits = limits if limits is not None else TransportLimits()
        self._budget = _InputBudget(self.limits.max_buffered_bytes)
        self._host = host
        self._port = port
        self._on_frame = on_frame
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
        # accept blocks (no periodic wake-ups, which would take the interpreter lock from the PLC
        # thread); stop() wakes it by shutting the listener down.
        self._listener = listener
        self._thread = threading.Thread(target=self._accept_loop, name="ads-accept", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stopping.set()
        if self._listener is not None:
            with contextlib.suppress(OSError):
                self._listener.shutdown(socket.SHUT_RDWR)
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
        # It holds the interpreter lock while it sets up a connection: preempted then, it
        # would hold up the PLC thread as a reader would (see _read_loop).
        raise_nice(NICE_STEPS)
        while not self._stopping.is_set():
            try:
                sock, peer = self._listener.accept()
            except OSError:
                return
            if self._stopping.is_set():
                sock.close()
                return
            if len(self.connections()) >= self.limits.max_connections and not self._evict_idle():
                self.stats.refused_full += 1
                sock.close()
                continue
            sock.settimeout(None)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            conn = Connection(
                sock,
                (str(peer[0]), int(peer[1])),
                self._on_frame,
                self._closed,
                self.stats,
                self._max_frame_bytes,
                self._queue_bytes,
                self.limits,
                self._budget,
                self.front,
            )
            with self._lock:
                self._connections[conn.id] = conn
            self.stats.accepted += 1
            conn.start()

    @property
    def buffered_bytes(self) -> int:
        """Unfinished input buffered by all connections."""
        return self._budget.total

    def _evict_idle(self) -> bool:
        """Close the longest-idle connection to make room; False when every one is busy."""
        now_ns = time.monotonic_ns()
        idle_ns = int(self.limits.idle_after_s * 1e9)
        idle = [
            c for c in self.connections() if c.frames_received == 0 or c.idle_ns(now_ns) >= idle_ns
        ]
        if not idle:
            return False
        victim = min(idle, key=lambda c: c.last_frame_ns)
        self.stats.evicted_idle += 1
        log.info("ads connection evicted (idle)", peer=victim.peer, conn=victim.id)
        victim.close()
        return True

    def _closed(self, conn: Connection) -> None:
        with self._lock:
            self._connections.pop(conn.id, None)
        self._on_close(conn)
