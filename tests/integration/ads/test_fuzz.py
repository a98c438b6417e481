"""Bounded fuzzing: malformed and random frames never crash or wedge the server."""

from __future__ import annotations

import socket
import struct

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fakes.ads.codec import AmsHeader, decode_state, encode_packet
from fakes.ads.constants import AdsState, Command
from fakes.serve import CellService
from tests.integration.ads.conftest import DoubleTarget, next_net_id
from tests.integration.ads.rawclient import RawClient

SERVICE = CellService(DoubleTarget(), net_id=next_net_id(), speed=None)
INDEX_GROUPS = [0x4040, 0xF020, 0xF030, 0xF003, 0xF004, 0xF005, 0xF006, 0xF008, 0xF009, 0xF00B,
                0xF00C, 0xF00E, 0xF00F, 0xF011, 0xF080, 0xF081, 0xF082, 0xF085, 0xF086,
                0xF100]  # fmt: skip
FUZZ = settings(
    max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)

u32 = st.integers(0, 2**32 - 1)
small = st.integers(0, 4096)
payloads = st.one_of(
    st.binary(max_size=256),
    st.tuples(st.sampled_from(INDEX_GROUPS), u32 | small, u32 | small).map(
        lambda t: struct.pack("<III", *t)
    ),
    st.tuples(st.sampled_from(INDEX_GROUPS), small, small, st.binary(max_size=64)).map(
        lambda t: struct.pack("<IIII", t[0], t[1], t[2], len(t[3])) + t[3]
    ),
    st.tuples(st.sampled_from(INDEX_GROUPS), st.integers(0, 600), st.binary(max_size=128)).map(
        lambda t: struct.pack("<IIII", t[0], t[1], 4096, len(t[2])) + t[2]
    ),
)


def _probe(client: RawClient) -> int:
    """A well-formed read state on port 10000; returns the state."""
    packet = client.request(10000, Command.READ_STATE, None)
    assert packet.header.error_code == 0
    return decode_state(packet.data)[1]


def _restore(client: RawClient) -> None:
    # Fuzzed write_control frames may have stopped the system or the PLC: restart both.
    client.request(10000, Command.WRITE_CONTROL, None)  # malformed (no payload): answered too
    reset = struct.pack("<HHI", AdsState.RESET, 0, 0)
    run = struct.pack("<HHI", AdsState.RUN, 0, 0)
    for port, body in ((10000, reset), (851, run)):
        header = AmsHeader(client.target, port, b"\x0a\x09\x08\x07\x01\x01", 40001,
                           Command.WRITE_CONTROL, 4, 0, 0, 0xFFFF)  # fmt: skip
        client.sock.sendall(encode_packet(header, body))
        while client.receive().header.invoke_id != 0xFFFF:
            pass


@FUZZ
@given(garbage=st.binary(min_size=1, max_size=512))
def test_random_bytes_on_a_fresh_connection(garbage: bytes) -> None:
    with socket.create_connection(SERVICE.address, timeout=5) as sock:
        sock.sendall(garbage)
    probe = RawClient(SERVICE.address, SERVICE.server.net_id_text)
    try:
        assert _probe(probe) in (5, 15, 6)
    finally:
        probe.close()


@FUZZ
@given(
    command=st.integers(0, 12),
    port=st.sampled_from([851, 10000, 27999, 852, 0]),
    flags=st.sampled_from([0x0004, 0x0005, 0x0000, 0x0044]),
    own_net_id=st.booleans(),
    payload=payloads,
)
def test_framed_random_requests_keep_the_stream_alive(
    command: int, port: int, flags: int, own_net_id: bool, payload: bytes
) -> None:
    client = RawClient(SERVICE.address, SERVICE.server.net_id_text)
    try:
        target = client.target if own_net_id else b"\x01\x02\x03\x04\x05\x06"
        header = AmsHeader(target, port, b"\x0a\x09\x08\x07\x01\x01", 40001, command, flags,
                           0, 0, 0xABCD)  # fmt: skip
        client.sock.sendall(encode_packet(header, payload))
        assert _probe(client) in (5, 15, 6)
        _restore(client)
        assert _probe(client) == 5
        assert SERVICE.server.stats.internal_errors == 0
    finally:
        client.close()


def setup_module() -> None:
    SERVICE.start()


def teardown_module() -> None:
    SERVICE.stop()
