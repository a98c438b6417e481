"""What TwinCAT 3 offers and clients rely on: state and symbol-version notifications, partial
writes by handle (pyads against the double image and against the soft PLC fixture)."""

from __future__ import annotations

import contextlib
import ctypes
import queue
import struct
import time
from pathlib import Path

import pyads

from fakes.ads.constants import AdsState
from fakes.serve import CellService, RuntimeTarget
from fakes.softplc.runtime import load_project
from tests.integration.ads.conftest import connect, next_net_id

FIXTURE = Path(__file__).parent / "plc_fixture" / "AdsFixture.plcproj"
WAIT_S = 10.0
DEVICE_DATA, SYMBOL_VERSION = 0xF100, 0xF008  # index groups (Beckhoff "ADS-Index Groups")


def _subscribe_raw(
    plc: pyads.Connection, group: int, size: int
) -> tuple[queue.Queue[bytes], tuple[int, int]]:
    got: queue.Queue[bytes] = queue.Queue()

    def on_note(notification: object, _name: str) -> None:
        _, _, raw = plc.parse_notification(notification, ctypes.c_ubyte * size)
        got.put(bytes(raw))

    attr = pyads.NotificationAttrib(size, pyads.ADSTRANS_SERVERONCHA, 0, 0)
    handles = plc.add_device_notification((group, 0), attr, on_note)
    assert handles is not None
    return got, handles


def _next(got: queue.Queue[bytes], service: CellService) -> bytes:
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        service.advance(1)  # stepped clock: notifications are sampled at cycle boundaries
        with contextlib.suppress(queue.Empty):
            return got.get(timeout=0.02)
    raise AssertionError("no notification arrived")


def test_device_state_and_symbol_version_notifications(served: CellService) -> None:
    plc = connect(served)
    try:
        states, state_handles = _subscribe_raw(plc, DEVICE_DATA, 4)
        versions, version_handles = _subscribe_raw(plc, SYMBOL_VERSION, 1)
        # The first sample always comes: ADS state RUN (5), device state 0.
        assert struct.unpack("<HH", _next(states, served)) == (5, 0)
        assert _next(versions, served) == bytes((plc.read(SYMBOL_VERSION, 0, pyads.PLCTYPE_BYTE),))
        plc.write_control(AdsState.STOP, 0, 0, pyads.PLCTYPE_INT)
        assert struct.unpack("<HH", _next(states, served)) == (6, 0)
        plc.write_control(AdsState.RUN, 0, 0, pyads.PLCTYPE_INT)
        assert struct.unpack("<HH", _next(states, served)) == (5, 0)
        plc.del_device_notification(*state_handles)
        plc.del_device_notification(*version_handles)
    finally:
        plc.close()


def test_partial_write_by_handle_changes_only_the_bytes_written() -> None:
    service = CellService(RuntimeTarget(load_project(FIXTURE)), net_id=next_net_id(), speed=None)
    with service:
        plc = connect(service)
        try:
            plc.write_by_name("GVL_Fx.fInput", 1.0)  # bytes 00 00 00 00 00 00 f0 3f
            handle = plc.get_handle("GVL_Fx.fInput")
            plc.write_by_name("", 0x11223344, pyads.PLCTYPE_UDINT, handle=handle)  # 4 of 8 bytes
            raw = plc.read_by_name("", ctypes.c_ubyte * 8, handle=handle)
            assert bytes(raw) == bytes.fromhex("443322110000f03f")
            plc.release_handle(handle)
        finally:
            plc.close()
