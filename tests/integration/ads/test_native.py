"""The native front end (``fakes.ads._frontend``, ``fakes.ads.native``) over TCP with pyads.

What it answers (reads by handle, of PLC memory, sum reads) must be what the Python path answers,
after every write and cycle (read-after-write), never torn between two variables a cycle writes
together, and only where the Python path would serve: the connection's own handles, a routed
source NetId, the system in RUN, no answer delay. Everything else still reaches Python. Counts
come from the server's ``native_requests``; nothing here depends on timing.
"""

from __future__ import annotations

import math
import os
import struct
import threading
from collections.abc import Iterator

import pyads
import pytest

from fakes.ads import native
from fakes.ads.codec import (
    ReadRequest,
    ReadWriteRequest,
    WriteRequest,
    decode_data_response,
    decode_result,
)
from fakes.ads.constants import (
    ADSIGRP_SYM_HNDBYNAME,
    ADSIGRP_SYM_VALBYHND,
    ADSIGRP_SYM_VERSION,
    Command,
)
from fakes.ads.routes import Route
from fakes.serve import CellService
from fakes.softplc.tables import IG_OUTPUTS, IG_PLC_MEMORY
from tests.integration.ads.conftest import DoubleTarget, connect, next_net_id
from tests.integration.ads.rawclient import SOURCE_NET_ID, RawClient

UDINT = pyads.PLCTYPE_UDINT
NAMES = ["GVL_Test.nCounter", "GVL_Test.fValue", "GVL_Test.bFlag", "GVL_IO.nInput"]


def test_the_extension_is_built() -> None:
    # `pip install -e .` builds it (setup.py); without it every other test here would only
    # exercise the Python path.
    assert native.front_end(b"\x05\x01\x02\x03\x01\x01") is not None


def _served(served: CellService) -> int:
    return served.server.native_requests


def test_reads_are_answered_natively_with_the_python_paths_values(
    served: CellService, plc: pyads.Connection, monkeypatch: pytest.MonkeyPatch
) -> None:
    handle = plc.get_handle("GVL_Test.nCounter")
    plc.write_by_name("GVL_Test.fValue", 2.5, pyads.PLCTYPE_LREAL)
    served.advance(3)
    before = _served(served)
    native_values = [
        plc.read_by_name("", UDINT, handle=handle),
        plc.read(IG_PLC_MEMORY, 4, pyads.PLCTYPE_LREAL),
        plc.read_list_by_name(NAMES),
    ]
    native_values += [plc.read(IG_PLC_MEMORY, 4, pyads.PLCTYPE_LREAL)]  # now held: native
    assert _served(served) - before >= 3
    monkeypatch.setenv(native.ENV_SWITCH, "0")
    python_only = CellService(DoubleTarget(), net_id=next_net_id(), speed=None)
    with python_only:
        other = connect(python_only)
        try:
            other.write_by_name("GVL_Test.fValue", 2.5, pyads.PLCTYPE_LREAL)
            python_only.advance(3)
            theirs = other.get_handle("GVL_Test.nCounter")
            python_values = [
                other.read_by_name("", UDINT, handle=theirs),
                other.read(IG_PLC_MEMORY, 4, pyads.PLCTYPE_LREAL),
                other.read_list_by_name(NAMES),
                other.read(IG_PLC_MEMORY, 4, pyads.PLCTYPE_LREAL),
            ]
        finally:
            other.close()
        assert python_only.server.native_requests == 0
    listed = {NAMES[0]: 3, NAMES[1]: 2.5, NAMES[2]: False, NAMES[3]: 0}
    assert native_values == python_values == [3, 2.5, listed, 2.5]


