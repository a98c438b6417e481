"""TwinCAT's UDP service (port 48899): ask a target who it is, and add a route on it to us.

A pure codec plus one UDP exchange; no pyads (its ``add_route_to_plc`` only talks to port 48899
and cannot tell a refusal from a malformed answer). The format, all integers little endian::

    magic u32 0x71146603 | invoke id u32 | service u32 | AMS NetId [6] | AMS port u16 |
    tag count u32 | tags: (tag u16, length u16, data[length])...

Services: 1 identify, 6 add route; a reply has bit 31 of the service set. Tags: 1 status (u32,
0 = done), 2 password, 3 TwinCAT version (u8 major, u8 minor, u16 build), 5 computer name,
7 AMS NetId, 12 route name, 13 user name; strings carry their NUL. Credentials are sent, never
stored.
"""

from __future__ import annotations

import itertools
import socket
import struct
from dataclasses import dataclass

from drivers.errors import AdsError

UDP_PORT = 48899
MAGIC = 0x71146603
SERVICE_IDENTIFY = 1
SERVICE_ADD_ROUTE = 6
REPLY = 0x8000_0000
TAG_STATUS, TAG_PASSWORD, TAG_VERSION, TAG_COMPUTER = 1, 2, 3, 5
TAG_NET_ID, TAG_ROUTE_NAME, TAG_USER = 7, 12, 13
SYSTEM_PORT = 10000
_HEAD = struct.Struct("<III6sHI")
_TAG = struct.Struct("<HH")
_invoke_ids = itertools.count(1)
_REFUSALS = {
    0x704: "the user name or password was not accepted",
    0x706: "the target could not use this route (NetId or host name)",
    0x70A: "the target's route table is full",
}


@dataclass(frozen=True)
class Identity:
    """What a target says of itself."""

    net_id: str
    computer_name: str
    twincat_version: str


def _net_id_bytes(net_id: str) -> bytes:
    parts = [int(p) for p in net_id.split(".")]
    if len(parts) != 6 or not all(0 <= p <= 255 for p in parts):
        raise ValueError(f"{net_id!r} is not an AMS NetId (six numbers 0..255)")
    return bytes(parts)


def _text(value: str) -> bytes:
    return value.encode("utf-8") + b"\0"


def encode(invoke_id: int, service: int, net_id: str, tags: list[tuple[int, bytes]]) -> bytes:
    head = _HEAD.pack(MAGIC, invoke_id, service, _net_id_bytes(net_id), SYSTEM_PORT, len(tags))
    return head + b"".join(_TAG.pack(tag, len(data)) + data for tag, data in tags)


def decode(data: bytes) -> tuple[int, int, str, dict[int, bytes]]:
    """(invoke id, service, NetId, tags) of a message; ValueError when it is not one."""
    if len(data) < _HEAD.size:
        raise ValueError(f"a {len(data)}-byte datagram is no TwinCAT UDP message")
    magic, invoke_id, service, raw_net_id, _port, count = _HEAD.unpack_from(data)
    if magic != MAGIC:
        raise ValueError(f"wrong magic {magic:#x}")
    tags: dict[int, bytes] = {}
    pos = _HEAD.size
    for _ in range(count):
        if pos + _TAG.size > len(data):
            raise ValueError("truncated tag header")
        tag, length = _TAG.unpack_from(data, pos)
        pos += _TAG.size
        if pos + length > len(data):
            raise ValueError(f"tag {tag} runs past the datagram")
        tags[tag] = data[pos : pos + length]
        pos += length
    return invoke_id, service, ".".join(str(b) for b in raw_net_id), tags


def _string(tags: dict[int, bytes], tag: int) -> str:
    return tags.get(tag, b"").split(b"\0", 1)[0].decode("utf-8", errors="replace")


def exchange(
    host: str, port: int, request: bytes, invoke_id: int, *, timeout_s: float, tries: int = 3
) -> tuple[str, dict[int, bytes]]:
    """Send ``request`` and wait for its reply: (the target's NetId, the reply's tags). UDP may
    lose either datagram: the request is sent up to ``tries`` times."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_DGRAM) as sock:
        sock.settimeout(timeout_s)
        for _ in range(tries):
            sock.sendto(request, (host, port))
            try:
                while True:
                    data, _ = sock.recvfrom(4096)
                    try:
                        got_id, service, net_id, tags = decode(data)
                    except ValueError:
                        continue  # not an answer to anyone: keep listening
                    if got_id == invoke_id and service & REPLY:
                        return net_id, tags
            except TimeoutError:
                continue
            except OSError as exc:  # e.g. ICMP port unreachable
                raise AdsError(f"UDP {host}:{port}: {exc}", 0x745) from exc
    raise AdsError(
        f"no answer from {host}:{port} (UDP) after {tries} tries: is the host right, TwinCAT "
        "running, and UDP 48899 open in its firewall?",
        0x745,
    )


def identify(host: str, port: int = UDP_PORT, *, timeout_s: float = 1.0) -> Identity:
    """Ask the target at ``host`` for its AMS NetId, name and TwinCAT version."""
    invoke_id = next(_invoke_ids)
    request = encode(invoke_id, SERVICE_IDENTIFY, "0.0.0.0.0.0", [])
    net_id, tags = exchange(host, port, request, invoke_id, timeout_s=timeout_s)
    version = tags.get(TAG_VERSION, b"")
    text = ".".join(str(v) for v in struct.unpack("<BBH", version)) if len(version) == 4 else ""
    return Identity(net_id, _string(tags, TAG_COMPUTER), text)


def add_route(
    host: str,
    *,
    local_net_id: str,
    local_host: str,
    route_name: str,
    user: str,
    password: str,
    port: int = UDP_PORT,
    timeout_s: float = 2.0,
) -> None:
    """Add a route on the target at ``host`` back to this machine (``local_net_id`` at
    ``local_host``). Raises ``AdsError`` with the target's reason when it refuses."""
    invoke_id = next(_invoke_ids)
    tags = [
        (TAG_NET_ID, _net_id_bytes(local_net_id)),
        (TAG_COMPUTER, _text(local_host)),
        (TAG_ROUTE_NAME, _text(route_name)),
        (TAG_USER, _text(user)),
        (TAG_PASSWORD, _text(password)),
    ]
    request = encode(invoke_id, SERVICE_ADD_ROUTE, local_net_id, tags)
    _, reply = exchange(host, port, request, invoke_id, timeout_s=timeout_s)
    raw = reply.get(TAG_STATUS, b"")
    if len(raw) != 4:
        raise AdsError(f"{host}:{port} answered the add-route without a status", 0x706)
    (status,) = struct.unpack("<I", raw)
    if status:
        why = _REFUSALS.get(status, "see the target's event log")
        raise AdsError(f"{host} refused the route: ADS error {status:#x} ({why})", status)
