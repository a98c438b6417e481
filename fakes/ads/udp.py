"""The fake target's UDP service (TwinCAT port 48899): discovery and add-route.

Touches one UDP socket, bound like the ADS server (loopback unless remote serving is allowed).
The format is TwinCAT's, as pyads (``add_route_to_plc``) and other public clients speak it; all
integers little endian::

    magic u32 0x71146603 | invoke id u32 | service u32 | AMS NetId [6] | AMS port u16 |
    tag count u32 | tags: (tag u16, length u16, data[length])...

Services: 1 identify (discovery), 6 add route; a reply has the service with bit 31 set and the
target's NetId and port 10000. Tags: 1 status (u32), 2 password, 3 TwinCAT version (u8 major,
u8 minor, u16 build), 5 computer name, 7 NetId, 9 options, 12 route name, 13 user name;
strings carry their NUL.

- identify -> computer name, TwinCAT version;
- add route (tags 7 NetId, 5 host, 12 route name, 13 user, 2 password) -> status 0 and the
  route is added to the table (in memory); status 0x704 (invalid access) when the user or
  password differ from the environment variables ``CELLCTL_SIM_ROUTE_USER`` and
  ``CELLCTL_SIM_ROUTE_PASSWORD`` (when they are not set, every add-route is refused: the
  credentials are never stored in a config file); 0x706 (invalid data) for a malformed route
  or an unresolvable host; 0x70A (no memory) when the table is full.

Anything else (wrong magic, truncated packet, unknown service) gets no answer, as from TwinCAT.
"""

from __future__ import annotations

import contextlib
import hmac
import os
import select
import socket
import struct
import threading
from dataclasses import dataclass

import structlog

from fakes.ads.codec import format_net_id
from fakes.ads.constants import (
    ADSERR_DEVICE_INVALIDACCESS,
    ADSERR_DEVICE_INVALIDDATA,
    ADSERR_DEVICE_NOMEMORY,
    PORT_SYSTEM,
)
from fakes.ads.priority import NICE_STEPS, raise_nice
from fakes.ads.routes import MAX_ROUTES, Route, RouteError, RouteTable

log = structlog.get_logger(__name__)

UDP_PORT = 48899
MAGIC = 0x71146603
SERVICE_IDENTIFY = 1
SERVICE_ADD_ROUTE = 6
SERVICE_REPLY = 0x8000_0000
TAG_STATUS = 1
TAG_PASSWORD = 2
TAG_TC_VERSION = 3
TAG_COMPUTER_NAME = 5
TAG_NET_ID = 7
TAG_ROUTE_NAME = 12
TAG_USER_NAME = 13
ENV_USER = "CELLCTL_SIM_ROUTE_USER"
ENV_PASSWORD = "CELLCTL_SIM_ROUTE_PASSWORD"
MAX_PACKET_BYTES = 2048
COMPUTER_NAME = "cellctl-sim"
TWINCAT_VERSION = (3, 1, 4024)

_HEAD = struct.Struct("<III6sHI")
_TAG = struct.Struct("<HH")


@dataclass(frozen=True)
class UdpMessage:
    invoke_id: int
    service: int
    net_id: bytes
    port: int
    tags: dict[int, bytes]

    def text(self, tag: int) -> str:
        return self.tags.get(tag, b"").split(b"\0", 1)[0].decode("utf-8", errors="replace")


def decode_message(data: bytes) -> UdpMessage | None:
    """A request or reply, or None when ``data`` is not one (no answer is due then)."""
    if len(data) < _HEAD.size:
        return None
    magic, invoke_id, service, net_id, port, count = _HEAD.unpack_from(data)
    if magic != MAGIC:
        return None
    tags: dict[int, bytes] = {}
    pos = _HEAD.size
    for _ in range(min(count, 64)):
        if pos + _TAG.size > len(data):
            return None
        tag, length = _TAG.unpack_from(data, pos)
        pos += _TAG.size
        if pos + length > len(data):
            return None
        tags[tag] = bytes(data[pos : pos + length])
        pos += length
    return UdpMessage(invoke_id, service, net_id, port, tags)