def test_a_read_after_a_write_or_a_cycle_sees_it(
    served: CellService, plc: pyads.Connection
) -> None:
    handle = plc.get_handle("GVL_Test.nCounter")
    assert plc.read_by_name("", UDINT, handle=handle) == 0
    before = _served(served)
    for value in (7, 8, 1_000_000):
        plc.write_by_name("", value, UDINT, handle=handle)
        assert plc.read_by_name("", UDINT, handle=handle) == value
        assert plc.read_list_by_name(NAMES[:1]) == {NAMES[0]: value}
    served.advance(1)
    assert plc.read_by_name("", UDINT, handle=handle) == 1_000_001
    # Another connection's write is seen too.
    writer = RawClient(served.address, served.server.net_id_text)
    try:
        write = WriteRequest(IG_PLC_MEMORY, 0, struct.pack("<I", 42))
        assert decode_result(writer.request(851, Command.WRITE, write).data) == 0
    finally:
        writer.close()
    assert plc.read_by_name("", UDINT, handle=handle) == 42
    assert _served(served) - before >= 6


def test_shorter_and_longer_buffers_by_handle(served: CellService, plc: pyads.Connection) -> None:
    handle = plc.get_handle("GVL_Test.sText")
    plc.write_by_name("", "hello", pyads.PLCTYPE_STRING, handle=handle)
    for _ in range(2):  # the second time from the snapshot
        assert plc.read_by_name("", pyads.PLCTYPE_STRING, handle=handle) == "hello"
        assert bytes(plc.read(ADSIGRP_SYM_VALBYHND, handle, pyads.PLCTYPE_BYTE * 3)) == b"hel"
    before = _served(served)
    assert plc.read_by_name("", pyads.PLCTYPE_STRING, handle=handle) == "hello"
    assert bytes(plc.read(ADSIGRP_SYM_VALBYHND, handle, pyads.PLCTYPE_BYTE * 3)) == b"hel"
    assert _served(served) - before == 2


def test_handles_stay_their_connections_and_release_ends_them(
    served: CellService, plc: pyads.Connection
) -> None:
    handles = [plc.get_handle("GVL_Test.nCounter") for _ in range(300)]  # grows its table
    plc.write_by_name("", 5, UDINT, handle=handles[0])
    for handle in handles[::2]:
        plc.release_handle(handle)
    before = _served(served)
    assert {plc.read_by_name("", UDINT, handle=h) for h in handles[1::2]} == {5}
    assert _served(served) - before == 150
    for handle in handles[:6:2]:
        with pytest.raises(pyads.ADSError) as released:
            plc.read_by_name("", UDINT, handle=handle)
        assert released.value.err_code == 0x710
    # (pyads shares one TCP connection per NetId in a process: another one is a raw client.)
    other = RawClient(served.address, served.server.net_id_text)
    try:
        read = ReadRequest(ADSIGRP_SYM_VALBYHND, handles[1], 4)
        assert decode_data_response(other.request(851, Command.READ, read).data) == (0x710, b"")
    finally:
        other.close()


def test_outside_run_or_with_an_answer_delay_python_answers(
    served: CellService, plc: pyads.Connection
) -> None:
    handle = plc.get_handle("GVL_Test.nCounter")
    plc.read_by_name("", UDINT, handle=handle)
    served.server.answer_delay_s = 0.01
    before = _served(served)
    assert plc.read_by_name("", UDINT, handle=handle) == 0
    assert _served(served) == before  # the delay is Python's
    served.server.answer_delay_s = 0.0
    system = connect(served, 10000)
    try:
        system.write_control(pyads.ADSSTATE_RECONFIG, 0, 0, pyads.PLCTYPE_INT)
    finally:
        system.close()
    with pytest.raises(pyads.ADSError) as gone:
        plc.read_by_name("", UDINT, handle=handle)
    assert gone.value.err_code == 6  # target port not found: no PLC outside RUN
    assert _served(served) == before


