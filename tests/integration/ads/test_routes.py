"""Routes like a TwinCAT router, the UDP discovery/add-route service, loopback-only serving."""

from __future__ import annotations

import socket
import struct
from collections.abc import Iterator

import pyads
import pytest

from fakes.ads.codec import (
    AmsHeader,
    AmsPacket,
    ReadRequest,
    decode_data_response,
    decode_packet,
    encode_packet,
    parse_net_id,
)
from fakes.ads.constants import Command
from fakes.ads.control import ControlClient
from fakes.ads.routes import Route
from fakes.ads.server import AdsServer
from fakes.ads.udp import ENV_PASSWORD, ENV_USER, decode_message, encode_message
from fakes.serve import CellService
from tests.integration.ads.conftest import DoubleTarget, next_net_id
from tests.integration.ads.rawclient import SOURCE_NET_ID, RawClient
from tests.unit.ads.double import DoubleImage

CLIENT_NET_ID = "10.9.8.7.1.1"  # what RawClient sends as its source NetId
MAGIC = bytes.fromhex("03661471")  # 0x71146603 little endian, as TwinCAT sends it
INVALID_ACCESS = 0x704


def _served(routes: list[Route]) -> CellService:
    return CellService(DoubleTarget(), net_id=next_net_id(), speed=None, routes=routes, udp_port=0)


def _read_works(client: RawClient) -> bool:
    try:
        answer = client.request(851, Command.READ, ReadRequest(0x4040, 0, 4))
    except (ConnectionError, OSError):
        return False
    return decode_data_response(answer.data)[0] == 0


def test_without_routes_loopback_clients_are_served() -> None:
    with _served([]) as service:
        client = RawClient(service.address, service.server.net_id_text)
        assert _read_works(client)
        client.close()


def test_with_routes_only_known_netids_from_their_host_are_served() -> None:
    route = Route.make("engineering-pc", CLIENT_NET_ID, "127.0.0.1")
    with _served([route]) as service:
        known = RawClient(service.address, service.server.net_id_text)
        assert _read_works(known)
        known.close()
        # Same NetId from another host than the route names: closed without an answer.
        elsewhere = RawClient(service.address, service.server.net_id_text, source_host="127.0.0.2")
        assert not _read_works(elsewhere)
        elsewhere.close()
        # A NetId without a route: closed too.
        stranger = RawClient(service.address, service.server.net_id_text)
        header = AmsHeader(
            service.server.net_id, 851, parse_net_id("10.1.1.1.1.1"), 30000, 4, 4, 0, 0, 9
        )
        stranger.sock.sendall(encode_packet(header, b""))
        assert stranger.sock.recv(100) == b""
        stranger.close()
        assert service.server.stats.refused_route == 2
        # The fault-injection port stays reachable from loopback (it needs no route).
        host, port = service.address
        with ControlClient(host, port, service.server.net_id_text) as control:
            assert control.call("state")["system"] == "RUN"


class _RemotePeer:
    """A connection that looks as if it came from another machine."""

    id = 999_999
    closed = False
    peer = ("192.0.2.10", 40000)
    peer_is_loopback = False

    def close(self) -> None:
        self.closed = True


def test_control_port_does_not_exist_for_other_hosts() -> None:
    server = AdsServer(DoubleImage(), net_id=next_net_id())
    server.add_port(27999, server.system, locked=False, loopback_only=True)
    header = AmsHeader(server.net_id, 27999, SOURCE_NET_ID, 30000, Command.READ_STATE, 4, 0, 0, 1)
    answer = server._on_packet(_RemotePeer(), AmsPacket(header, b""))  # type: ignore[arg-type]
    assert answer is not None
    assert decode_packet(answer[6:]).header.error_code == 0x6  # AMS: target port not found


def test_a_non_loopback_bind_needs_allow_remote() -> None:
    with pytest.raises(ValueError, match="allow_remote"):
        AdsServer(DoubleImage(), host="0.0.0.0")


def _udp(address: tuple[str, int], packet: bytes) -> bytes:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.settimeout(5.0)
        sock.sendto(packet, address)
        return sock.recvfrom(2048)[0]


def test_discovery_answers_netid_name_and_version() -> None:
    with _served([]) as service:
        assert service.udp is not None
        # identify (service 1), invoke id 7, from NetId 0.0.0.0.0.0 port 0, no tags
        request = MAGIC + bytes.fromhex("0700000001000000000000000000000000000000")
        reply = decode_message(_udp(service.udp.address, request))
        assert reply is not None
        assert reply.service == 0x8000_0001 and reply.invoke_id == 7
        assert reply.net_id == service.server.net_id and reply.port == 10000
        assert reply.tags[5] == b"cellctl-sim\0"
        assert reply.tags[3] == bytes((3, 1)) + struct.pack("<H", 4024)
        # Not a TwinCAT packet: no answer at all.
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.settimeout(0.5)
            sock.sendto(b"hello", service.udp.address)
            with pytest.raises(TimeoutError):
                sock.recvfrom(2048)


@pytest.fixture
def credentials(monkeypatch: pytest.MonkeyPatch) -> Iterator[tuple[str, str]]:
    monkeypatch.setenv(ENV_USER, "Administrator")
    monkeypatch.setenv(ENV_PASSWORD, "s3cret")
    yield "Administrator", "s3cret"


def test_pyads_add_route_with_the_right_credentials(
    credentials: tuple[str, str], monkeypatch: pytest.MonkeyPatch
) -> None:
    user, password = credentials
    with _served([]) as service:
        assert service.udp is not None
        monkeypatch.setattr(pyads.pyads_ex, "PORT_REMOTE_UDP", service.udp.address[1])
        added = pyads.add_route_to_plc(
            CLIENT_NET_ID, "127.0.0.1", "127.0.0.1", user, password, route_name="bench"
        )
        assert added is True
        assert [r.describe() for r in service.server.routes.routes()] == [
            {"name": "bench", "net_id": CLIENT_NET_ID, "host": "127.0.0.1"}
        ]
        # From now on routes are configured: the routed NetId is served, others are not.
        routed = RawClient(service.address, service.server.net_id_text)
        assert _read_works(routed)
        routed.close()


def test_add_route_with_wrong_or_unset_credentials_is_refused(
    credentials: tuple[str, str], monkeypatch: pytest.MonkeyPatch
) -> None:
    with _served([]) as service:
        assert service.udp is not None
        tags = [(7, parse_net_id(CLIENT_NET_ID)), (5, b"127.0.0.1\0"), (12, b"x\0"),
                (13, b"Administrator\0"), (2, b"guess\0")]  # fmt: skip
        request = encode_message(0, 6, parse_net_id(CLIENT_NET_ID), 10000, tags)
        reply = decode_message(_udp(service.udp.address, request))
        assert reply is not None and reply.service == 0x8000_0006
        assert struct.unpack("<I", reply.tags[1]) == (INVALID_ACCESS,)
        monkeypatch.delenv(ENV_PASSWORD)  # no credentials configured: nothing is accepted
        right = [*tags[:4], (2, b"s3cret\0")]
        request = encode_message(0, 6, parse_net_id(CLIENT_NET_ID), 10000, right)
        reply = decode_message(_udp(service.udp.address, request))
        assert reply is not None
        assert struct.unpack("<I", reply.tags[1]) == (INVALID_ACCESS,)
        assert service.server.routes.routes() == []
