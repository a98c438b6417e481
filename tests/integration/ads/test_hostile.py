"""Hostile and careless clients over TCP: every size and count a request names is bounded.

Expected ADS codes are Beckhoff's (InfoSys "ADS Return Codes"): 0x705 invalid size, 0x70A no
memory, 0x70B invalid parameter, 0x710 symbol not found.
"""

from __future__ import annotations

import contextlib
import socket
import struct
import time
import tracemalloc
from collections.abc import Iterator

import pyads
import pytest

from fakes.ads import sums
from fakes.ads.codec import (
    AddNotificationRequest,
    ReadRequest,
    ReadWriteRequest,
    decode_add_notification,
    decode_data_response,
)
from fakes.ads.constants import Command
from fakes.ads.notifications import MAX_PER_CONNECTION
from fakes.ads.transport import TransportLimits
from fakes.serve import CellService
from tests.integration.ads.conftest import DoubleTarget, connect, next_net_id
from tests.integration.ads.rawclient import RawClient

INVALID_SIZE, NO_MEMORY, INVALID_PARM, NOT_FOUND = 0x705, 0x70A, 0x70B, 0x710
SUM_READ, SUM_READ_WRITE, SUM_ADD_NOTES, HANDLE_BY_NAME = 0xF080, 0xF082, 0xF085, 0xF003
COUNTER_OFFSET, VALUE_OFFSET = 0, 4  # GVL_Test.nCounter, GVL_Test.fValue in 0x4040
WAIT_S = 10.0  # generous bound for things that happen at once on an idle machine


@pytest.fixture
def raw(served: CellService) -> Iterator[RawClient]:
    client = RawClient(served.address, served.server.net_id_text)
    yield client
    client.close()


def _rw(client: RawClient, ig: int, io: int, read_length: int, data: bytes) -> tuple[int, bytes]:
    request = ReadWriteRequest(ig, io, read_length, data)
    code, payload = decode_data_response(client.request(851, Command.READ_WRITE, request).data)
    return code, payload


def _results(payload: bytes, stride: int) -> list[int]:
    return [struct.unpack_from("<I", payload, i)[0] for i in range(0, len(payload), stride)]


def test_sum_read_bomb_is_refused_before_any_allocation(raw: RawClient) -> None:
    tracemalloc.start()
    try:
        # The 56-byte frame of the report: one sub-read asking for 0x7FFFFFFF bytes, then six.
        for count in (1, 6):
            items = [(0x4040, 0, 0x7FFF_FFFF)] * count
            code, _ = _rw(raw, SUM_READ, count, 0xFFFF_FFFF, sums.encode_sum_read(items))
            assert code == INVALID_SIZE
        _, peak_bytes = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak_bytes < 16 * 1024 * 1024
    # The same connection still works.
    code, data = decode_data_response(
        raw.request(851, Command.READ, ReadRequest(0x4040, 0, 4)).data
    )
    assert code == 0 and len(data) == 4


def test_sum_commands_beyond_500_sub_requests_are_refused(raw: RawClient) -> None:
    items = [(0x4040, 0, 4)] * 501
    code, _ = _rw(raw, SUM_READ, 501, 8 * 501, sums.encode_sum_read(items))
    assert code == INVALID_PARM
    code, payload = _rw(raw, SUM_READ, 500, 8 * 500, sums.encode_sum_read(items[:500]))
    assert code == 0 and len(payload) == 8 * 500


def _add_notes(client: RawClient, count: int, offset: int = VALUE_OFFSET) -> list[int]:
    # ig, io, length, mode 4 (on change), max delay 0, cycle 0
    note = struct.pack("<IIIIII16s", 0x4040, offset, 8, 4, 0, 0, bytes(16))
    code, payload = _rw(client, SUM_ADD_NOTES, count, 8 * count, note * count)
    assert code == 0
    return _results(payload, 8)


def test_ten_thousand_subscriptions_are_capped_and_cost_nothing_while_quiet(
    served: CellService, raw: RawClient
) -> None:
    results: list[int] = []
    for _ in range(20):
        results += _add_notes(raw, 500)
    assert results.count(0) == MAX_PER_CONNECTION
    assert results.count(NO_MEMORY) == 10_000 - MAX_PER_CONNECTION
    stats = served.server.plc.notifications.stats
    served.advance(2)  # the first samples go out
    reads, checks = stats.region_reads, stats.checks
    served.advance(1000)
    # GVL_Test.fValue does not change: one read of its 8 bytes per cycle, no subscription looked at.
    assert stats.region_reads - reads == 1000
    assert stats.checks - checks == 0
    # Another connection still gets its subscriptions (the cap is per connection).
    other = RawClient(served.address, served.server.net_id_text)
    assert _add_notes(other, 3) == [0, 0, 0]
    other.close()


