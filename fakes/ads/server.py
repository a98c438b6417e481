"""The fake ADS target: AMS routing over the TCP transport to the PLC and system ports.

Wire: AMS/TCP on the bound host:port (127.0.0.1 and an ephemeral port by default; another address
only with ``allow_remote``). A frame is served only when the route table allows its source NetId
and host (``fakes.ads.routes``: without routes, loopback clients only); otherwise its connection
is closed, as a TwinCAT router does. A request is answered only when it is addressed to this
target's AMS NetId (otherwise AMS error 0x7, "target machine not found") and to a port that
exists (otherwise 0x6): port 851 exists while the system service (port 10000) is in RUN. Ports
added ``loopback_only`` (the fault-injection control port) exist for loopback clients only.
Services run under ``lock``, the same re-entrant lock the clock holds while it executes a PLC
cycle, so ADS reads and writes happen between cycles and notifications are sampled at cycle
boundaries (``after_cycle``; their frames are sent after the lock is released).
Reads (command 2) and sum reads (0xF080) on port 851, what clients poll thousands of times a
second, are served straight from the frame's bytes: one unpack of the AMS header, the read
under the lock, one pack of the answer (``_on_frame``); every other packet is decoded into
records first.

Before each request the serving thread passes the PLC clock's ``gate`` (``fakes.ads.clock``):
while a PLC cycle is due it waits for it, so that the clock thread gets the interpreter lock.

Native front end (``fakes.ads.native``, where the extension is built): the transport's native
side answers reads by handle, reads of PLC memory and sum reads of PLC memory from a snapshot
of the ranges clients read, without the interpreter, under the same conditions as the fast
path below (the frame is for this NetId and port 851, from a source NetId the route check
passed for this connection since the route table last changed, the system in RUN, no answer
delay), and hands everything else to ``_on_frame``. ``publish`` refreshes that snapshot (and
those conditions) under the runtime lock: the cycle hook calls it after every cycle, and
``_on_packet`` after every request that is not a plain read, before its answer.

Fault hooks: ``drop_connections()`` closes every client socket; ``answer_delay_s`` delays every
answer (on the client's own reader thread, never on the clock).

Client side, checked with pyads 3.6 on Linux: ``pyads.Connection(net_id, 851, "127.0.0.1:PORT")``
then ``open()`` is all it takes (AdsLib adds the route itself; its own NetId defaults to the local
IP + ".1.1", and a target NetId equal to it works too). AdsLib maps one NetId to one host:port per
process, so every server in one test process needs its own NetId. After a dropped connection
AdsLib fails the next request only when it times out (``set_timeout``), then ``close()``/``open()``
reconnects; handles and notifications must be created again.
"""

from __future__ import annotations

import struct
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Protocol

import structlog

from fakes.ads.clock import CycleGate
from fakes.ads.codec import (
    DEFAULT_MAX_FRAME_BYTES,
    AmsHeader,
    AmsPacket,
    PayloadError,
    ReadWriteRequest,
    Request,
    decode_packet,
    decode_request,
    encode_error,
    encode_packet,
    format_net_id,
    parse_net_id,
)
from fakes.ads.constants import (
    ADSERR_DEVICE_ERROR,
    ADSERR_DEVICE_INVALIDDATA,
    ADSERR_DEVICE_SRVNOTSUPP,
    ADSIGRP_SUMUP_READ,
    AMS_HEADER_SIZE,
    ERR_TARGET_MACHINE_NOT_FOUND,
    ERR_TARGET_PORT_NOT_FOUND,
    PORT_PLC,
    PORT_SYSTEM,
    STATE_FLAG_RESPONSE,
    STATE_FLAGS_RESPONSE,
    AdsState,
    Command,
    filetime_from_unix_ns,
)
from fakes.ads.files import FileService
from fakes.ads.native import HotRanges, front_end
from fakes.ads.notifications import Deferred
from fakes.ads.plc_port import PlcPort
from fakes.ads.plc_sums import Refused
from fakes.ads.routes import RouteTable, is_loopback
from fakes.ads.system_port import SystemPort
from fakes.ads.transport import (
    DEFAULT_QUEUE_BYTES,
    Connection,
    TcpServer,
    TransportLimits,
    TransportStats,
)
from fakes.softplc.tables import PlcImage

log = structlog.get_logger(__name__)

