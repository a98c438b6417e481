"""Symbol handles of the fake PLC port (index groups 0xF003 get, 0xF005 use, 0xF006 release).

Pure bookkeeping, no I/O. A handle belongs to the connection that made it: for any other
connection it does not exist (ADS 0x710, symbol not found), as on TwinCAT. Handles are bounded
per connection and in total (beyond: 0x70A, no memory); a connection's handles go when it
closes, all of them when the PLC program is reloaded.

A connection with a native side (``Connection.link``, see ``fakes.ads.native``) learns every
change to its handles at once, so that it answers reads by handle as this table would.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

from fakes.ads.constants import ADSERR_DEVICE_NOMEMORY, ADSERR_DEVICE_SYMBOLNOTFOUND
from fakes.ads.transport import Connection
from fakes.softplc.tables import Symbol

MAX_HANDLES_PER_CONNECTION = 4096
MAX_HANDLES_TOTAL = 32768
FIRST_HANDLE = 0x0300_0001  # TwinCAT's handles are large numbers too; 0 is never one


class HandleRefused(Exception):
    """A handle request refused with an ADS code."""

    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = code


@dataclass
class HandleEntry:
    symbol: Symbol
    conn: Connection
    read: Callable[[], bytes]  # the symbol's bytes (a reader planned once, at creation)


class HandleTable:
    def __init__(self) -> None:
        self._entries: dict[int, HandleEntry] = {}
        self._per_conn: dict[int, int] = {}
        self._next = itertools.count(FIRST_HANDLE)

    def count(self, conn: Connection | None = None) -> int:
        """Handles held by ``conn`` (by every connection when None)."""
        return len(self._entries) if conn is None else self._per_conn.get(conn.id, 0)

    def new(self, conn: Connection, symbol: Symbol, read: Callable[[], bytes]) -> int:
        held = self._per_conn.get(conn.id, 0)
        if held >= MAX_HANDLES_PER_CONNECTION or len(self._entries) >= MAX_HANDLES_TOTAL:
            raise HandleRefused(ADSERR_DEVICE_NOMEMORY)
        handle = next(self._next)
        self._entries[handle] = HandleEntry(symbol, conn, read)
        self._per_conn[conn.id] = held + 1
        link = getattr(conn, "link", None)
        if link is not None:
            link.add_handle(handle, symbol.index_group, symbol.index_offset, symbol.size)
        return handle

    def get(self, conn: Connection | None, handle: int) -> HandleEntry:
        """The entry of ``handle`` if ``conn`` made it."""
        entry = self._entries.get(handle)
        if entry is None or entry.conn is not conn:
            raise HandleRefused(ADSERR_DEVICE_SYMBOLNOTFOUND)
        return entry

    def release(self, conn: Connection, handle: int) -> None:
        self.get(conn, handle)
        del self._entries[handle]
        link = getattr(conn, "link", None)
        if link is not None:
            link.remove_handle(handle)
        left = self._per_conn.get(conn.id, 1) - 1
        if left:
            self._per_conn[conn.id] = left
        else:
            self._per_conn.pop(conn.id, None)

    def drop_connection(self, conn: Connection) -> None:
        for handle in [h for h, e in self._entries.items() if e.conn is conn]:
            del self._entries[handle]
        self._per_conn.pop(conn.id, None)
        _clear_link(conn)

    def clear(self) -> None:
        for conn in {id(e.conn): e.conn for e in self._entries.values()}.values():
            _clear_link(conn)
        self._entries.clear()
        self._per_conn.clear()


def _clear_link(conn: Connection) -> None:
    link = getattr(conn, "link", None)
    if link is not None:
        link.clear_handles()
