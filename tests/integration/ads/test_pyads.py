"""Real pyads (Beckhoff's AdsLib) over TCP on 127.0.0.1 against the served double image."""

from __future__ import annotations

import contextlib
import ctypes
import datetime
import itertools
import queue
import struct
import time

import pyads
import pytest

from fakes.ads.constants import AdsState
from fakes.serve import CellService
from tests.integration.ads.conftest import connect
from tests.unit.ads.double import SYMBOLS

ADS_SYMBOL_NOT_FOUND = 0x710
AMS_PORT_NOT_FOUND = 0x6
NOTIFY_WAIT_S = 5.0
DROP_TIMEOUT_MS = 500
STAMPS: list[datetime.datetime] = []  # every notification's time stamp, as pyads decoded it


def test_device_info_and_state(plc: pyads.Connection) -> None:
    name, version = plc.read_device_info()
    assert name == "Plc30 App"
    assert (version.version, version.revision, version.build) == (3, 1, 4024)
    assert plc.read_state() == (5, 0)


def test_read_write_by_name(plc: pyads.Connection) -> None:
    plc.write_by_name("GVL_Test.fValue", 3.25, pyads.PLCTYPE_LREAL)
    assert plc.read_by_name("GVL_Test.fValue", pyads.PLCTYPE_LREAL) == 3.25
    # Without a type pyads asks the symbol info (0xF009) first.
    assert plc.read_by_name("gvl_test.fvalue") == 3.25
    plc.write_by_name("GVL_Test.sText", "hello cell", pyads.PLCTYPE_STRING)
    assert plc.read_by_name("GVL_Test.sText", pyads.PLCTYPE_STRING) == "hello cell"
    plc.write_by_name("GVL_Test.aValues[3]", -7, pyads.PLCTYPE_INT)
    assert plc.read_by_name("GVL_Test.aValues", pyads.PLCTYPE_INT * 10)[3] == -7


def test_read_write_by_handle(served: CellService, plc: pyads.Connection) -> None:
    handle = plc.get_handle("GVL_Test.nCounter")
    assert handle
    served.advance(5)
    assert plc.read_by_name("", pyads.PLCTYPE_UDINT, handle=handle) == 5
    plc.write_by_name("", 1000, pyads.PLCTYPE_UDINT, handle=handle)
    served.advance(1)
    assert plc.read_by_name("", pyads.PLCTYPE_UDINT, handle=handle) == 1001
    plc.release_handle(handle)
    with pytest.raises(pyads.ADSError) as err:
        plc.read_by_name("", pyads.PLCTYPE_UDINT, handle=handle)
    assert err.value.err_code == ADS_SYMBOL_NOT_FOUND


def test_unknown_symbol_is_refused(plc: pyads.Connection) -> None:
    with pytest.raises(pyads.ADSError) as err:
        plc.read_by_name("GVL_Test.nMissing", pyads.PLCTYPE_INT)
    assert err.value.err_code == ADS_SYMBOL_NOT_FOUND


def test_structure_read_write(plc: pyads.Connection) -> None:
    layout = (
        ("nState", pyads.PLCTYPE_INT, 1),
        ("fPos", pyads.PLCTYPE_LREAL, 1),
        ("bOk", pyads.PLCTYPE_BOOL, 1),
    )
    plc.write_structure_by_name(
        "GVL_Test.stStatus", {"nState": 3, "fPos": 0.125, "bOk": True}, layout
    )
    assert plc.read_structure_by_name("GVL_Test.stStatus", layout) == {
        "nState": 3,
        "fPos": 0.125,
        "bOk": True,
    }
    assert plc.read_by_name("GVL_Test.stStatus.fPos", pyads.PLCTYPE_LREAL) == 0.125


def test_memory_by_group_and_offset(plc: pyads.Connection) -> None:
    plc.write(0xF030, 0, -12345, pyads.PLCTYPE_DINT)
    assert plc.read_by_name("GVL_IO.nOutput", pyads.PLCTYPE_DINT) == -12345
    plc.write_by_name("GVL_IO.nInput", 77, pyads.PLCTYPE_DINT)
    assert plc.read(0xF020, 0, pyads.PLCTYPE_DINT) == 77
    with pytest.raises(pyads.ADSError) as err:
        plc.read(0x4040, 10_000, pyads.PLCTYPE_DINT)
    assert err.value.err_code in (0x703, 0x705)