DEFAULT_NET_ID = "5.64.201.1.1.1"
_AMS_HEADER = struct.Struct("<6sH6sHHHIII")
_IG_IO_LEN = struct.Struct("<III")
_IG_IO_LEN_LEN = struct.Struct("<IIII")
# AMS/TCP header, AMS header, result and length of a read's answer: its data follows.
_DATA_ANSWER = struct.Struct("<HI6sH6sHHHIIIII")
_SUM_HEAD_BYTES = AMS_HEADER_SIZE + 16
_READ = int(Command.READ)
_FAST_COMMANDS = frozenset({_READ, int(Command.READ_WRITE)})
_FAST_MIN_BYTES = AMS_HEADER_SIZE + 12
_SERVED_COMMANDS = frozenset(
    c for c in Command if c not in (Command.INVALID, Command.DEVICE_NOTIFICATION)
)


class PortService(Protocol):
    def handle(self, conn: Connection, header: AmsHeader, request: Request) -> bytes: ...


@dataclass
class ServerStats:
    requests: int = 0
    refused_net_id: int = 0
    refused_port: int = 0
    refused_route: int = 0  # frames from a NetId or host without a route (connection closed)
    bad_payloads: int = 0
    internal_errors: int = 0  # handler exceptions (bugs), answered with ADS 0x700