def test_cycles_never_tear_a_sum_read() -> None:
    class Pair(DoubleTarget):
        """Each cycle writes its counter to two variables, which a read sees alike or not."""

        def step(self, cycles: int = 1) -> None:
            super().step(cycles)
            self.image.write_bytes(IG_OUTPUTS, 0, self.image.read_bytes(IG_PLC_MEMORY, 0, 4))

    service = CellService(Pair(), net_id=next_net_id(), speed=math.inf)
    with service:
        plc = connect(service)
        try:
            pairs = [
                plc.read_list_by_name(["GVL_Test.nCounter", "GVL_IO.nOutput"]) for _ in range(500)
            ]
        finally:
            plc.close()
        assert service.server.native_requests >= 400
    seen = [(p["GVL_Test.nCounter"], p["GVL_IO.nOutput"]) for p in pairs]
    assert all(a == b for a, b in seen)
    assert seen[-1][0] > seen[0][0]  # the PLC ran meanwhile


@pytest.fixture
def routed() -> Iterator[CellService]:
    routes = [Route.make("raw", "10.9.8.7.1.1", "127.0.0.1")]
    service = CellService(DoubleTarget(), net_id=next_net_id(), speed=None, routes=routes)
    with service:
        yield service


def _handle(client: RawClient, name: str) -> int:
    request = ReadWriteRequest(ADSIGRP_SYM_HNDBYNAME, 0, 4, name.encode() + b"\0")
    code, data = decode_data_response(client.request(851, Command.READ_WRITE, request).data)
    assert code == 0
    return int(struct.unpack("<I", data)[0])


def test_only_a_routed_source_is_served_natively(routed: CellService) -> None:
    client = RawClient(routed.address, routed.server.net_id_text)
    try:
        handle = _handle(client, "GVL_Test.nCounter")
        read = ReadRequest(ADSIGRP_SYM_VALBYHND, handle, 4)
        before = routed.server.native_requests
        assert decode_data_response(client.request(851, Command.READ, read).data) == (0, bytes(4))
        assert routed.server.native_requests == before + 1
        # The same connection from a NetId without a route: closed, as the Python path does.
        client.sock.sendall(client.frame(851, Command.READ, read).replace(SOURCE_NET_ID, bytes(6)))
        with pytest.raises((ConnectionError, OSError)):
            client.receive()
        assert routed.server.native_requests == before + 1
        assert routed.server.stats.refused_route == 1
    finally:
        client.close()


def test_frames_in_odd_pieces_are_all_answered_in_order(served: CellService) -> None:
    client = RawClient(served.address, served.server.net_id_text)
    try:
        handle = _handle(client, "GVL_Test.nCounter")
        read = client.frame(851, Command.READ, ReadRequest(ADSIGRP_SYM_VALBYHND, handle, 4))
        info = client.frame(851, Command.READ, ReadRequest(ADSIGRP_SYM_VERSION, 0, 1))
        later = client.frame(851, Command.READ, ReadRequest(ADSIGRP_SYM_VALBYHND, handle, 4))
        stream = read + info + later + read[:10]  # a native one, a Python one, ..., a piece
        client.sock.sendall(stream)
        answers = [client.receive() for _ in range(3)]
        client.sock.sendall(read[10:])
        answers.append(client.receive())
        assert [a.header.invoke_id for a in answers] == [2, 3, 4, 2]
        assert all(decode_data_response(a.data)[0] == 0 for a in answers)
    finally:
        client.close()


