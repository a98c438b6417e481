"""The ADS file service of the system port (AMS port 10000), kept inside a sandbox directory.

TwinCAT's system service lets ADS clients open, read, write, close and delete files on the
target; deploy tools upload the boot project this way. Requests (TwinCAT's SYSTEMSERVICE_* index
groups, all ADS read/write on port 10000; FCLOSE is also accepted as a plain write)::

    120 FOPEN    io = (path root << 16) | open flags   write: file name   read: u32 file handle
    121 FCLOSE   io = file handle
    122 FREAD    io = file handle   read length = chunk  read: up to that many bytes (none at EOF)
    123 FWRITE   io = file handle   write: the bytes
    131 FDELETE  io = (path root << 16)                write: file name
    132 FRENAME  io = (path root << 16) | flags        write: old name NUL new name NUL
    133 FFILEFIND   (directory listing, see ``fakes.ads.filefind``); 111 closes a search
    138 MKDIR    io = path root                        write: directory name
    139 RMDIR    io = path root                        write: directory name (must be empty)

Open flags: READ 0x1, WRITE 0x2 (create/truncate), APPEND 0x4, PLUS 0x8 (read and write),
BINARY 0x10, TEXT 0x20, ENSURE_DIR 0x40 (create missing directories). Path roots: 1 generic (an
absolute Windows path such as ``C:\\TwinCAT\\3.1\\Boot\\x.app``; the drive letter is dropped),
2 boot project and 4 boot path (the TwinCAT boot directory), 3 boot data. Everything lands under
``root/<generic|boot|bootdata>/``; a name that would leave the sandbox is refused (0x704).

FRENAME replaces an existing file only with the OVERWRITE flag (0x100), else 0x70F (exists); it
creates the new name's directory with ENSURE_DIR. Codes: a missing file or directory answers
0x70C (not found, as TwinCAT's file functions report it); a file handle this client does not
hold, or an unknown flag combination, 0x70B; a read on a write-only file or a write on a
read-only one 0x704; RMDIR of a directory that is not empty 0x704.

Fault injection (tests, ``python -m fakes inject fail-write N`` / ``fail-rename N``):
``fail_after(op, n)`` lets ``n`` more FWRITE (or FRENAME) requests succeed and refuses the next
one with 0x700 (device error), as a full or failing disk would; it then works again.
"""

from __future__ import annotations

import itertools
import struct
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import IO

from fakes.ads.constants import (
    ADSERR_DEVICE_ERROR,
    ADSERR_DEVICE_INVALIDACCESS,
    ADSERR_DEVICE_INVALIDGRP,
    ADSERR_DEVICE_INVALIDPARM,
    ADSERR_DEVICE_INVALIDSIZE,
    ADSERR_DEVICE_NOMEMORY,
)
from fakes.ads.filefind import (
    FIND_ENTRY_BYTES,
    MIN_FIND_READ_BYTES,
    SYSTEMSERVICE_CLOSEHANDLE,
    SYSTEMSERVICE_FFILEFIND,
    FileFinder,
    encode_entry,
)
from fakes.ads.transport import Connection

SYSTEMSERVICE_FOPEN = 120
SYSTEMSERVICE_FCLOSE = 121
SYSTEMSERVICE_FREAD = 122
SYSTEMSERVICE_FWRITE = 123
SYSTEMSERVICE_FDELETE = 131
SYSTEMSERVICE_FRENAME = 132
SYSTEMSERVICE_MKDIR = 138
SYSTEMSERVICE_RMDIR = 139
FILE_GROUPS = frozenset(
    {
        SYSTEMSERVICE_CLOSEHANDLE,
        SYSTEMSERVICE_FOPEN,
        SYSTEMSERVICE_FCLOSE,
        SYSTEMSERVICE_FREAD,
        SYSTEMSERVICE_FWRITE,
        SYSTEMSERVICE_FDELETE,
        SYSTEMSERVICE_FRENAME,
        SYSTEMSERVICE_FFILEFIND,
        SYSTEMSERVICE_MKDIR,
        SYSTEMSERVICE_RMDIR,
    }
)
ADSERR_DEVICE_NOTFOUND = 0x70C
ADSERR_DEVICE_EXISTS = 0x70F

FOPEN_READ = 0x01
FOPEN_WRITE = 0x02
FOPEN_APPEND = 0x04
FOPEN_PLUS = 0x08
FOPEN_BINARY = 0x10
FOPEN_TEXT = 0x20
FOPEN_ENSURE_DIR = 0x40
FOPEN_OVERWRITE = 0x100
PATH_GENERIC = 1
PATH_BOOTPRJ = 2
PATH_BOOTDATA = 3
PATH_BOOTPATH = 4
_ROOT_DIRS = {0: "generic", PATH_GENERIC: "generic", PATH_BOOTPRJ: "boot",
              PATH_BOOTDATA: "bootdata", PATH_BOOTPATH: "boot"}  # fmt: skip