class AdsServer:
    """An AMS/ADS target serving one ``PlcImage`` on port 851 plus the system service."""

    def __init__(
        self,
        image: PlcImage,
        net_id: str = DEFAULT_NET_ID,
        host: str = "127.0.0.1",
        port: int = 0,
        lock: threading.RLock | None = None,
        max_frame_bytes: int = DEFAULT_MAX_FRAME_BYTES,
        queue_bytes: int = DEFAULT_QUEUE_BYTES,
        files_root: Path | None = None,
        limits: TransportLimits | None = None,
        routes: RouteTable | None = None,
        allow_remote: bool = False,
    ) -> None:
        if not allow_remote and not is_loopback(host):
            raise ValueError(
                f"{host} is not a loopback address: serving other machines needs allow_remote"
            )
        self.net_id = parse_net_id(net_id)
        self.routes = routes if routes is not None else RouteTable()
        self.lock = lock if lock is not None else threading.RLock()
        self.plc = PlcPort(image, self.net_id, PORT_PLC)
        self.files = FileService(files_root) if files_root is not None else None
        self.system = SystemPort(PORT_SYSTEM, self.files)
        self.system.on_transition(self._system_changed)
        self._answer_delay_s = 0.0
        self.stats = ServerStats()
        self.gate = CycleGate()  # a paced PLC clock publishes its cycles here (fakes.serve)
        self._extra: dict[int, tuple[PortService, bool]] = {}
        self._loopback_only: set[int] = set()
        self.front = front_end(self.net_id)
        self._hot: HotRanges | None = None
        if self.front is not None:
            self._hot = self.plc.hot = HotRanges(self.front, self.plc)
            self.routes.on_change(self.front.bump_routes)
        self._tcp = TcpServer(
            host, port, self._on_frame, self._on_close, max_frame_bytes, queue_bytes, limits,
            self.front,
        )  # fmt: skip
        self._filetime_base_ns: int | None = None

    # --- lifecycle ------------------------------------------------------------------------

    def start(self) -> AdsServer:
        self._tcp.start()
        return self

    def stop(self) -> None:
        self._tcp.stop()
        if self.files is not None:
            self.files.close_all()

    def __enter__(self) -> AdsServer:
        return self.start()

    def __exit__(
        self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()

    @property
    def address(self) -> tuple[str, int]:
        return self._tcp.address

    @property
    def net_id_text(self) -> str:
        return format_net_id(self.net_id)

    @property
    def transport_stats(self) -> TransportStats:
        return self._tcp.stats

    @property
    def buffered_input_bytes(self) -> int:
        return self._tcp.buffered_bytes

    def connection_count(self) -> int:
        return len(self._tcp.connections())

    def add_port(
        self, port: int, service: PortService, locked: bool = True, loopback_only: bool = False
    ) -> None:
        """Serve another AMS port (e.g. the fake-only control port); ``locked`` runs it under
        the runtime lock; a ``loopback_only`` port does not exist for other hosts, and its
        loopback clients need no route."""
        self._extra[port] = (service, locked)
        if loopback_only:
            self._loopback_only.add(port)

    # --- cycle hook and faults ------------------------------------------------------------

    @property
    def plc_running(self) -> bool:
        """True while the PLC task should execute (system in RUN and PLC application in RUN)."""
        return self.system.state == AdsState.RUN and self.plc.running

    @property
    def answer_delay_s(self) -> float:
        """Fault injection: every answer waits this long (the native front end then pauses)."""
        return self._answer_delay_s

    @answer_delay_s.setter
    def answer_delay_s(self, delay_s: float) -> None:
        self._answer_delay_s = delay_s
        if self.front is not None and delay_s > 0:
            self.front.set_enabled(False)  # at once; a publish turns it on again

    @property
    def native_requests(self) -> int:
        """Requests the native front end answered (0 without one)."""
        return 0 if self.front is None else int(self.front.served)

    @property
    def native_polls(self) -> tuple[int, int]:
        """(times a link polled for its client's next request, requests that came meanwhile)."""
        return (0, 0) if self.front is None else (int(self.front.polls), int(self.front.poll_hits))

    def publish(self) -> None:
        """Refresh the native front end's snapshot and conditions; the caller holds ``lock``."""
        if self._hot is None or self.front is None:
            return
        self.front.set_enabled(
            self.system.state == AdsState.RUN
            and self.answer_delay_s <= 0
            and PORT_PLC not in self._loopback_only
        )
        try:
            self._hot.publish()
        except Exception:
            # A bug must not stop the PLC task (this runs in its cycle): Python serves on.
            self.front.set_enabled(False)
            self._hot = self.plc.hot = None
            self.stats.internal_errors += 1
            log.exception("ads native snapshot failed; every request is served in Python")

    def after_cycle(self, plc_time_ns: int) -> Deferred | None:
        """Sample notifications at a cycle boundary; the caller holds ``lock``.

        Returns the sending of the frames, for the caller to run once it released the lock.
        """
        self.publish()
        if self._filetime_base_ns is None:
            self._filetime_base_ns = time.time_ns() - plc_time_ns
        if self.system.state != AdsState.RUN:
            return None
        filetime = filetime_from_unix_ns(self._filetime_base_ns + plc_time_ns)
        return self.plc.notifications.collect(plc_time_ns, filetime)

    def load(self, image: PlcImage) -> None:
        with self.lock:
            self.plc.load(image)
            self.publish()

    def drop_connections(self) -> int:
        return self._tcp.drop_all()

    # --- routing --------------------------------------------------------------------------

    def _service(self, port: int) -> tuple[PortService, bool] | None:
        if port == PORT_SYSTEM:
            return self.system, True
        if port == PORT_PLC:
            return (self.plc, True) if self.system.state == AdsState.RUN else None
        return self._extra.get(port)

    def _on_frame(self, conn: Connection, body: bytes) -> bytes | None:
        """One AMS packet from ``conn``: reads and sum reads on the PLC port straight from the
        bytes (what clients poll thousands of times a second), anything else decoded."""
        self.gate.wait()
        if len(body) >= _FAST_MIN_BYTES:
            target, target_port, source, source_port, command, flags, length, _, invoke = (
                _AMS_HEADER.unpack_from(body)
            )
            if (
                target_port == PORT_PLC
                and command in _FAST_COMMANDS
                and not flags & STATE_FLAG_RESPONSE
                and length == len(body) - AMS_HEADER_SIZE
                and target == self.net_id
                and self.answer_delay_s <= 0
                and self.system.state == AdsState.RUN
                and PORT_PLC not in self._loopback_only
                and self._routed(conn, source)
            ):
                code, data = self._fast_read(conn, command, body)
                if data is not None:
                    self.stats.requests += 1
                    return _DATA_ANSWER.pack(
                        0, AMS_HEADER_SIZE + 8 + len(data), source, source_port, target,
                        PORT_PLC, command, STATE_FLAGS_RESPONSE, 8 + len(data), 0, invoke,
                        code, len(data),
                    ) + data  # fmt: skip
        return self._on_packet(conn, decode_packet(body))

    def _fast_read(self, conn: Connection, command: int, body: bytes) -> tuple[int, bytes | None]:
        """(ADS result, data) of a read or sum read; data None for any other request."""
        try:
            if command == _READ:
                if len(body) != AMS_HEADER_SIZE + 12:
                    return 0, None
                ig, io, read_length = _IG_IO_LEN.unpack_from(body, AMS_HEADER_SIZE)
                with self.lock:
                    data = self.plc.read_range(conn, ig, io, read_length)
                    if self._hot is not None:
                        self._hot.publish_new()  # a read changes nothing but the ranges held
                    return 0, data
            if len(body) < _SUM_HEAD_BYTES:
                return 0, None
            ig, io, read_length, write_length = _IG_IO_LEN_LEN.unpack_from(body, AMS_HEADER_SIZE)
            if ig != ADSIGRP_SUMUP_READ or write_length != len(body) - _SUM_HEAD_BYTES:
                return 0, None
            data = body[_SUM_HEAD_BYTES:]
            with self.lock:
                answer = self.plc.sum_read(conn, io, data, read_length)
                if self._hot is not None:
                    self._hot.publish_new()
                return 0, answer
        except Refused as exc:
            return exc.code, b""
        except Exception:
            # A bug must not take the client's connection (or the server) down with it.
            self.stats.internal_errors += 1
            log.exception("ads request failed", command=command, port=PORT_PLC)
            return ADSERR_DEVICE_ERROR, b""

    def _on_packet(self, conn: Connection, packet: AmsPacket) -> bytes | None:
        header = packet.header
        if header.state_flags & STATE_FLAG_RESPONSE:
            return None  # answers from clients (none are expected) are not requests
        self.stats.requests += 1
        if header.target_port in self._loopback_only:
            if not conn.peer_is_loopback:
                self.stats.refused_port += 1
                return encode_packet(header.response(0, ERR_TARGET_PORT_NOT_FOUND), b"")
        elif not self._routed(conn, header.source_net_id):
            self.stats.refused_route += 1
            log.info(
                "ads frame without a route, closing",
                peer=conn.peer,
                source_net_id=format_net_id(header.source_net_id),
            )
            conn.close()
            return None
        if self.answer_delay_s > 0:
            time.sleep(self.answer_delay_s)
        if header.target_net_id != self.net_id:
            self.stats.refused_net_id += 1
            return encode_packet(header.response(0, ERR_TARGET_MACHINE_NOT_FOUND), b"")
        if header.command == Command.DEVICE_NOTIFICATION:
            return None
        found = self._service(header.target_port)
        if found is None:
            self.stats.refused_port += 1
            return encode_packet(header.response(0, ERR_TARGET_PORT_NOT_FOUND), b"")
        if header.command not in _SERVED_COMMANDS:
            return encode_packet(header.response(0, ADSERR_DEVICE_SRVNOTSUPP), b"")
        service, locked = found
        try:
            request = decode_request(header.command, packet.data)
        except PayloadError:
            self.stats.bad_payloads += 1
            payload = encode_error(header.command, ADSERR_DEVICE_INVALIDDATA)
        else:
            try:
                if locked:
                    with self.lock:
                        payload = service.handle(conn, header, request)
                        if self._hot is None:
                            pass
                        elif _is_plain_read(header, request):
                            self._hot.publish_new()
                        else:
                            self.publish()  # what the client is told next is in the snapshot
                else:
                    payload = service.handle(conn, header, request)
                    if self._hot is not None:
                        with self.lock:
                            self.publish()
            except Exception:
                # A bug must not take the client's connection (or the server) down with it.
                self.stats.internal_errors += 1
                log.exception("ads request failed", command=header.command, port=header.target_port)
                payload = encode_error(header.command, ADSERR_DEVICE_ERROR)
        return encode_packet(header.response(len(payload)), payload)

    def _routed(self, conn: Connection, source: bytes) -> bool:
        """The route check; a pass lets the connection's native side serve ``source`` too,
        until the route table changes (its version is read before the check)."""
        front = self.front
        version = 0 if front is None else front.routes_version
        if not self.routes.allows(source, conn.peer[0], conn.peer_is_loopback):
            return False
        link = getattr(conn, "link", None)
        if link is not None:
            link.allow_source(source, version)
        return True

    def _on_close(self, conn: Connection) -> None:
        with self.lock:
            self.plc.drop_connection(conn)
            if self.files is not None:
                self.files.drop_connection(conn)

    def _system_changed(self, old: AdsState, new: AdsState) -> None:
        # Leaving RUN unloads the PLC port: TwinCAT invalidates handles and notifications, and a
        # restart (RESET) starts the PLC application again.
        if old == AdsState.RUN and new != AdsState.RUN:
            self.plc.reset_clients()
        if new == AdsState.RUN and old != AdsState.RUN:
            self.plc.state = AdsState.RUN
        log.info("twincat state", old=old.name, new=new.name)


def _is_plain_read(header: AmsHeader, request: Request) -> bool:
    """A request that changes nothing (a read, or a sum read): no publish needed after it."""
    if header.command == Command.READ:
        return True
    return isinstance(request, ReadWriteRequest) and request.index_group == ADSIGRP_SUMUP_READ