def encode_message(
    invoke_id: int, service: int, net_id: bytes, port: int, tags: list[tuple[int, bytes]]
) -> bytes:
    head = _HEAD.pack(MAGIC, invoke_id, service, net_id, port, len(tags))
    return head + b"".join(_TAG.pack(tag, len(value)) + value for tag, value in tags)


def _credentials_match(user: str, password: str) -> bool:
    want_user, want_password = os.environ.get(ENV_USER), os.environ.get(ENV_PASSWORD)
    if not want_user or want_password is None:
        return False
    # Compare in constant time, both fields always, so a timing says nothing about either.
    ok_user = hmac.compare_digest(user.encode(), want_user.encode())
    ok_password = hmac.compare_digest(password.encode(), want_password.encode())
    return ok_user and ok_password


class RouteService:
    """Answers discovery and add-route on a UDP port for one fake target."""

    def __init__(self, host: str, port: int, net_id: bytes, routes: RouteTable) -> None:
        self.net_id = net_id
        self.routes = routes
        self.answered = 0
        self.refused = 0
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((host, port))
        # The loop blocks in select on the socket and a wake-up pipe (no periodic wake-ups: each
        # would take the interpreter lock from the PLC thread of the same process).
        self._wake_r, self._wake_w = os.pipe()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="ads-udp", daemon=True)

    @property
    def address(self) -> tuple[str, int]:
        host, port = self._sock.getsockname()[:2]
        return str(host), int(port)

    def start(self) -> RouteService:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        with contextlib.suppress(OSError):
            os.write(self._wake_w, b"x")
        if self._thread.is_alive():
            self._thread.join(2.0)
        self._sock.close()
        for fd in (self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                os.close(fd)

    def answer(self, data: bytes) -> bytes | None:
        """The reply to one datagram (None: no reply)."""
        message = decode_message(data)
        if message is None:
            return None
        if message.service == SERVICE_IDENTIFY:
            major, minor, build = TWINCAT_VERSION
            tags = [
                (TAG_COMPUTER_NAME, COMPUTER_NAME.encode() + b"\0"),
                (TAG_TC_VERSION, struct.pack("<BBH", major, minor, build)),
            ]
        elif message.service == SERVICE_ADD_ROUTE:
            tags = [(TAG_STATUS, struct.pack("<I", self._add_route(message)))]
        else:
            return None
        self.answered += 1
        return encode_message(
            message.invoke_id, message.service | SERVICE_REPLY, self.net_id, PORT_SYSTEM, tags
        )

    def _add_route(self, message: UdpMessage) -> int:
        if not _credentials_match(message.text(TAG_USER_NAME), message.text(TAG_PASSWORD)):
            self.refused += 1
            log.warning("add-route refused: wrong credentials", route=message.text(TAG_ROUTE_NAME))
            return ADSERR_DEVICE_INVALIDACCESS
        raw_net_id = message.tags.get(TAG_NET_ID, b"")
        host = message.text(TAG_COMPUTER_NAME)
        name = message.text(TAG_ROUTE_NAME) or host
        if len(raw_net_id) != 6:
            self.refused += 1
            return ADSERR_DEVICE_INVALIDDATA
        try:
            route = Route.make(name, format_net_id(raw_net_id), host)
        except RouteError as exc:
            self.refused += 1
            log.warning("add-route refused", error=str(exc))
            return ADSERR_DEVICE_INVALIDDATA
        if len(self.routes) >= MAX_ROUTES and route.net_id not in {
            r.net_id for r in self.routes.routes()
        }:
            self.refused += 1
            return ADSERR_DEVICE_NOMEMORY
        self.routes.add(route)
        log.info("route added", **route.describe())
        return 0

    def _run(self) -> None:
        raise_nice(NICE_STEPS)  # (as the TCP transport's threads)
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._sock.fileno(), self._wake_r], [], [])
                if self._stop.is_set():
                    return
                if self._sock.fileno() not in ready:
                    continue
                data, peer = self._sock.recvfrom(MAX_PACKET_BYTES)
            except (OSError, ValueError):
                return
            reply = self.answer(data)
            if reply is not None:
                try:
                    self._sock.sendto(reply, peer)
                except OSError as exc:
                    log.info("udp reply failed", peer=peer, error=str(exc))
