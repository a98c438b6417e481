"""Reads and sum reads answered from the frame bytes: the same answer as the decoded path."""

from __future__ import annotations

import itertools
import struct
import threading
from typing import Any, cast

import pytest

from fakes.ads.codec import (
    AmsHeader,
    FrameError,
    ReadRequest,
    ReadWriteRequest,
    decode_data_response,
    decode_packet,
    encode_packet,
    encode_request,
    parse_net_id,
)
from fakes.ads.constants import (
    ADSIGRP_DEVICE_DATA,
    ADSIGRP_SUMUP_READ,
    ADSIGRP_SYM_HNDBYNAME,
    ADSIGRP_SYM_UPLOADINFO2,
    ADSIGRP_SYM_VALBYHND,
    ADSIGRP_SYM_VERSION,
    AdsState,
    Command,
)
from fakes.ads.routes import Route, RouteTable
from fakes.ads.server import AdsServer
from fakes.ads.sums import encode_sum_read
from fakes.ads.transport import Connection
from fakes.softplc.tables import IG_INPUTS, IG_PLC_MEMORY
from tests.unit.ads.double import DoubleImage

SERVER = "5.9.9.9.1.1"
CLIENT = parse_net_id("127.0.0.1.1.1")
_ids = itertools.count(1)
_invoke = itertools.count(1)


class LoopbackConn:
    def __init__(self) -> None:
        self.id = next(_ids)
        self.closed = False
        self.peer = ("127.0.0.1", 40000 + self.id)
        self.peer_is_loopback = True

    def close(self) -> None:
        self.closed = True


def _body(command: int, payload: bytes, net_id: str = SERVER, flags: int = 4) -> bytes:
    header = AmsHeader(
        parse_net_id(net_id), 851, CLIENT, 30000, command, flags, 0, 0, next(_invoke)
    )
    return encode_packet(header, payload)[6:]


def _read(ig: int, io: int, length: int) -> bytes:
    return _body(Command.READ, encode_request(ReadRequest(ig, io, length)))


def _read_write(ig: int, io: int, length: int, data: bytes) -> bytes:
    return _body(Command.READ_WRITE, encode_request(ReadWriteRequest(ig, io, length, data)))


def _both(server: AdsServer, conn: LoopbackConn, body: bytes, fast: bool = False) -> bytes | None:
    """The answer from the frame bytes, checked against the answer of the decoded path;
    ``fast``: it must not have been decoded."""
    c = cast(Connection, conn)
    slow = server._on_packet(c, decode_packet(body))
    if fast:
        server._on_packet = _not_decoded  # type: ignore[method-assign,assignment]
    try:
        answer = server._on_frame(c, body)
    finally:
        server.__dict__.pop("_on_packet", None)
    assert answer == slow
    return answer


def _not_decoded(*_: object) -> None:
    pytest.fail("decoded, not answered from the frame bytes")


def _handle(server: AdsServer, conn: LoopbackConn, name: str) -> int:
    body = _read_write(ADSIGRP_SYM_HNDBYNAME, 0, 4, name.encode() + b"\0")
    answer = server._on_frame(cast(Connection, conn), body)  # (each call makes a new handle)
    assert answer is not None
    code, data = decode_data_response(answer[38:])
    assert code == 0
    return int(struct.unpack("<I", data)[0])


@pytest.fixture
def server() -> AdsServer:
    return AdsServer(DoubleImage(), net_id=SERVER)


def test_reads_answer_as_the_decoded_path(server: AdsServer) -> None:
    conn, other = LoopbackConn(), LoopbackConn()
    counter = _handle(server, conn, "GVL_Test.nCounter")
    text = _handle(server, conn, "GVL_Test.sText")
    theirs = _handle(server, other, "GVL_Test.fValue")
    server.plc.image.write_bytes(IG_PLC_MEMORY, 0, struct.pack("<I", 77))
    requests = [
        _read(ADSIGRP_SYM_VALBYHND, counter, 4),
        _read(ADSIGRP_SYM_VALBYHND, counter, 2),  # fewer bytes than the symbol
        _read(ADSIGRP_SYM_VALBYHND, text, 1024),  # a longer buffer gets the symbol's bytes
        _read(ADSIGRP_SYM_VALBYHND, theirs, 8),  # another connection's handle: 0x710
        _read(ADSIGRP_SYM_VALBYHND, 0x1234, 4),
        _read(IG_PLC_MEMORY, 0, 44),
        _read(IG_PLC_MEMORY, 10_000, 4),
        _read(IG_INPUTS, 0, 4),
        _read(0x7777, 0, 4),
        _read(ADSIGRP_SYM_VERSION, 0, 1),
        _read(ADSIGRP_SYM_UPLOADINFO2, 0, 24),
        _read(ADSIGRP_DEVICE_DATA, 0, 4),
        _body(Command.READ, encode_request(ReadRequest(IG_PLC_MEMORY, 0, 4)) + bytes(4)),
        _body(Command.READ, b"\0" * 8),  # too short: invalid data
    ]
    answers = [_both(server, conn, body, fast=k < 12) for k, body in enumerate(requests)]
    assert decode_data_response(cast(bytes, answers[0])[38:]) == (0, struct.pack("<I", 77))
    assert decode_data_response(cast(bytes, answers[3])[38:]) == (0x710, b"")


