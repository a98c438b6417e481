"""AMS port 851 of the fake target: the PLC runtime's ADS services over a ``PlcImage``.

Memory by index group and offset (0x4040 internal, 0xF020 inputs, 0xF030 outputs), symbolic
access (handles, value by name, symbol info, symbol version, symbol and data-type upload), sum
commands and device notifications. Every refusal is the ADS code TwinCAT answers with; the image
raises ``ImageError`` carrying it. The server calls ``handle`` with the runtime lock held, so a
request never sees a half-executed cycle.

Bounds: a sum command has at most 500 sub-requests (0x70B beyond) and an answer at most
``MAX_RESPONSE_BYTES`` (0x705); a sum read's size is known from its sub-lengths and checked
before any read (``fakes.ads.plc_sums``). Handles (``fakes.ads.handles``) and notifications are
capped (0x70A).
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass

from fakes.ads import entries
from fakes.ads.codec import (
    AddNotificationRequest,
    AmsHeader,
    DeleteNotificationRequest,
    PayloadError,
    ReadRequest,
    ReadWriteRequest,
    Request,
    WriteControlRequest,
    WriteRequest,
    encode_add_notification,
    encode_data_response,
    encode_device_info,
    encode_error,
    encode_result,
    encode_state,
)
from fakes.ads.constants import (
    ADSERR_DEVICE_INVALIDDATA,
    ADSERR_DEVICE_INVALIDGRP,
    ADSERR_DEVICE_INVALIDOFFSET,
    ADSERR_DEVICE_INVALIDPARM,
    ADSERR_DEVICE_INVALIDSIZE,
    ADSERR_DEVICE_SRVNOTSUPP,
    ADSERR_DEVICE_SYMBOLNOTFOUND,
    ADSIGRP_DEVICE_DATA,
    ADSIGRP_SYM_DT_INFOBYNAMEEX,
    ADSIGRP_SYM_DT_UPLOAD,
    ADSIGRP_SYM_HNDBYNAME,
    ADSIGRP_SYM_INFOBYNAMEEX,
    ADSIGRP_SYM_RELEASEHND,
    ADSIGRP_SYM_UPLOAD,
    ADSIGRP_SYM_UPLOADINFO,
    ADSIGRP_SYM_UPLOADINFO2,
    ADSIGRP_SYM_VALBYHND,
    ADSIGRP_SYM_VALBYNAME,
    ADSIGRP_SYM_VERSION,
    AdsState,
    Command,
)
from fakes.ads.handles import HandleEntry, HandleRefused, HandleTable
from fakes.ads.native import HotRanges
from fakes.ads.notifications import NotificationManager, Source
from fakes.ads.plc_sums import MEMORY_GROUPS, SUM_GROUPS, Refused, SumCommands
from fakes.ads.transport import Connection
from fakes.softplc.tables import (
    ImageError,
    PlcImage,
    Symbol,
)

READ_ONLY_GROUPS = frozenset(
    {
        ADSIGRP_SYM_VERSION,
        ADSIGRP_SYM_UPLOAD,
        ADSIGRP_SYM_UPLOADINFO,
        ADSIGRP_SYM_UPLOADINFO2,
        ADSIGRP_SYM_DT_UPLOAD,
        ADSIGRP_DEVICE_DATA,
    }
)
PLC_DEVICE_NAME = "Plc30 App"
MAX_CACHED_READERS = 4096
TWINCAT_VERSION = (3, 1, 4024)

_U32 = struct.Struct("<I")
_SUM_ITEM = struct.Struct("<III")


def _name(data: bytes) -> str:
    """A symbol name from request data: pyads sends a trailing NUL, other clients do not."""
    return data.split(b"\0", 1)[0].decode("latin-1").strip()


@dataclass
class _Tables:
    version: int
    symbols: bytes
    n_symbols: int
    datatypes: bytes
    n_datatypes: int


class PlcPort:
    """Services of AMS port 851. ``state`` is the PLC application's RUN/STOP."""

    def __init__(self, image: PlcImage, server_net_id: bytes, port: int) -> None:
        self.port = port
        self.image = image
        self.state = AdsState.RUN
        self.notifications = NotificationManager(server_net_id, port, self._resolve)
        self._handles = HandleTable()
        self._tables: _Tables | None = None
        self._loads = 0
        self._resolving_conn: Connection | None = None
        # Readers planned once per (group, offset, length) that clients read again and again.
        self._readers: dict[tuple[int, int, int], Callable[[], bytes]] = {}
        self._sums = SumCommands(self)
        self.hot: HotRanges | None = None  # the native front end's ranges (fakes.ads.native)

    def load(self, image: PlcImage) -> None:
        """Serve a new image (a reloaded program): all handles and notifications become invalid."""
        self.image = image
        self._readers.clear()
        self._sums.clear()
        self.reset_clients()
        self._tables = None
        self._loads += 1
        if self.hot is not None:
            self.hot.reset()

    @property
    def symbol_version(self) -> int:
        """The u8 clients compare (0xF008); it changes on every load, even of the same program."""
        return (self.image.symbol_version + self._loads) & 0xFF

    def reset_clients(self) -> None:
        self._handles.clear()
        self.notifications.clear()

    def drop_connection(self, conn: Connection) -> None:
        self._handles.drop_connection(conn)
        self.notifications.drop_connection(conn)

    def handle_count(self, conn: Connection | None = None) -> int:
        """Symbol handles held by ``conn`` (by every connection when None)."""
        return self._handles.count(conn)

    def _reader(self, ig: int, io: int, length: int) -> Callable[[], bytes]:
        """A reader of the range planned once (the soft PLC offers one), else a plain read."""
        make = getattr(self.image, "reader", None)
        if make is not None:
            read: Callable[[], bytes] = make(ig, io, length)
            return read
        self.image.read_bytes(ig, io, length)  # validates the range now, as a planned reader does
        image = self.image
        return lambda: image.read_bytes(ig, io, length)

    def _new_handle(self, conn: Connection, symbol: Symbol) -> int:
        try:
            read = self._reader(symbol.index_group, symbol.index_offset, symbol.size)
            handle = self._handles.new(conn, symbol, read)
        except ImageError as exc:
            raise Refused(exc.ads_error) from exc
        except HandleRefused as exc:
            raise Refused(exc.code) from exc
        if self.hot is not None:
            self.hot.register(symbol.index_group, symbol.index_offset, symbol.size)
        return handle

    @property
    def running(self) -> bool:
        return self.state == AdsState.RUN

    # --- command dispatch -----------------------------------------------------------------

    def handle(self, conn: Connection, header: AmsHeader, request: Request) -> bytes:
        command = header.command
        if command == Command.READ_DEVICE_INFO:
            return encode_device_info(0, *TWINCAT_VERSION, PLC_DEVICE_NAME)
        if command == Command.READ_STATE:
            return encode_state(0, self.state, 0)
        if isinstance(request, WriteControlRequest):
            if request.ads_state in (AdsState.RUN, AdsState.STOP):
                self.state = AdsState(request.ads_state)
                return encode_result(0)
            return encode_result(ADSERR_DEVICE_INVALIDPARM)
        if isinstance(request, ReadRequest):
            try:
                return encode_data_response(0, self.read(conn, request))
            except Refused as exc:
                return encode_data_response(exc.code, b"")
        if isinstance(request, WriteRequest):
            code = self.write_code(conn, request.index_group, request.index_offset, request.data)
            return encode_result(code)
        if isinstance(request, ReadWriteRequest):
            try:
                return encode_data_response(0, self.read_write(conn, header, request))
            except Refused as exc:
                return encode_data_response(exc.code, b"")
        if isinstance(request, AddNotificationRequest):
            result, handle = self.add_notification(conn, header, request)
            return encode_add_notification(result, handle)
        if isinstance(request, DeleteNotificationRequest):
            return encode_result(self.notifications.delete(conn, request.handle))
        return encode_error(command, ADSERR_DEVICE_SRVNOTSUPP)

    def add_notification(
        self, conn: Connection, header: AmsHeader, request: AddNotificationRequest
    ) -> tuple[int, int]:
        self._resolving_conn = conn
        try:
            return self.notifications.add(conn, header.source_net_id, header.source_port, request)
        finally:
            self._resolving_conn = None

    def _resolve(self, ig: int, io: int, length: int) -> Source:
        """What a notification on (group, offset) samples; symbol handles resolved to memory.

        Besides memory, TwinCAT's PLC offers notifications on its state (0xF100: ADS state
        and device state, u16 each) and on the symbol version (0xF008, u8): clients such as
        ads-client subscribe to both at connect to notice a stop or a new program.
        """
        if ig == ADSIGRP_SYM_VALBYHND:
            try:
                entry = self._handles.get(self._resolving_conn, io)
            except HandleRefused as exc:
                raise ImageError(exc.code, f"no symbol handle 0x{io:X}") from exc
            if length > entry.symbol.size:
                raise ImageError(ADSERR_DEVICE_INVALIDSIZE, "longer than the symbol")
            ig, io = entry.symbol.index_group, entry.symbol.index_offset
        if ig in MEMORY_GROUPS:
            return Source((ig, io, length), self._reader(ig, io, length))
        if ig == ADSIGRP_DEVICE_DATA:
            if io not in (0, 2) or io + length > 4:
                raise ImageError(ADSERR_DEVICE_INVALIDSIZE, "device data is 4 bytes")
            return Source(("device", io, length), lambda: self._device_data()[io : io + length])
        if ig == ADSIGRP_SYM_VERSION:
            if io != 0 or length != 1:
                raise ImageError(ADSERR_DEVICE_INVALIDSIZE, "the symbol version is one byte")
            return Source(("symbol-version",), lambda: bytes((self.symbol_version,)))
        raise ImageError(ADSERR_DEVICE_INVALIDGRP, f"no notifications on group 0x{ig:X}")

    def _device_data(self) -> bytes:
        return struct.pack("<HH", self.state, 0)

    # --- tables ---------------------------------------------------------------------------

    def tables(self) -> _Tables:
        version = self.image.symbol_version
        if self._tables is None or self._tables.version != version:
            symbols = self.image.symbols()
            types = self.image.data_types()
            self._tables = _Tables(
                version,
                entries.encode_symbol_table(symbols),
                len(symbols),
                entries.encode_datatype_table(types),
                len(types),
            )
        return self._tables

    # --- read -----------------------------------------------------------------------------

    def read(self, conn: Connection, req: ReadRequest) -> bytes:
        return self.read_range(conn, req.index_group, req.index_offset, req.length)

    def read_range(self, conn: Connection, ig: int, io: int, length: int) -> bytes:
        """ADS read (command 2) of ``length`` bytes at (group, offset); raises ``Refused``."""
        if ig in MEMORY_GROUPS:
            return self.memory_read(ig, io, length)
        if ig == ADSIGRP_SYM_VALBYHND:
            entry = self._entry(conn, io)
            if length >= entry.symbol.size:
                # A longer buffer gets the symbol's bytes only (pyads reads STRINGs into 1 KiB).
                try:
                    data = entry.read()
                except ImageError as exc:
                    raise Refused(exc.ads_error) from exc
                if self.hot is not None:
                    symbol = entry.symbol
                    self.hot.register(symbol.index_group, symbol.index_offset, symbol.size)
                return data
            return self._read_symbol(entry.symbol, length)
        if ig == ADSIGRP_SYM_VERSION:
            return self._fit(bytes((self.symbol_version,)), length)
        if ig == ADSIGRP_SYM_UPLOAD:
            return self._fit(self.tables().symbols, length)
        if ig == ADSIGRP_SYM_DT_UPLOAD:
            return self._fit(self.tables().datatypes, length)
        if ig == ADSIGRP_SYM_UPLOADINFO:
            t = self.tables()
            return self._fit(entries.encode_upload_info(t.n_symbols, len(t.symbols)), length)
        if ig == ADSIGRP_SYM_UPLOADINFO2:
            t = self.tables()
            info = entries.encode_upload_info2(
                t.n_symbols, len(t.symbols), t.n_datatypes, len(t.datatypes)
            )
            return self._fit(info, length)
        if ig == ADSIGRP_DEVICE_DATA:
            # index offset 0: ADS state, 2: device state (u16 each)
            if io not in (0, 2):
                raise Refused(ADSERR_DEVICE_INVALIDOFFSET)
            return self._fit(self._device_data()[io:], length)
        raise Refused(ADSERR_DEVICE_INVALIDGRP)

    @staticmethod
    def _fit(data: bytes, length: int) -> bytes:
        """A record or table: shorter buffers are refused, longer ones get the record only."""
        if length < len(data):
            raise Refused(ADSERR_DEVICE_INVALIDSIZE)
        return data

    def sum_read(self, conn: Connection, count: int, data: bytes, read_length: int) -> bytes:
        """The answer of a sum read (0xF080) of ``count`` ranges; raises ``Refused``."""
        try:
            answer = self._sums.read(conn, count, data, read_length)
        except PayloadError as exc:
            raise Refused(ADSERR_DEVICE_INVALIDDATA) from exc
        if self.hot is not None and answer[: 4 * count] == bytes(4 * count):
            # Every sub-read succeeded: its ranges go into the native snapshot.
            for ig, io, length in _SUM_ITEM.iter_unpack(data[: 12 * count]):
                if ig in MEMORY_GROUPS:
                    self.hot.register(ig, io, length)
        return answer

    def range_reader(self, ig: int, io: int, length: int) -> Callable[[], bytes]:
        """A planned reader of one memory range; raises ``Refused``."""
        try:
            return self._reader(ig, io, length)
        except ImageError as exc:
            raise Refused(exc.ads_error) from exc

    def batch_reader(self, items: list[tuple[int, int, int]]) -> Callable[[], bytes]:
        """One reader of many ranges, their bytes back to back (planned once, for sum reads)."""
        try:
            make = getattr(self.image, "batch_reader", None)
            if make is not None:
                read: Callable[[], bytes] = make(items)
                return read
            readers = [self._reader(*item) for item in items]
        except ImageError as exc:
            raise Refused(exc.ads_error) from exc
        return lambda: b"".join([read() for read in readers])

    def delete_notification(self, conn: Connection, handle: int) -> int:
        return self.notifications.delete(conn, handle)

    def memory_read(self, ig: int, io: int, length: int) -> bytes:
        key = (ig, io, length)
        try:
            read = self._readers.get(key)
            if read is None:
                if len(self._readers) >= MAX_CACHED_READERS:
                    self._readers.clear()
                read = self._readers[key] = self._reader(ig, io, length)
            data = read()
        except ImageError as exc:
            raise Refused(exc.ads_error) from exc
        if self.hot is not None:
            self.hot.register(ig, io, length)
        return data

    def _read_symbol(self, symbol: Symbol, length: int) -> bytes:
        # A longer buffer gets the symbol's bytes only (pyads reads every STRING into 1 KiB).
        size = min(length, symbol.size)
        return self.memory_read(symbol.index_group, symbol.index_offset, size)

    def _entry(self, conn: Connection, handle: int) -> HandleEntry:
        """A handle of this connection: handles of other connections do not exist for it."""
        try:
            return self._handles.get(conn, handle)
        except HandleRefused as exc:
            raise Refused(exc.code) from exc

    def _lookup(self, name: str) -> Symbol:
        if not name:
            raise Refused(ADSERR_DEVICE_SYMBOLNOTFOUND)
        try:
            return self.image.lookup(name)
        except ImageError as exc:
            raise Refused(exc.ads_error) from exc

    # --- write ----------------------------------------------------------------------------

    def write_code(self, conn: Connection, ig: int, io: int, data: bytes) -> int:
        try:
            self._write(conn, ig, io, data)
        except Refused as exc:
            return exc.code
        return 0

    def _write(self, conn: Connection, ig: int, io: int, data: bytes) -> None:
        if ig in MEMORY_GROUPS:
            self._image_write(ig, io, data)
        elif ig == ADSIGRP_SYM_VALBYHND:
            symbol = self._entry(conn, io).symbol
            # Fewer bytes than the symbol write its first bytes and leave the rest, as TwinCAT
            # does; more would spill into the next variable and are refused.
            if len(data) > symbol.size:
                raise Refused(ADSERR_DEVICE_INVALIDSIZE)
            self._image_write(symbol.index_group, symbol.index_offset, data)
        elif ig == ADSIGRP_SYM_RELEASEHND:
            handle = _U32.unpack_from(data)[0] if len(data) >= 4 else io
            try:
                self._handles.release(conn, handle)
            except HandleRefused as exc:
                raise Refused(exc.code) from exc
        elif ig in READ_ONLY_GROUPS:
            raise Refused(ADSERR_DEVICE_SRVNOTSUPP)
        else:
            raise Refused(ADSERR_DEVICE_INVALIDGRP)

    def _image_write(self, ig: int, io: int, data: bytes) -> None:
        try:
            self.image.write_bytes(ig, io, data)
        except ImageError as exc:
            raise Refused(exc.ads_error) from exc

    # --- read/write -----------------------------------------------------------------------

    def read_write(self, conn: Connection, header: AmsHeader, req: ReadWriteRequest) -> bytes:
        ig, io, read_length, data = req.index_group, req.index_offset, req.read_length, req.data
        if ig == ADSIGRP_SYM_HNDBYNAME:
            if read_length < 4:
                raise Refused(ADSERR_DEVICE_INVALIDSIZE)
            return _U32.pack(self._new_handle(conn, self._lookup(_name(data))))
        if ig == ADSIGRP_SYM_VALBYNAME:
            return self._read_symbol(self._lookup(_name(data)), read_length)
        if ig == ADSIGRP_SYM_INFOBYNAMEEX:
            entry = entries.encode_symbol_entry(self._lookup(_name(data)))
            return self._fit(entry, read_length)
        if ig == ADSIGRP_SYM_DT_INFOBYNAMEEX:
            try:
                datatype = self.image.data_type(_name(data))
            except ImageError as exc:
                raise Refused(exc.ads_error) from exc
            return self._fit(entries.encode_datatype_entry(datatype), read_length)
        if ig in SUM_GROUPS:
            return self._sums.handle(conn, header, ig, io, data, read_length)
        if ig in MEMORY_GROUPS or ig == ADSIGRP_SYM_VALBYHND:
            # TwinCAT's PLC does not combine a write and a read on plain memory.
            raise Refused(ADSERR_DEVICE_SRVNOTSUPP)
        raise Refused(ADSERR_DEVICE_INVALIDGRP)
