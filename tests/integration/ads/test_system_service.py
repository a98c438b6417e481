"""System port 10000 with pyads: the ADS file service and the restart that reloads the program."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pyads
import pytest

from fakes.ads.constants import AdsState
from fakes.serve import CellService
from tests.integration.ads.conftest import DoubleTarget, connect, next_net_id

# Beckhoff's numbers (system service index groups; FB_FileOpen modes and path roots).
FOPEN, FCLOSE, FREAD, FWRITE, FDELETE = 120, 121, 122, 123, 131
FOPEN_READ, FOPEN_WRITE, FOPEN_BINARY, FOPEN_ENSURE_DIR = 0x01, 0x02, 0x10, 0x40
PATH_GENERIC, PATH_BOOTPRJ = 1, 2
NOT_FOUND, INVALID_ACCESS, INVALID_PARM = 0x70C, 0x704, 0x70B
RELOAD_WAIT_S = 5.0


@pytest.fixture
def system(served: CellService) -> Iterator[pyads.Connection]:
    conn = connect(served, 10000)
    yield conn
    conn.close()


def _open(system: pyads.Connection, name: str, flags: int, root: int = PATH_GENERIC) -> int:
    handle: int = system.read_write(
        FOPEN, (root << 16) | flags, pyads.PLCTYPE_UDINT, name, pyads.PLCTYPE_STRING
    )
    return handle


def _write(system: pyads.Connection, handle: int, data: bytes) -> None:
    system.read_write(FWRITE, handle, None, list(data), pyads.PLCTYPE_BYTE * len(data))


def _read(system: pyads.Connection, handle: int, size: int) -> bytes:
    raw = system.read_write(
        FREAD, handle, pyads.PLCTYPE_BYTE * size, None, None, check_length=False,
        return_ctypes=True,
    )  # fmt: skip
    return bytes(raw)


def _close(system: pyads.Connection, handle: int) -> None:
    system.read_write(FCLOSE, handle, None, None, None)


def test_upload_and_download_a_boot_file(served: CellService, system: pyads.Connection) -> None:
    payload = bytes(range(256)) * 40  # 10 kB, several chunks
    handle = _open(
        system, "C:\\TwinCAT\\3.1\\Boot\\Plc\\Port_851.app",
        FOPEN_WRITE | FOPEN_BINARY | FOPEN_ENSURE_DIR,
    )  # fmt: skip
    for start in range(0, len(payload), 4096):
        _write(system, handle, payload[start : start + 4096])
    _close(system, handle)
    stored = served.files_root / "generic" / "TwinCAT" / "3.1" / "Boot" / "Plc" / "Port_851.app"
    assert stored.read_bytes() == payload
    handle = _open(system, "C:/TwinCAT/3.1/Boot/Plc/Port_851.app", FOPEN_READ | FOPEN_BINARY)
    back = b""
    while chunk := _read(system, handle, 3000)[: len(payload) - len(back)]:
        back += chunk
    _close(system, handle)
    assert back == payload


def test_file_service_refusals(served: CellService, system: pyads.Connection) -> None:
    with pytest.raises(pyads.ADSError) as err:
        _open(system, "missing.txt", FOPEN_READ, PATH_BOOTPRJ)
    assert err.value.err_code == NOT_FOUND
    with pytest.raises(pyads.ADSError) as err:
        _open(system, "..\\..\\etc\\passwd", FOPEN_READ)
    assert err.value.err_code == INVALID_ACCESS
    handle = _open(system, "CurrentConfig.xml", FOPEN_WRITE | FOPEN_ENSURE_DIR, PATH_BOOTPRJ)
    with pytest.raises(pyads.ADSError) as err:
        _read(system, handle, 10)  # written, not readable
    assert err.value.err_code == INVALID_ACCESS
    _close(system, handle)
    with pytest.raises(pyads.ADSError) as err:
        _close(system, handle)
    assert err.value.err_code == INVALID_PARM
    assert (served.files_root / "boot" / "CurrentConfig.xml").is_file()
    system.read_write(FDELETE, PATH_BOOTPRJ << 16, None, "CurrentConfig.xml", pyads.PLCTYPE_STRING)
    assert not (served.files_root / "boot" / "CurrentConfig.xml").exists()


def test_restart_reloads_the_program(tmp_path: Path) -> None:
    loads: list[DoubleTarget] = []

    def reload() -> DoubleTarget:
        loads.append(DoubleTarget())
        return loads[-1]

    service = CellService(
        DoubleTarget(), net_id=next_net_id(), speed=None, files_root=tmp_path, reload=reload
    )
    with service:
        plc, system = connect(service), connect(service, 10000)
        try:
            service.advance(10)
            assert plc.read_by_name("GVL_Test.nCounter", pyads.PLCTYPE_UDINT) == 10
            version = plc.read(0xF008, 0, pyads.PLCTYPE_BYTE)
            system.write_control(AdsState.RECONFIG, 0, 0, pyads.PLCTYPE_INT)
            system.write_control(AdsState.RESET, 0, 0, pyads.PLCTYPE_INT)
            deadline = time.monotonic() + RELOAD_WAIT_S
            while system.read_state()[0] != 5 and time.monotonic() < deadline:
                time.sleep(0.01)
            assert system.read_state()[0] == 5
            assert len(loads) == 1 and service.target is loads[0]
            assert plc.read(0xF008, 0, pyads.PLCTYPE_BYTE) == (version + 1) & 0xFF
            # The new program starts from its initial values.
            assert plc.read_by_name("GVL_Test.nCounter", pyads.PLCTYPE_UDINT) == 0
            service.advance(3)
            assert plc.read_by_name("GVL_Test.nCounter", pyads.PLCTYPE_UDINT) == 3
            assert loads[0].cycles == 3
        finally:
            plc.close()
            system.close()


def test_a_program_that_does_not_load_is_refused_and_the_old_one_runs_on(tmp_path: Path) -> None:
    def reload() -> DoubleTarget:
        raise RuntimeError("MAIN.TcPOU:3: syntax error")

    old = DoubleTarget()
    service = CellService(old, net_id=next_net_id(), speed=None, files_root=tmp_path, reload=reload)
    with service:
        system, plc = connect(service, 10000), connect(service)
        try:
            service.advance(4)
            system.write_control(AdsState.RECONFIG, 0, 0, pyads.PLCTYPE_INT)
            system.write_control(AdsState.RESET, 0, 0, pyads.PLCTYPE_INT)
            deadline = time.monotonic() + RELOAD_WAIT_S
            while service.reload_error is None and time.monotonic() < deadline:
                time.sleep(0.01)
            assert system.read_state()[0] == 5
            assert service.stats()["reload_error"] == "MAIN.TcPOU:3: syntax error"
            assert service.target is old and service.reloads == 0
            report = tmp_path / "bootdata" / "softplc-load-error.txt"
            assert report.read_text() == "MAIN.TcPOU:3: syntax error\n"
            service.advance(2)  # the old program continues where it paused
            assert plc.read_by_name("GVL_Test.nCounter", pyads.PLCTYPE_UDINT) == 6
        finally:
            system.close()
            plc.close()


class CrashingTarget(DoubleTarget):
    """A program whose 5th cycle raises, as an array index out of bounds would."""

    def step(self, cycles: int = 1) -> None:
        super().step(cycles)
        if self.cycles == 5:
            from fakes.softplc.errors import PlcRuntimeError

            raise PlcRuntimeError("array index 11 outside [0..10]")


def test_plc_exception_stops_the_plc_not_the_service() -> None:
    service = CellService(CrashingTarget(), net_id=next_net_id(), speed=None)
    with service:
        plc = connect(service)
        try:
            service.advance(10)
            assert plc.read_state()[0] == 6
            assert plc.read_by_name("GVL_Test.nCounter", pyads.PLCTYPE_UDINT) == 5
            assert service.stats()["plc_error"] == "array index 11 outside [0..10]"
            plc.write_control(AdsState.RUN, 0, 0, pyads.PLCTYPE_INT)
            service.advance(2)
            assert plc.read_by_name("GVL_Test.nCounter", pyads.PLCTYPE_UDINT) == 7
        finally:
            plc.close()