MAX_FILE_BYTES = 256 * 1024 * 1024  # bound on what one client may make the fake store
MAX_CHUNK_BYTES = 1024 * 1024  # one FREAD answers at most this much


class FileRefused(Exception):
    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = code


@dataclass
class _Open:
    conn: Connection
    file: IO[bytes]
    readable: bool
    writable: bool


class FileService:
    """File access for ADS clients, confined to ``root``."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self._files: dict[int, _Open] = {}
        self._handles = itertools.count(1)
        self.finder = FileFinder()
        self._fail_after: dict[int, int] = {}  # index group -> requests left before a failure

    def fail_after(self, op: str, count: int) -> None:
        """Let ``count`` more ``op`` ("write" or "rename") requests succeed, refuse the next."""
        groups = {"write": SYSTEMSERVICE_FWRITE, "rename": SYSTEMSERVICE_FRENAME}
        if op not in groups or count < 0:
            raise ValueError(f"fail_after: op must be write or rename and count >= 0, got {op!r}")
        self._fail_after[groups[op]] = count

    def _injected_fault(self, group: int) -> bool:
        left = self._fail_after.get(group)
        if left is None:
            return False
        if left > 0:
            self._fail_after[group] = left - 1
            return False
        del self._fail_after[group]
        return True

    def resolve(self, path_root: int, name: str) -> Path:
        """The sandbox path of a client's file name (raises FileRefused)."""
        sub = _ROOT_DIRS.get(path_root)
        if sub is None:
            raise FileRefused(ADSERR_DEVICE_INVALIDPARM)
        text = name.replace("\\", "/")
        if len(text) >= 2 and text[1] == ":":
            text = text[2:]  # drop the drive letter of a Windows path
        parts = [p for p in PurePosixPath(text).parts if p not in ("/", ".", "")]
        if not parts or ".." in parts:
            raise FileRefused(ADSERR_DEVICE_INVALIDACCESS)
        return self.root.joinpath(sub, *parts)

    def handle(
        self, conn: Connection, group: int, offset: int, data: bytes, read_length: int
    ) -> bytes:
        """One file request; returns the read data (raises FileRefused with the ADS code)."""
        if self._injected_fault(group):
            raise FileRefused(ADSERR_DEVICE_ERROR)
        if group == SYSTEMSERVICE_FOPEN:
            return struct.pack("<I", self._open(conn, offset, _name(data)))
        if group == SYSTEMSERVICE_FDELETE:
            path = self.resolve(offset >> 16, _name(data))
            if not path.is_file():
                raise FileRefused(ADSERR_DEVICE_NOTFOUND)
            path.unlink()
            return b""
        if group == SYSTEMSERVICE_FRENAME:
            self._rename(offset, data)
            return b""
        if group in (SYSTEMSERVICE_MKDIR, SYSTEMSERVICE_RMDIR):
            self._directory(group, _root_of(offset), _name(data))
            return b""
        if group == SYSTEMSERVICE_FFILEFIND:
            return self._find(conn, offset, data, read_length)
        if group == SYSTEMSERVICE_CLOSEHANDLE:
            handle = struct.unpack_from("<I", data)[0] if len(data) >= 4 else offset
            if not self.finder.close(conn, handle):
                raise FileRefused(ADSERR_DEVICE_INVALIDPARM)
            return b""
        entry = self._files.get(offset)
        if entry is None or entry.conn is not conn:
            raise FileRefused(ADSERR_DEVICE_INVALIDPARM)
        if group == SYSTEMSERVICE_FCLOSE:
            del self._files[offset]
            entry.file.close()
            return b""
        if group == SYSTEMSERVICE_FREAD:
            if not entry.readable:
                raise FileRefused(ADSERR_DEVICE_INVALIDACCESS)
            return entry.file.read(min(read_length, MAX_CHUNK_BYTES))
        if group == SYSTEMSERVICE_FWRITE:
            if not entry.writable:
                raise FileRefused(ADSERR_DEVICE_INVALIDACCESS)
            if entry.file.tell() + len(data) > MAX_FILE_BYTES:
                raise FileRefused(ADSERR_DEVICE_INVALIDSIZE)
            entry.file.write(data)
            return b""
        raise FileRefused(ADSERR_DEVICE_INVALIDGRP)

    def drop_connection(self, conn: Connection) -> None:
        """Close the files a disconnected client left open."""
        for handle in [h for h, e in self._files.items() if e.conn is conn]:
            self._files.pop(handle).file.close()
        self.finder.drop_connection(conn)

    def close_all(self) -> None:
        for entry in self._files.values():
            entry.file.close()
        self._files.clear()
        self.finder.close_all()

    def _rename(self, offset: int, data: bytes) -> None:
        parts = data.split(b"\0")
        if len(parts) < 2 or not parts[0] or not parts[1]:
            raise FileRefused(ADSERR_DEVICE_INVALIDPARM)
        flags, path_root = offset & 0xFFFF, offset >> 16
        old = self.resolve(path_root, parts[0].decode("latin-1"))
        new = self.resolve(path_root, parts[1].decode("latin-1"))
        if not old.exists():
            raise FileRefused(ADSERR_DEVICE_NOTFOUND)
        if new.exists() and (not flags & FOPEN_OVERWRITE or new.is_dir()):
            raise FileRefused(ADSERR_DEVICE_EXISTS)
        if flags & FOPEN_ENSURE_DIR:
            new.parent.mkdir(parents=True, exist_ok=True)
        if not new.parent.is_dir():
            raise FileRefused(ADSERR_DEVICE_NOTFOUND)
        old.replace(new)  # atomic on one file system, as the deploy's rename step relies on

    def _directory(self, group: int, path_root: int, name: str) -> None:
        path = self.resolve(path_root, name)
        try:
            if group == SYSTEMSERVICE_MKDIR:
                path.mkdir()
            else:
                path.rmdir()
        except FileExistsError as exc:
            raise FileRefused(ADSERR_DEVICE_EXISTS) from exc
        except FileNotFoundError as exc:
            raise FileRefused(ADSERR_DEVICE_NOTFOUND) from exc
        except OSError as exc:  # not empty, or not a directory
            raise FileRefused(ADSERR_DEVICE_INVALIDACCESS) from exc

    def _find(self, conn: Connection, offset: int, data: bytes, read_length: int) -> bytes:
        if read_length < MIN_FIND_READ_BYTES:
            raise FileRefused(ADSERR_DEVICE_INVALIDSIZE)
        if data.split(b"\0", 1)[0]:  # find first: the offset is the path root
            target = self.resolve(_root_of(offset), _name(data))
            try:
                found = self.finder.first(conn, target)
            except OverflowError as exc:
                raise FileRefused(ADSERR_DEVICE_NOMEMORY) from exc
            if found is None:
                raise FileRefused(ADSERR_DEVICE_NOTFOUND)
            handle, path, name = found
        else:  # find next: the offset is the handle
            handle = offset
            try:
                step = self.finder.next(conn, handle)
            except KeyError as exc:
                raise FileRefused(ADSERR_DEVICE_INVALIDPARM) from exc
            if step is None:
                raise FileRefused(ADSERR_DEVICE_NOTFOUND)
            path, name = step
        return encode_entry(handle, path, name)[: min(read_length, FIND_ENTRY_BYTES)]

    def _open(self, conn: Connection, offset: int, name: str) -> int:
        flags, path_root = offset & 0xFFFF, offset >> 16
        path = self.resolve(path_root, name)
        plus = bool(flags & FOPEN_PLUS)
        if flags & FOPEN_WRITE:
            mode, readable, writable = ("w+b" if plus else "wb"), plus, True
        elif flags & FOPEN_APPEND:
            mode, readable, writable = ("a+b" if plus else "ab"), plus, True
        elif flags & FOPEN_READ:
            mode, readable, writable = ("r+b" if plus else "rb"), True, plus
        else:
            raise FileRefused(ADSERR_DEVICE_INVALIDPARM)
        if flags & FOPEN_ENSURE_DIR and writable:
            path.parent.mkdir(parents=True, exist_ok=True)
        try:
            file: IO[bytes] = path.open(mode)
        except FileNotFoundError as exc:
            raise FileRefused(ADSERR_DEVICE_NOTFOUND) from exc
        except (IsADirectoryError, PermissionError) as exc:
            raise FileRefused(ADSERR_DEVICE_INVALIDACCESS) from exc
        handle = next(self._handles)
        self._files[handle] = _Open(conn, file, readable, writable)
        return handle


def _root_of(offset: int) -> int:
    """The path root of a find-first, MKDIR or RMDIR: the offset itself (as Beckhoff's clients
    send it), or its upper word."""
    return offset >> 16 if offset > 0xFFFF else offset


def _name(data: bytes) -> str:
    return data.split(b"\0", 1)[0].decode("latin-1")