def test_a_subscription_longer_than_its_symbol_is_refused(raw: RawClient) -> None:
    code, payload = _rw(raw, HANDLE_BY_NAME, 0, 4, b"GVL_Test.nCounter\0")  # a 4-byte UDINT
    assert code == 0
    (handle,) = struct.unpack("<I", payload)
    for length, expected in ((4, 0), (5, INVALID_SIZE), (8, INVALID_SIZE)):
        # by handle (0xF005), on change, no delay, every cycle
        note = AddNotificationRequest(0xF005, handle, length, 4, 0, 0)
        answer = raw.request(851, Command.ADD_NOTIFICATION, note)
        result, _ = decode_add_notification(answer.data)
        assert result == expected, length


def test_handles_are_bounded_per_connection_and_owned_by_it(
    served: CellService, raw: RawClient
) -> None:
    from fakes.ads.handles import MAX_HANDLES_PER_CONNECTION

    name = b"GVL_Test.nCounter\0"
    head = struct.pack("<IIII", HANDLE_BY_NAME, 0, 4, len(name))
    codes: list[int] = []
    handles: list[int] = []
    for _ in range(MAX_HANDLES_PER_CONNECTION // 500 + 1):
        code, payload = _rw(raw, SUM_READ_WRITE, 500, 0xFFFF, head * 500 + name * 500)
        assert code == 0
        heads = [struct.unpack_from("<II", payload, 8 * i) for i in range(500)]
        codes += [c for c, _ in heads]
        pos = 8 * 500  # the blocks follow the heads, each as long as its head says
        for code, length in heads:
            if code == 0:
                handles.append(struct.unpack_from("<I", payload, pos)[0])
            pos += length
    assert codes.count(0) == MAX_HANDLES_PER_CONNECTION
    assert set(codes) == {0, NO_MEMORY}
    assert served.server.plc.handle_count() == MAX_HANDLES_PER_CONNECTION
    # Another connection cannot use or release them: for it, they do not exist (0x710).
    other = RawClient(served.address, served.server.net_id_text)
    read = other.request(851, Command.READ, ReadRequest(0xF005, handles[0], 4))
    assert decode_data_response(read.data)[0] == NOT_FOUND
    other.close()
    raw.close()  # closing the owner frees them
    deadline = time.monotonic() + WAIT_S
    while served.server.plc.handle_count() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert served.server.plc.handle_count() == 0


def _service(limits: TransportLimits) -> CellService:
    return CellService(DoubleTarget(), net_id=next_net_id(), speed=None, limits=limits)


def test_idle_sockets_and_a_dribbler_do_not_lock_out_a_new_client() -> None:
    limits = TransportLimits(max_connections=128, frame_deadline_s=1.0)
    with _service(limits) as service:
        idle = [socket.create_connection(service.address, timeout=WAIT_S) for _ in range(200)]
        dribbler = socket.create_connection(service.address, timeout=WAIT_S)
        dribbler.sendall(b"\0\0")  # the start of a frame header, then a byte now and then
        plc = connect(service)
        try:
            assert plc.read_by_name("GVL_Test.nCounter", pyads.PLCTYPE_UDINT) == 0
        finally:
            plc.close()
        stats = service.server.transport_stats
        assert stats.evicted_idle >= 200 + 2 - 128
        assert service.server.connection_count() <= 128
        # The dribbler's frame does not complete within its deadline: it is closed.
        deadline = time.monotonic() + WAIT_S
        closed = False
        while not closed and time.monotonic() < deadline:
            try:
                dribbler.sendall(b"\0")
                dribbler.settimeout(0.2)
                closed = dribbler.recv(1) == b""
            except TimeoutError:
                continue
            except OSError:
                closed = True
        assert closed
        for sock in [*idle, dribbler]:
            sock.close()


def test_unfinished_frames_are_bounded_in_total() -> None:
    cap = 1024 * 1024
    with _service(TransportLimits(max_buffered_bytes=cap, frame_deadline_s=30.0)) as service:
        # 20 clients each announce a 1 MiB frame and send 200 kB of it: 4 MB asked, 1 MiB allowed.
        header = struct.pack("<HI", 0, 1024 * 1024)
        clients = []
        for _ in range(20):
            sock = socket.create_connection(service.address, timeout=WAIT_S)
            with contextlib.suppress(OSError):  # closed by the server already: fine
                sock.sendall(header + bytes(200_000))
            clients.append(sock)
        deadline = time.monotonic() + WAIT_S
        stats = service.server.transport_stats
        while stats.dropped_buffer < 15 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert service.server.buffered_input_bytes <= cap
        assert stats.dropped_buffer >= 20 - cap // 200_000
        for sock in clients:
            sock.close()