def test_sum_reads_answer_as_the_decoded_path(server: AdsServer) -> None:
    conn = LoopbackConn()
    good = [(IG_PLC_MEMORY, 0, 4), (IG_PLC_MEMORY, 4, 8), (IG_INPUTS, 0, 4)]
    bad = [*good, (IG_PLC_MEMORY, 10_000, 4), (0x7777, 0, 2)]
    bomb = [(IG_PLC_MEMORY, 0, 0x7FFF_FFFF)]
    for items, read_length in [(good, 1000), (good, 1000), (bad, 1000), (good, 8), (bomb, 2**31)]:
        data = encode_sum_read(items)
        body = _read_write(ADSIGRP_SUMUP_READ, len(items), read_length, data)
        _both(server, conn, body, fast=True)
    sums = encode_sum_read(good)
    _both(server, conn, _read_write(ADSIGRP_SUMUP_READ, 501, 10_000, sums), fast=True)
    _both(server, conn, _read_write(ADSIGRP_SUMUP_READ, 3, 1000, sums[:20]), fast=True)
    _both(server, conn, _body(Command.READ_WRITE, b"\0" * 12))  # shorter than its head


def test_refusals_before_the_service_are_the_decoded_paths(server: AdsServer) -> None:
    conn = LoopbackConn()
    _both(
        server, conn, _body(Command.READ, encode_request(ReadRequest(0x4040, 0, 4)), "1.2.3.4.5.6")
    )
    _both(server, conn, _body(Command.READ, encode_request(ReadRequest(0x4040, 0, 4)), flags=5))
    server.system.state = AdsState.CONFIG  # port 851 is gone outside RUN
    _both(server, conn, _read(IG_PLC_MEMORY, 0, 4))


def test_a_packet_shorter_than_its_header_says_is_a_frame_error(server: AdsServer) -> None:
    with pytest.raises(FrameError):
        server._on_frame(cast(Connection, LoopbackConn()), _read(IG_PLC_MEMORY, 0, 4) + bytes(4))


def test_a_frame_without_a_route_closes_its_connection() -> None:
    routes = RouteTable([Route.make("other", "10.1.1.1.1.1", "127.0.0.1")])
    server = AdsServer(DoubleImage(), net_id=SERVER, routes=routes)
    conn = LoopbackConn()
    assert server._on_frame(cast(Connection, conn), _read(IG_PLC_MEMORY, 0, 4)) is None
    assert conn.closed and server.stats.refused_route == 1


def test_a_failing_read_answers_0x700_and_keeps_the_connection(
    server: AdsServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    def broken(*_: Any) -> bytes:
        raise RuntimeError("a bug")

    monkeypatch.setattr(server.plc, "read_range", broken)
    conn = LoopbackConn()
    answer = _both(server, conn, _read(IG_PLC_MEMORY, 0, 4), fast=True)
    assert answer is not None and decode_data_response(answer[38:]) == (0x700, b"")
    assert server.stats.internal_errors == 2 and not conn.closed


def test_requests_wait_for_an_overdue_plc_cycle(server: AdsServer) -> None:
    # The PLC clock's gate: an overdue cycle runs before the next request is served.
    conn = LoopbackConn()
    server.gate.due_ns = 0
    answers: list[bytes | None] = []
    thread = threading.Thread(
        target=lambda: answers.append(
            server._on_frame(cast(Connection, conn), _read(IG_PLC_MEMORY, 0, 4))
        )
    )
    thread.start()
    for _ in range(10_000):
        if server.gate.waits:
            break
        thread.join(0.001)
    assert server.gate.waits == 1
    server.gate.open()  # the cycle ran (and no other is due)
    thread.join(30.0)
    assert len(answers) == 1 and answers[0] is not None
    assert decode_data_response(answers[0][38:])[0] == 0
