"""ADS file-find of the system port (index group 133, SYSTEMSERVICE_FFILEFIND), as TwinCAT does it.

A client lists a directory one entry per ADS read/write:

- find first: index offset = the path root (1 generic, 2 boot project, 3 boot data, 4 boot path;
  ``root << 16`` is accepted too), write data = the pattern, NUL-terminated, e.g. ``Plc\\*``;
  read length 324. A last component with ``*``/``?`` lists the directory's matching entries
  (Windows rules: case-insensitive, ``*.*`` matches every name, ``.`` and ``..`` come first, as
  FindFirstFile returns them); without wildcards the answer is that entry itself;
- find next: index offset = the handle of the previous answer, no write data;
- the end: ADS error 0x70C (not found), which also releases the handle; a client stopping early
  closes it with SYSTEMSERVICE_CLOSEHANDLE (111, a write of the u32 handle).

Every answer is a ``TcFileFindData`` (324 bytes, little endian): u32 find handle, then
WIN32_FIND_DATA: u32 attributes (0x10 directory, 0x20 archive = a file), creation, last access
and last write FILETIMEs (u64 each), u32 size high, u32 size low, two reserved u32, the name
(260 bytes, NUL-terminated, Latin-1), the 8.3 name (14 bytes, empty here), u16 reserved. A
shorter read length gets the entry cut to it (308 bytes at least: the name must fit).
Touches only the sandbox directories it is handed.
"""

from __future__ import annotations

import fnmatch
import itertools
import struct
from dataclasses import dataclass, field
from pathlib import Path

from fakes.ads.constants import FILETIME_UNIX_EPOCH
from fakes.ads.transport import Connection

SYSTEMSERVICE_CLOSEHANDLE = 111
SYSTEMSERVICE_FFILEFIND = 133
FIND_ENTRY_BYTES = 324
MIN_FIND_READ_BYTES = 308  # handle + attributes + times + sizes + reserved + the name field
FILE_ATTRIBUTE_DIRECTORY = 0x10
FILE_ATTRIBUTE_ARCHIVE = 0x20
MAX_FIND_HANDLES = 256  # open searches over all clients
NAME_BYTES = 260
_HEAD = struct.Struct("<IIQQQIIII")  # handle, attributes, 3 FILETIMEs, size hi/lo, 2 reserved


def encode_entry(handle: int, path: Path, name: str) -> bytes:
    """The TcFileFindData of one directory entry."""
    st = path.stat()
    is_dir = path.is_dir()
    size = 0 if is_dir else st.st_size
    attributes = FILE_ATTRIBUTE_DIRECTORY if is_dir else FILE_ATTRIBUTE_ARCHIVE

    def filetime(t_ns: int) -> int:
        return t_ns // 100 + FILETIME_UNIX_EPOCH

    head = _HEAD.pack(
        handle,
        attributes,
        filetime(st.st_ctime_ns),
        filetime(st.st_atime_ns),
        filetime(st.st_mtime_ns),
        size >> 32,
        size & 0xFFFF_FFFF,
        0,
        0,
    )
    raw = name.encode("latin-1", errors="replace")[: NAME_BYTES - 1]
    tail = raw.ljust(NAME_BYTES, b"\0") + b"\0" * 14 + b"\0\0"
    entry = head + tail
    assert len(entry) == FIND_ENTRY_BYTES
    return entry


def has_wildcard(name: str) -> bool:
    return "*" in name or "?" in name


def matches(name: str, pattern: str) -> bool:
    """Windows FindFirstFile matching: case-insensitive; ``*.*`` is every name."""
    if pattern in ("*", "*.*"):
        return True
    return fnmatch.fnmatch(name.lower(), pattern.lower())


@dataclass
class _Search:
    conn: Connection
    entries: list[tuple[Path, str]] = field(default_factory=list)
    position: int = 0


class FileFinder:
    """Open searches (find handles) of the clients."""

    def __init__(self) -> None:
        self._searches: dict[int, _Search] = {}
        self._handles = itertools.count(1)

    def first(self, conn: Connection, target: Path) -> tuple[int, Path, str] | None:
        """Start a search for ``target`` (its last component may hold wildcards); returns
        (handle, path, name) of the first entry, or None when nothing matches."""
        pattern = target.name
        if has_wildcard(pattern):
            folder = target.parent
            if not folder.is_dir():
                return None
            listed = [(folder, "."), (folder.parent, "..")]
            listed += [(p, p.name) for p in sorted(folder.iterdir()) if matches(p.name, pattern)]
            entries = [(p, n) for p, n in listed if matches(n, pattern)]
        else:
            entries = [(target, target.name)] if target.exists() else []
        if not entries:
            return None
        if len(self._searches) >= MAX_FIND_HANDLES:
            raise OverflowError("too many open searches")
        handle = next(self._handles)
        self._searches[handle] = _Search(conn, entries, 1)
        path, name = entries[0]
        return handle, path, name

    def next(self, conn: Connection, handle: int) -> tuple[Path, str] | None:
        """The next entry of a search; None at its end (the handle is released). Raises
        KeyError for a handle this client does not hold."""
        search = self._searches.get(handle)
        if search is None or search.conn is not conn:
            raise KeyError(handle)
        while search.position < len(search.entries):
            path, name = search.entries[search.position]
            search.position += 1
            if name in (".", "..") or path.exists():  # removed since the listing: skip it
                return path, name
        del self._searches[handle]
        return None

    def close(self, conn: Connection, handle: int) -> bool:
        search = self._searches.get(handle)
        if search is None or search.conn is not conn:
            return False
        del self._searches[handle]
        return True

    def drop_connection(self, conn: Connection) -> None:
        for handle in [h for h, s in self._searches.items() if s.conn is conn]:
            del self._searches[handle]

    def close_all(self) -> None:
        self._searches.clear()

    def __len__(self) -> int:
        return len(self._searches)