def test_sum_read_and_write(served: CellService, plc: pyads.Connection) -> None:
    names = ["GVL_Test.fValue", "GVL_Test.nCounter", "GVL_Test.stStatus.nState", "GVL_Test.bFlag"]
    written = plc.write_list_by_name(
        {"GVL_Test.fValue": -2.5, "GVL_Test.stStatus.nState": 42, "GVL_Test.bFlag": True}
    )
    assert set(written.values()) == {"no error"}
    served.advance(3)
    assert plc.read_list_by_name(names) == {
        "GVL_Test.fValue": -2.5,
        "GVL_Test.nCounter": 3,
        "GVL_Test.stStatus.nState": 42,
        "GVL_Test.bFlag": True,
    }


def test_symbol_upload_has_the_real_names(plc: pyads.Connection) -> None:
    symbols = plc.get_all_symbols()
    assert [(s.name, s.symbol_type) for s in symbols] == [(s.name, s.type_name) for s in SYMBOLS]
    assert [(s.index_group, s.index_offset) for s in symbols] == [
        (s.index_group, s.index_offset) for s in SYMBOLS
    ]
    assert symbols[0].comment == "cycle counter"


def test_twincat_state_transitions(served: CellService, plc: pyads.Connection) -> None:
    system = connect(served, 10000)
    try:
        assert system.read_state()[0] == 5
        handle = plc.get_handle("GVL_Test.nCounter")
        system.write_control(AdsState.RECONFIG, 0, 0, pyads.PLCTYPE_INT)
        assert system.read_state()[0] == 15
        with pytest.raises(pyads.ADSError) as err:
            plc.read_state()
        assert err.value.err_code == AMS_PORT_NOT_FOUND
        # From CONFIG neither RUN nor STOP may be asked for: TwinCAT answers "invalid state"
        # (0x712, not "invalid parameter" 0x70B: the request is well-formed, the state wrong).
        for illegal in (AdsState.RUN, AdsState.STOP):
            with pytest.raises(pyads.ADSError) as err:
                system.write_control(illegal, 0, 0, pyads.PLCTYPE_INT)
            assert err.value.err_code == 0x712
        assert system.read_state()[0] == 15
        system.write_control(AdsState.RESET, 0, 0, pyads.PLCTYPE_INT)
        assert system.read_state()[0] == 5
        assert plc.read_state()[0] == 5
        # A restart invalidates the handles of the old PLC session.
        with pytest.raises(pyads.ADSError) as err:
            plc.read_by_name("", pyads.PLCTYPE_UDINT, handle=handle)
        assert err.value.err_code == ADS_SYMBOL_NOT_FOUND
    finally:
        system.close()


def test_plc_stop_halts_the_task(served: CellService, plc: pyads.Connection) -> None:
    plc.write_control(AdsState.STOP, 0, 0, pyads.PLCTYPE_INT)
    assert plc.read_state()[0] == 6
    served.advance(10)
    assert plc.read_by_name("GVL_Test.nCounter", pyads.PLCTYPE_UDINT) == 0
    plc.write_control(AdsState.RUN, 0, 0, pyads.PLCTYPE_INT)
    served.advance(10)
    assert plc.read_by_name("GVL_Test.nCounter", pyads.PLCTYPE_UDINT) == 10


def _subscribe(
    plc: pyads.Connection, name: str, mode: int, cycle_ms: float, delay_ms: float
) -> tuple[queue.Queue[tuple[int, int]], tuple[int, int]]:
    samples: queue.Queue[tuple[int, int]] = queue.Queue()

    @plc.notification(pyads.PLCTYPE_UDINT)  # type: ignore[misc]
    def on_sample(handle: int, _name: str, timestamp: datetime.datetime, value: int) -> None:
        STAMPS.append(timestamp)
        samples.put((handle, value))

    attr = pyads.NotificationAttrib(ctypes.sizeof(pyads.PLCTYPE_UDINT), mode, delay_ms, cycle_ms)
    handles = plc.add_device_notification(name, attr, on_sample)
    assert handles is not None
    return samples, handles


def _collect(
    samples: queue.Queue[tuple[int, int]], count: int, wait_s: float = NOTIFY_WAIT_S
) -> list[int]:
    """Up to ``count`` values, waiting at most ``wait_s`` in all."""
    out: list[int] = []
    deadline = time.monotonic() + wait_s
    while len(out) < count and time.monotonic() < deadline:
        with contextlib.suppress(queue.Empty):
            out.append(samples.get(timeout=0.1)[1])
    return out


