"""The file service's sandbox: path mapping, open modes, handles per client."""

from __future__ import annotations

import struct
from pathlib import Path
from typing import cast

import pytest

from fakes.ads.files import FileRefused, FileService
from fakes.ads.transport import Connection

# Numbers from Beckhoff's TwinCAT docs (Tc2_System, FB_FileOpen; ADS index groups of the system
# service), written here rather than imported so a wrong constant in the code cannot hide.
SYSTEMSERVICE_FOPEN, SYSTEMSERVICE_FCLOSE, SYSTEMSERVICE_FREAD, SYSTEMSERVICE_FWRITE = (
    120, 121, 122, 123,
)  # fmt: skip
FOPEN_READ, FOPEN_WRITE, FOPEN_APPEND, FOPEN_PLUS = 0x01, 0x02, 0x04, 0x08
FOPEN_ENSURE_DIR = 0x40
PATH_GENERIC, PATH_BOOTPRJ, PATH_BOOTDATA = 1, 2, 3


class Client:
    closed = False


def _conn() -> Connection:
    return cast(Connection, Client())


def test_paths_map_into_the_sandbox(tmp_path: Path) -> None:
    files = FileService(tmp_path)
    assert files.resolve(PATH_GENERIC, "C:\\TwinCAT\\Boot\\x.app") == (
        tmp_path / "generic" / "TwinCAT" / "Boot" / "x.app"
    )
    assert files.resolve(PATH_BOOTPRJ, "Port_851.app") == tmp_path / "boot" / "Port_851.app"
    assert files.resolve(PATH_BOOTDATA, "/a/./b") == tmp_path / "bootdata" / "a" / "b"
    for bad in ("..\\x", "a/../../x", "", "C:\\"):
        with pytest.raises(FileRefused) as err:
            files.resolve(PATH_GENERIC, bad)
        assert err.value.code == 0x704
    with pytest.raises(FileRefused) as err:
        files.resolve(99, "x")
    assert err.value.code == 0x70B


def _open(files: FileService, conn: Connection, flags: int, name: bytes = b"f.bin\0") -> int:
    raw = files.handle(conn, SYSTEMSERVICE_FOPEN, (PATH_BOOTPRJ << 16) | flags, name, 4)
    handle: int = struct.unpack("<I", raw)[0]
    return handle


def test_modes_and_handles(tmp_path: Path) -> None:
    files, conn, other = FileService(tmp_path), _conn(), _conn()
    with pytest.raises(FileRefused) as err:
        _open(files, conn, FOPEN_WRITE)  # boot/ does not exist yet
    assert err.value.code == 0x70C
    handle = _open(files, conn, FOPEN_WRITE | FOPEN_ENSURE_DIR)
    files.handle(conn, SYSTEMSERVICE_FWRITE, handle, b"abc", 0)
    with pytest.raises(FileRefused):
        files.handle(other, SYSTEMSERVICE_FWRITE, handle, b"x", 0)  # not its handle
    files.handle(conn, SYSTEMSERVICE_FCLOSE, handle, b"", 0)
    handle = _open(files, conn, FOPEN_APPEND)
    files.handle(conn, SYSTEMSERVICE_FWRITE, handle, b"def", 0)
    files.drop_connection(conn)  # a vanished client's files are closed
    handle = _open(files, conn, FOPEN_READ | FOPEN_PLUS)
    assert files.handle(conn, SYSTEMSERVICE_FREAD, handle, b"", 4) == b"abcd"
    assert files.handle(conn, SYSTEMSERVICE_FREAD, handle, b"", 100) == b"ef"
    assert files.handle(conn, SYSTEMSERVICE_FREAD, handle, b"", 100) == b""
    with pytest.raises(FileRefused) as err:
        _open(files, conn, 0)  # neither read, write nor append
    assert err.value.code == 0x70B
    files.close_all()
