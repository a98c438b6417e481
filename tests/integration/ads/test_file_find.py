"""The file service's find, rename, directories and injected faults, driven by pyads alone.

pyads is a client nobody here wrote: it sends the requests as Beckhoff's own tools do (find
first with the path root as index offset and the pattern as write data, then the handle of the
previous answer until ADS error 0x70C), and this test decodes the answers by Beckhoff's
``TcFileFindData`` layout, written out here rather than imported from the fake.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from pathlib import Path

import pyads
import pytest

from fakes.serve import CellService
from tests.integration.ads.conftest import DoubleTarget, connect, next_net_id

FOPEN, FCLOSE, FWRITE, FRENAME, FFILEFIND, CLOSEHANDLE = 120, 121, 123, 132, 133, 111
MKDIR, RMDIR = 138, 139
FOPEN_WRITE, FOPEN_BINARY, FOPEN_ENSURE_DIR, FOPEN_OVERWRITE = 0x02, 0x10, 0x40, 0x100
PATH_BOOTPRJ = 2
NOT_FOUND, EXISTS, DEVICE_ERROR = 0x70C, 0x70F, 0x700
FIND_DATA_BYTES = 324  # u32 handle + WIN32_FIND_DATA (320 with its padding)
FILE_ATTRIBUTE_DIRECTORY = 0x10


@pytest.fixture
def served(tmp_path: Path) -> Iterator[CellService]:
    service = CellService(DoubleTarget(), net_id=next_net_id(), speed=None, files_root=tmp_path)
    with service:
        yield service


@pytest.fixture
def system(served: CellService) -> Iterator[pyads.Connection]:
    conn = connect(served, 10000)
    yield conn
    conn.close()


def _upload(system: pyads.Connection, name: str, data: bytes) -> None:
    flags = (PATH_BOOTPRJ << 16) | FOPEN_WRITE | FOPEN_BINARY | FOPEN_ENSURE_DIR
    handle = system.read_write(FOPEN, flags, pyads.PLCTYPE_UDINT, name, pyads.PLCTYPE_STRING)
    try:
        system.read_write(FWRITE, handle, None, list(data), pyads.PLCTYPE_BYTE * len(data))
    finally:
        system.read_write(FCLOSE, handle, None, None, None)


def _entry(raw: bytes) -> tuple[int, str, bool, int]:
    """(handle, name, is directory, size) of a TcFileFindData."""
    handle, attributes = struct.unpack_from("<II", raw, 0)
    size_high, size_low = struct.unpack_from("<II", raw, 32)
    name = raw[48 : 48 + 260].split(b"\0", 1)[0].decode("latin-1")
    return handle, name, bool(attributes & FILE_ATTRIBUTE_DIRECTORY), (size_high << 32) | size_low


def _find(system: pyads.Connection, offset: int, pattern: str | None) -> bytes:
    if pattern is None:  # find next
        raw = system.read_write(FFILEFIND, offset, pyads.PLCTYPE_BYTE * FIND_DATA_BYTES,
                                None, None, return_ctypes=True)  # fmt: skip
    else:
        raw = system.read_write(FFILEFIND, offset, pyads.PLCTYPE_BYTE * FIND_DATA_BYTES,
                                pattern, pyads.PLCTYPE_STRING, return_ctypes=True)  # fmt: skip
    return bytes(raw)


def _list(system: pyads.Connection, pattern: str) -> list[tuple[str, bool, int]]:
    handle, name, is_dir, size = _entry(_find(system, PATH_BOOTPRJ, pattern))
    out = [(name, is_dir, size)]
    while True:
        try:
            handle, name, is_dir, size = _entry(_find(system, handle, None))
        except pyads.ADSError as exc:
            assert exc.err_code == NOT_FOUND  # the end of the listing
            return out
        out.append((name, is_dir, size))


def test_find_lists_a_boot_folder_as_windows_does(system: pyads.Connection) -> None:
    _upload(system, "CurrentConfig.xml", b"<TcSmProject/>")
    _upload(system, "Plc\\Port_851.app", b"\x01" * 5000)
    _upload(system, "Plc\\Port_851.crc", b"\x02" * 4)
    assert _list(system, "*") == [
        (".", True, 0), ("..", True, 0), ("CurrentConfig.xml", False, 14), ("Plc", True, 0),
    ]  # fmt: skip
    assert _list(system, "Plc\\*.*")[2:] == [("Port_851.app", False, 5000),
                                             ("Port_851.crc", False, 4)]  # fmt: skip
    assert _list(system, "Plc/*.APP") == [("Port_851.app", False, 5000)]  # case-insensitive
    assert _list(system, "Plc") == [("Plc", True, 0)]  # no wildcard: the entry itself
    with pytest.raises(pyads.ADSError) as err:
        _find(system, PATH_BOOTPRJ, "Missing\\*")
    assert err.value.err_code == NOT_FOUND


def test_a_search_stopped_early_is_closed(served: CellService, system: pyads.Connection) -> None:
    _upload(system, "a.txt", b"a")
    handle = _entry(_find(system, PATH_BOOTPRJ, "*"))[0]
    assert served.server.files is not None and len(served.server.files.finder) == 1
    system.write(CLOSEHANDLE, 0, handle, pyads.PLCTYPE_UDINT)
    assert len(served.server.files.finder) == 0
    with pytest.raises(pyads.ADSError):
        _find(system, handle, None)  # no longer this client's search


def _rename(system: pyads.Connection, old: str, new: str, flags: int = 0) -> None:
    data = old.encode() + b"\0" + new.encode() + b"\0"
    system.read_write(FRENAME, (PATH_BOOTPRJ << 16) | flags, None, list(data),
                      pyads.PLCTYPE_BYTE * len(data))  # fmt: skip


def test_rename_replaces_only_when_asked(served: CellService, system: pyads.Connection) -> None:
    boot = served.files_root / "boot"
    _upload(system, "x.app", b"old")
    _upload(system, "x.app.new", b"new")
    with pytest.raises(pyads.ADSError) as err:
        _rename(system, "x.app.new", "x.app")
    assert err.value.err_code == EXISTS
    _rename(system, "x.app.new", "x.app", FOPEN_OVERWRITE)
    assert (boot / "x.app").read_bytes() == b"new" and not (boot / "x.app.new").exists()
    _rename(system, "x.app", "Sub\\y.app", FOPEN_ENSURE_DIR)
    assert (boot / "Sub" / "y.app").read_bytes() == b"new"
    with pytest.raises(pyads.ADSError) as err:
        _rename(system, "x.app", "z.app")
    assert err.value.err_code == NOT_FOUND


def test_directories(served: CellService, system: pyads.Connection) -> None:
    boot = served.files_root / "boot"
    boot.mkdir()  # a target always has its boot folder
    system.read_write(MKDIR, PATH_BOOTPRJ, None, "Plc", pyads.PLCTYPE_STRING)
    assert (boot / "Plc").is_dir()
    with pytest.raises(pyads.ADSError) as err:
        system.read_write(MKDIR, PATH_BOOTPRJ, None, "Plc", pyads.PLCTYPE_STRING)
    assert err.value.err_code == EXISTS
    _upload(system, "Plc\\a.bin", b"a")
    with pytest.raises(pyads.ADSError):
        system.read_write(RMDIR, PATH_BOOTPRJ, None, "Plc", pyads.PLCTYPE_STRING)  # not empty
    (boot / "Plc" / "a.bin").unlink()
    system.read_write(RMDIR, PATH_BOOTPRJ, None, "Plc", pyads.PLCTYPE_STRING)
    assert not (boot / "Plc").exists()


def test_an_injected_write_fault_fails_one_request(
    served: CellService, system: pyads.Connection
) -> None:
    assert served.server.files is not None
    served.server.files.fail_after("write", 1)
    flags = (PATH_BOOTPRJ << 16) | FOPEN_WRITE | FOPEN_BINARY | FOPEN_ENSURE_DIR
    handle = system.read_write(FOPEN, flags, pyads.PLCTYPE_UDINT, "f.bin", pyads.PLCTYPE_STRING)
    system.read_write(FWRITE, handle, None, [1, 2], pyads.PLCTYPE_BYTE * 2)
    with pytest.raises(pyads.ADSError) as err:
        system.read_write(FWRITE, handle, None, [3, 4], pyads.PLCTYPE_BYTE * 2)
    assert err.value.err_code == DEVICE_ERROR
    system.read_write(FWRITE, handle, None, [5], pyads.PLCTYPE_BYTE * 1)  # works again
    system.read_write(FCLOSE, handle, None, None, None)
    assert (served.files_root / "boot" / "f.bin").read_bytes() == b"\x01\x02\x05"
