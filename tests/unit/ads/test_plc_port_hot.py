"""Port 851 and the native front end: which ranges it hands to the snapshot (``PlcPort.hot``)
and the planned readers it gives for them (``range_reader``), without the extension.

A range goes to the snapshot once a client read it successfully: by a new symbol handle (the
symbol's own group, offset and size), by a read by handle, or by a sum read (0xF080) whose
sub-reads all succeeded, and then only its memory ranges among the ``count`` it names.
"""

from __future__ import annotations

import struct
from typing import cast

import pytest

from fakes.ads import sums
from fakes.ads.native import HotRanges
from fakes.ads.plc_port import PlcPort
from fakes.ads.plc_sums import Refused
from fakes.ads.transport import Connection
from tests.unit.ads.double import DoubleImage
from tests.unit.ads.test_plc_port import SERVER, RecordingConn, _rw

# GVL_Test.nCounter (UDINT @0) and GVL_Test.fValue (LREAL @4) in the PLC memory group 0x4040
COUNTER = (0x4040, 0, 4)
VALUE = (0x4040, 4, 8)


class RecordingHot:
    """Stands in for ``fakes.ads.native.HotRanges``: records what the port registers."""

    def __init__(self) -> None:
        self.registered: list[tuple[int, int, int]] = []

    def register(self, ig: int, io: int, length: int) -> None:
        self.registered.append((ig, io, length))

    def reset(self) -> None:
        self.registered.clear()


@pytest.fixture
def port() -> PlcPort:
    return PlcPort(DoubleImage(), SERVER, 851)


def _with_hot(port: PlcPort) -> RecordingHot:
    hot = RecordingHot()
    port.hot = cast(HotRanges, hot)
    return hot


def test_a_new_handle_registers_its_symbols_range(port: PlcPort) -> None:
    hot = _with_hot(port)
    code, raw = _rw(port, RecordingConn(), 0xF003, 0, 4, b"GVL_Test.fValue")
    assert code == 0 and len(raw) == 4
    assert hot.registered == [VALUE]


def test_every_sum_read_registers_its_ranges_planned_or_not(port: PlcPort) -> None:
    hot = _with_hot(port)
    conn = cast(Connection, RecordingConn())
    request = sums.encode_sum_read([COUNTER, VALUE])
    for _ in range(3):  # the first read plans the list, the next ones read it by that plan
        hot.registered.clear()
        answer = port.sum_read(conn, 2, request, 8 + 12)
        assert answer[:8] == bytes(8)  # two error codes of 0
        assert set(hot.registered) == {COUNTER, VALUE}


def test_a_sum_read_registers_only_its_successful_sub_reads(port: PlcPort) -> None:
    hot = _with_hot(port)
    conn = cast(Connection, RecordingConn())
    bad = (0x4040, 1_000_000, 4)  # past the end of the PLC memory
    request = sums.encode_sum_read([COUNTER, bad])
    for _ in range(2):
        hot.registered.clear()
        answer = port.sum_read(conn, 2, request, 8 + 8)
        assert answer[:8] == struct.pack("<II", 0, 0x703)  # 0x703: invalid index offset
        assert set(hot.registered) == {COUNTER}


def test_a_sum_read_registers_only_the_ranges_its_count_names(port: PlcPort) -> None:
    hot = _with_hot(port)
    conn = cast(Connection, RecordingConn())
    request = sums.encode_sum_read([COUNTER, VALUE])  # 24 bytes, but a count of 1
    port.image.write_bytes(0x4040, 0, struct.pack("<I", 9))
    for _ in range(2):
        hot.registered.clear()
        assert port.sum_read(conn, 1, request, 4 + 4) == bytes(4) + struct.pack("<I", 9)
        assert set(hot.registered) == {COUNTER}


def test_a_range_reader_reads_the_range_each_call(port: PlcPort) -> None:
    read = port.range_reader(*VALUE)
    port.image.write_bytes(0x4040, 4, struct.pack("<d", 2.5))
    assert read() == struct.pack("<d", 2.5)
    port.image.write_bytes(0x4040, 4, struct.pack("<d", -1.0))
    assert read() == struct.pack("<d", -1.0)
    port.image.write_bytes(0x4040, 0, struct.pack("<I", 7))
    assert port.range_reader(*COUNTER)() == struct.pack("<I", 7)


def test_a_range_reader_of_a_bad_range_is_refused_with_its_ads_error(port: PlcPort) -> None:
    # ADS return codes (Beckhoff): 0x703 invalid index offset, 0x702 invalid index group
    with pytest.raises(Refused) as info:
        port.range_reader(0x4040, 1_000_000, 4)
    assert info.value.code == 0x703
    with pytest.raises(Refused) as info:
        port.range_reader(0x1234, 0, 4)
    assert info.value.code == 0x702