def test_the_held_ranges_are_bounded(served: CellService, plc: pyads.Connection) -> None:
    for offset in range(native.MAX_SLOTS + 40):
        plc.read(IG_PLC_MEMORY, offset % 40, pyads.PLCTYPE_BYTE * (1 + offset // 40))
    hot = served.server.plc.hot
    # At most MAX_SLOTS, fewer where reading them all would cost more than the budget.
    assert hot is not None and 0 < len(hot) <= native.MAX_SLOTS
    plc.write(IG_PLC_MEMORY, 0, 9, UDINT)
    assert plc.read(IG_PLC_MEMORY, 0, UDINT) == 9  # held or not, the same answer


def test_without_the_extension_python_serves_and_says_so(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(native, "_EXTENSION", None)
    monkeypatch.setattr(native, "_IMPORT_ERROR", "No module named 'fakes.ads._frontend'")
    monkeypatch.setattr(native, "_told", False)
    service = CellService(DoubleTarget(), net_id=next_net_id(), speed=None)
    with service:
        assert service.server.front is None
        plc = connect(service)
        try:
            handle = plc.get_handle("GVL_Test.nCounter")
            service.advance(2)
            assert plc.read_by_name("", UDINT, handle=handle) == 2
        finally:
            plc.close()
        assert service.server.native_requests == 0
    CellService(DoubleTarget(), net_id=next_net_id(), speed=None).stop()  # told once only
    said = capsys.readouterr()
    lines = [line for line in (said.out + said.err).splitlines() if "native front end" in line]
    assert len(lines) == 1 and "not built" in lines[0] and "pip install -e ." in lines[0]


def test_notifications_and_native_answers_share_the_socket_whole() -> None:
    # The writer thread's notification frames and the native answers take turns on one
    # socket: pyads would lose its stream at the first interleaved byte.
    service = CellService(DoubleTarget(), net_id=next_net_id(), speed=1.0)
    with service:
        plc = connect(service)
        try:
            values: list[int] = []

            @plc.notification(UDINT)  # type: ignore[misc]
            def on_sample(_handle: int, _name: str, _stamp: object, value: int) -> None:
                values.append(value)

            attr = pyads.NotificationAttrib(4, pyads.ADSTRANS_SERVERCYCLE, 0, 1)
            notes = plc.add_device_notification("GVL_Test.nCounter", attr, on_sample)
            assert notes is not None
            handle = plc.get_handle("GVL_Test.nCounter")
            before = service.server.native_requests
            reads = [plc.read_by_name("", UDINT, handle=handle) for _ in range(3000)]
            while len(values) < 50 and service.clock.stats.cycles < 100_000:
                reads.append(plc.read_by_name("", UDINT, handle=handle))
            plc.del_device_notification(*notes)
        finally:
            plc.close()
        assert service.server.native_requests - before >= 3000
    assert reads == sorted(reads) and reads[-1] > reads[0]
    got = list(values)
    assert len(got) >= 50 and got == list(range(got[0], got[0] + len(got)))


def test_no_ads_thread_keeps_a_boost_after_its_requests(
    served: CellService, plc: pyads.Connection
) -> None:
    # Python-path requests run boosted to SCHED_FIFO (where the OS allows it); the native pump
    # drops the boost as soon as it waits for the next frame.
    handle = plc.get_handle("GVL_Test.nCounter")
    plc.read_by_name("", UDINT, handle=handle)
    plc.read_state()
    plc.read_by_name("", UDINT, handle=handle)  # native: the reader is back in its pump
    readers = [t for t in threading.enumerate() if t.name.startswith("ads-rx-")]
    assert readers
    for thread in readers:
        assert thread.native_id is not None
        assert os.sched_getscheduler(thread.native_id) == os.SCHED_OTHER, thread.name


def test_a_failing_snapshot_leaves_python_serving(
    served: CellService, plc: pyads.Connection
) -> None:
    handle = plc.get_handle("GVL_Test.nCounter")
    plc.read_by_name("", UDINT, handle=handle)
    hot = served.server.plc.hot
    assert hot is not None

    def broken() -> None:
        raise RuntimeError("a reader bug")

    hot.publish = broken  # type: ignore[method-assign]
    served.advance(3)  # the cycle survives it
    before = served.server.native_requests
    assert plc.read_by_name("", UDINT, handle=handle) == 3
    assert served.server.native_requests == before
    assert served.server.stats.internal_errors == 1
    served.advance(1)
    assert plc.read_by_name("", UDINT, handle=handle) == 4
