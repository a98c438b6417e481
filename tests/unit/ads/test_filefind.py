"""File-find of the file service: Beckhoff's TcFileFindData layout, Windows matching, handles."""

from __future__ import annotations

import struct
from pathlib import Path
from typing import cast

import pytest

from fakes.ads.filefind import FileFinder, encode_entry, matches
from fakes.ads.files import FileRefused, FileService
from fakes.ads.transport import Connection

# Numbers from Beckhoff's TwinCAT SDK (TcFileFindData) and the system service's index groups,
# written here rather than imported so a wrong constant in the code cannot hide.
FFILEFIND, CLOSEHANDLE = 133, 111
PATH_BOOTPRJ = 2
ENTRY_BYTES, NAME_AT, NAME_BYTES = 324, 48, 260


class Client:
    closed = False


def _conn() -> Connection:
    return cast(Connection, Client())


def test_an_entry_has_the_sdk_layout(tmp_path: Path) -> None:
    (tmp_path / "Port_851.app").write_bytes(b"x" * 70_000)
    raw = encode_entry(7, tmp_path / "Port_851.app", "Port_851.app")
    assert len(raw) == ENTRY_BYTES
    handle, attributes = struct.unpack_from("<II", raw, 0)
    created, accessed, written = struct.unpack_from("<QQQ", raw, 8)
    size_high, size_low = struct.unpack_from("<II", raw, 32)
    assert (handle, attributes & 0x10, size_high, size_low) == (7, 0, 0, 70_000)
    assert written > 116_444_736_000_000_000 and created > 0 and accessed > 0  # after 1970
    assert raw[NAME_AT : NAME_AT + NAME_BYTES].rstrip(b"\0") == b"Port_851.app"
    folder = encode_entry(8, tmp_path, "Plc")
    assert struct.unpack_from("<I", folder, 4)[0] & 0x10


def test_matching_follows_windows() -> None:
    assert matches("CurrentConfig", "*.*") and matches("a.APP", "*.app")
    assert matches("Port_851.crc", "Port_85?.*") and not matches("x.app", "*.crc")


def test_a_listing_through_the_service(tmp_path: Path) -> None:
    files, conn, other = FileService(tmp_path), _conn(), _conn()
    (tmp_path / "boot" / "Plc").mkdir(parents=True)
    (tmp_path / "boot" / "Plc" / "a.app").write_bytes(b"a")
    (tmp_path / "boot" / "Plc" / "b.crc").write_bytes(b"bb")

    def name(raw: bytes) -> str:
        return raw[NAME_AT : NAME_AT + NAME_BYTES].split(b"\0")[0].decode()

    first = files.handle(conn, FFILEFIND, PATH_BOOTPRJ, b"Plc\\*\0", ENTRY_BYTES)
    handle = struct.unpack_from("<I", first)[0]
    names = [name(first)]
    with pytest.raises(FileRefused) as err:
        files.handle(other, FFILEFIND, handle, b"", ENTRY_BYTES)  # not its search
    assert err.value.code == 0x70B
    while True:
        try:
            names.append(name(files.handle(conn, FFILEFIND, handle, b"", ENTRY_BYTES)))
        except FileRefused as end:
            assert end.code == 0x70C
            break
    assert names == [".", "..", "a.app", "b.crc"]
    assert len(files.finder) == 0  # the end released the handle
    with pytest.raises(FileRefused) as err:
        files.handle(conn, FFILEFIND, PATH_BOOTPRJ, b"Plc\\*\0", 100)  # the name would not fit
    assert err.value.code == 0x705
    raw = files.handle(conn, FFILEFIND, PATH_BOOTPRJ << 16, b"Plc/*.crc\0", ENTRY_BYTES)
    assert name(raw) == "b.crc"  # the root in the upper word is understood too
    files.handle(conn, CLOSEHANDLE, 0, struct.pack("<I", struct.unpack_from("<I", raw)[0]), 0)
    assert len(files.finder) == 0


def test_searches_are_bounded(tmp_path: Path) -> None:
    finder, conn = FileFinder(), _conn()
    (tmp_path / "f").write_bytes(b"")
    for _ in range(256):
        assert finder.first(conn, tmp_path / "f") is not None
    with pytest.raises(OverflowError):
        finder.first(conn, tmp_path / "f")
    finder.drop_connection(conn)
    assert len(finder) == 0