def test_cyclic_notification_every_cycle(served: CellService, plc: pyads.Connection) -> None:
    samples, handles = _subscribe(plc, "GVL_Test.nCounter", pyads.ADSTRANS_SERVERCYCLE, 1, 5)
    try:
        served.advance(100)
        # The last samples wait for their 5 ms max delay (PLC time) before they are sent.
        values = _collect(samples, 100, wait_s=0.5)
        assert 90 <= len(values) < 100
        served.advance(5)
        values += _collect(samples, 100 - len(values))
        assert values[:100] == list(range(1, 101))
        # FILETIME stamps: wall-clock time (pyads decodes them), one cycle (1 ms) apart.
        stamps = STAMPS[-100:]
        now = datetime.datetime.now(datetime.UTC)
        assert abs((stamps[0] - now).total_seconds()) < 60
        steps = [(b - a).total_seconds() for a, b in itertools.pairwise(stamps)]
        # pyads rounds FILETIME (100 ns) to datetime's microseconds.
        assert all(abs(step - 0.001) <= 1.5e-6 for step in steps), steps
    finally:
        plc.del_device_notification(*handles)


def test_on_change_notification_only_on_change(served: CellService, plc: pyads.Connection) -> None:
    samples, handles = _subscribe(plc, "GVL_Test.aValues", pyads.ADSTRANS_SERVERONCHA, 0, 0)
    try:
        served.advance(1)
        assert _collect(samples, 1) == [0]  # the first sample always comes
        served.advance(20)
        plc.write_by_name("GVL_Test.aValues[0]", 9, pyads.PLCTYPE_INT)
        served.advance(20)
        plc.write_by_name("GVL_Test.aValues[1]", 1, pyads.PLCTYPE_INT)
        served.advance(20)
        # aValues[0..1] read as one UDINT (little endian): 9, then 9 + 1 * 65536
        assert _collect(samples, 3, wait_s=0.5) == [9, 9 + (1 << 16)]
    finally:
        plc.del_device_notification(*handles)


def test_notification_cycle_time_honoured(served: CellService, plc: pyads.Connection) -> None:
    samples, handles = _subscribe(plc, "GVL_Test.nCounter", pyads.ADSTRANS_SERVERCYCLE, 10, 0)
    try:
        served.advance(100)
        values = _collect(samples, 10)
        assert [b - a for a, b in itertools.pairwise(values)] == [10] * 9
    finally:
        plc.del_device_notification(*handles)


def test_reconnect_after_injected_drop(served: CellService) -> None:
    plc = connect(served)
    plc.set_timeout(DROP_TIMEOUT_MS)  # AdsLib only notices the drop when a request times out
    assert plc.read_state()[0] == 5
    served.server.drop_connections()
    time.sleep(0.2)
    with pytest.raises(pyads.ADSError):
        plc.read_state()
    plc.close()
    plc.open()
    try:
        assert plc.read_state()[0] == 5
        assert served.server.transport_stats.dropped_injected == 1
    finally:
        plc.close()


def test_answer_delay(served: CellService, plc: pyads.Connection) -> None:
    served.server.answer_delay_s = 0.2
    start = time.monotonic()
    plc.read_state()
    assert time.monotonic() - start >= 0.2
    served.server.answer_delay_s = 0.0


def test_two_clients_each_see_their_own_handles(served: CellService) -> None:
    first, second = connect(served), connect(served)
    try:
        h1 = first.get_handle("GVL_Test.fValue")
        h2 = second.get_handle("GVL_Test.fValue")
        assert h1 != h2
        second.write_by_name("", 8.0, pyads.PLCTYPE_LREAL, handle=h2)
        assert first.read_by_name("", pyads.PLCTYPE_LREAL, handle=h1) == 8.0
    finally:
        first.close()
        second.close()


def test_raw_struct_bytes_match_layout(plc: pyads.Connection) -> None:
    plc.write_by_name("GVL_Test.stStatus.nState", -2, pyads.PLCTYPE_INT)
    raw = plc.read(0x4040, 13, pyads.PLCTYPE_BYTE * 11)
    assert struct.unpack_from("<h", bytes(raw))[0] == -2


def test_ads_symbol_object(served: CellService, plc: pyads.Connection) -> None:
    symbol = plc.get_symbol("GVL_Test.fValue")
    assert (symbol.index_group, symbol.index_offset, symbol.symbol_type) == (0x4040, 4, "LREAL")
    symbol.write(0.75)
    assert symbol.read() == 0.75
    counter = plc.get_symbol("GVL_Test.nCounter")
    assert counter.comment == "cycle counter"
    counter.auto_update = True  # a notification keeps counter.value current
    try:
        served.advance(3)
        deadline = time.monotonic() + NOTIFY_WAIT_S
        while counter.value != 3 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert counter.value == 3
    finally:
        counter.auto_update = False
