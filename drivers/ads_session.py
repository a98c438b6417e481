"""One ADS session with a TwinCAT target over TCP; the only module of the project importing pyads.

Knows pyads (Beckhoff's AdsLib in the process) and the wire, nothing about the cell:
- connect to ``NETID@HOST[:PORT]`` (AMS port 851 for the PLC, 10000 for the system service), with
  the local AMS NetId set and the route to the target added on Linux (AdsLib's own route table);
- the target's symbol and data-type tables uploaded at connect (0xF00F, 0xF00B, 0xF00E), so that
  every name is resolved to its bytes and typed from the PLC's own declarations;
- reads and writes by name through handles (created once per name, on the hot paths), sum reads
  and writes (0xF080, 0xF081) in one round trip, raw byte ranges of a symbol (the sample ring);
- one lock per session: AdsLib allows one pending request per AMS port;
- a dropped connection is reopened with backoff, the tables uploaded again and the handles
  re-created; ``reconnects`` counts them so callers can account for what they missed;
- every pyads/AdsLib error becomes an ``AdsError`` with the ADS code and a message that says
  what to check (route, NetId, port, PLC state).
"""

from __future__ import annotations

import contextlib
import ctypes
import re
import struct
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import pyads
from pyads import pyads_ex

from drivers.ads_symbols import (
    Location,
    SymbolError,
    SymbolTable,
    decode,
    decode_symbols,
    decode_types,
    encode,
)
from drivers.errors import AdsConnectionError, AdsError
from drivers.plc_types import PlcTypeTable

PLC_PORT = 851
SYSTEM_PORT = 10000
DEFAULT_TCP_PORT = 48898
IG_HANDLE_BY_NAME = 0xF003
IG_VALUE_BY_HANDLE = 0xF005
IG_RELEASE_HANDLE = 0xF006
IG_SYMBOL_UPLOAD = 0xF00B
IG_DATATYPE_UPLOAD = 0xF00E
IG_UPLOAD_INFO2 = 0xF00F
IG_SUM_READ = 0xF080
IG_SUM_WRITE = 0xF081
MAX_SUM_ITEMS = 500  # TwinCAT's documented limit of sub-commands per sum command

# AdsLib codes that mean the link is gone (reconnect), not that the request was refused
_LINK_ERRORS = {0x6, 0x7, 0xD, 0x12, 0x1A, 0x1B, 0x745, 0x748, 10060, 10061}
_HANDLE_GONE = {0x710, 0x711}
_HINTS: dict[int, str] = {
    0x6: (
        "no answer from that AMS port: check the host and TCP port (AdsLib reports a refused "
        "connection this way), that TwinCAT is in RUN and the PLC runs on port 851"
    ),
    0x7: "target machine not found: check the AMS NetId and that a route exists on both sides",
    0xD: "the local AMS port is not connected: the connection was dropped",
    0x1A: "TCP send failed: the connection to the target was dropped",
    0x1B: "host unreachable: check the IP address, the network and a firewall on TCP 48898",
    0x701: "the target does not offer this service",
    0x702: "invalid index group: the target does not know this area",
    0x705: "invalid size: the PLC program's layout differs from what was expected (deployed?)",
    0x70A: "the target is out of resources (too many handles or notifications)",
    0x710: "symbol not found: is the expected PLC program deployed? (check sVersion)",
    0x711: "symbol version changed: the PLC program was downloaded again; reconnect",
    0x712: "invalid state: the PLC is not in RUN",
    0x745: "timeout: the target did not answer; check IP, TCP port, route and NetId",
    0x748: "the local ADS port is not open",
    10061: "connection refused: nothing listens at this host and TCP port",
}

T = TypeVar("T")

# AdsLib prints its own warnings ("Socket(): connect failed", "connection closed by remote") on
# stderr; our errors say the same with what to check. Its level: 0 verbose, 1 info, 2 warning,
# 3 error; above 3 it is silent.
_ADSLIB_QUIET = 4
_ADSLIB_VERBOSE = 0


def set_adslib_logging(verbose: bool) -> None:
    """Let AdsLib print its own log lines (``--debug``) or keep it quiet (the default)."""
    try:
        level = ctypes.c_size_t.in_dll(pyads_ex._adsDLL, "_ZN6Logger8logLevelE")
    except (AttributeError, ValueError):
        return  # another AdsLib build (e.g. TwinCAT's on Windows): nothing to set
    level.value = _ADSLIB_VERBOSE if verbose else _ADSLIB_QUIET


set_adslib_logging(False)


@dataclass(frozen=True)
class AdsAddress:
    """Where a target is: AMS NetId, host, TCP port."""

    net_id: str
    host: str
    tcp_port: int = DEFAULT_TCP_PORT

    def __str__(self) -> str:
        return f"{self.net_id}@{self.host}:{self.tcp_port}"


_NET_ID = re.compile(r"^\d{1,3}(\.\d{1,3}){5}$")


def parse_address(text: str) -> AdsAddress:
    """``NETID@HOST[:PORT]``, e.g. ``5.80.201.232.1.1@192.168.1.10`` or ``…@127.0.0.1:48898``."""
    net_id, at, rest = text.partition("@")
    if not at or not rest:
        raise ValueError(f"--ads {text!r}: expected NETID@HOST[:PORT], e.g. 5.1.2.3.1.1@10.0.0.5")
    check_net_id(net_id)
    host, colon, port = rest.rpartition(":") if ":" in rest else (rest, "", "")
    if colon:
        if not port.isdigit() or not 0 < int(port) < 65536:
            raise ValueError(f"--ads {text!r}: the TCP port must be 1..65535, got {port!r}")
        return AdsAddress(net_id, host, int(port))
    return AdsAddress(net_id, rest)


def check_net_id(net_id: str) -> str:
    if not _NET_ID.match(net_id) or any(int(p) > 255 for p in net_id.split(".")):
        raise ValueError(f"{net_id!r} is not an AMS NetId (six numbers 0..255, e.g. 5.1.2.3.1.1)")
    return net_id


def ads_error(exc: Exception, what: str, address: AdsAddress | None = None) -> AdsError:
    """Our error for a pyads/AdsLib failure, with the code and what to check."""
    code = int(getattr(exc, "err_code", 0) or 0)
    text = pyads.errorcodes.ERROR_CODES.get(code, str(exc)) if code else str(exc)
    hint = _HINTS.get(code, "")
    where = f" at {address}" if address else ""
    message = f"{what}{where}: ADS error {code:#x} ({text})" + (f"; {hint}" if hint else "")
    cls = AdsConnectionError if code in _LINK_ERRORS else AdsError
    return cls(message, code)


class AdsSession:
    """A connection to one AMS port of a target, with its symbol tables and handles."""

    def __init__(
        self,
        address: AdsAddress,
        *,
        ams_port: int = PLC_PORT,
        local_net_id: str | None = None,
        timeout_s: float = 0.3,
        open_timeout_s: float = 5.0,
        reconnect_window_s: float = 5.0,
        load_symbols: bool = True,
    ) -> None:
        self.address = address
        self.ams_port = ams_port
        self.local_net_id = local_net_id
        self.timeout_s = timeout_s  # per request: well inside a heartbeat timeout
        self.open_timeout_s = open_timeout_s  # connect and the table uploads
        self.reconnect_window_s = reconnect_window_s
        self.reconnects = 0  # completed reconnections (callers account for what they missed)
        self._load_symbols = load_symbols
        self._lock = threading.RLock()
        self._conn: pyads.Connection | None = None
        self._table: SymbolTable | None = None
        self._handles: dict[str, tuple[int, Location]] = {}

    # ---- lifecycle -------------------------------------------------------------------------------
    def __enter__(self) -> AdsSession:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:
        with self._lock:
            if self._conn is not None:
                return
            if self.local_net_id:
                try:
                    pyads.set_local_address(self.local_net_id)
                except Exception as exc:  # AdsLib refuses a malformed or late change
                    raise ads_error(
                        exc, f"setting the local AMS NetId {self.local_net_id}"
                    ) from exc
            conn = pyads.Connection(
                self.address.net_id,
                self.ams_port,
                f"{self.address.host}:{self.address.tcp_port}",
            )
            try:
                conn.open()
                conn.set_timeout(max(1, round(self.open_timeout_s * 1000)))
                conn.read_state()  # fails now, with a clear code, if nothing answers
            except pyads.ADSError as exc:
                conn.close()
                raise ads_error(exc, "connecting", self.address) from exc
            self._conn = conn
            self._handles.clear()
            try:
                if self._load_symbols:
                    self._table = self._upload_tables()
                conn.set_timeout(max(1, round(self.timeout_s * 1000)))
            except (AdsError, pyads.ADSError):
                self.close()
                raise

    def close(self) -> None:
        with self._lock:
            conn, self._conn = self._conn, None
            self._handles.clear()
            if conn is not None:
                with contextlib.suppress(pyads.ADSError):  # a dead link: nothing left to release
                    conn.close()

    @property
    def is_open(self) -> bool:
        return self._conn is not None

    def _reconnect(self, cause: AdsError) -> None:
        """Reopen with backoff within ``reconnect_window_s``; raises ``cause`` when it cannot."""
        deadline = time.monotonic() + self.reconnect_window_s
        delay = 0.05
        self.close()
        while True:
            try:
                self.open()
            except AdsError as exc:
                if time.monotonic() + delay > deadline:
                    raise AdsConnectionError(
                        f"connection to {self.address} lost and not re-established within "
                        f"{self.reconnect_window_s:g} s ({exc})",
                        exc.code,
                    ) from cause
                time.sleep(delay)
                delay = min(delay * 2, 1.0)
            else:
                self.reconnects += 1
                return

    def _call(self, what: str, fn: Callable[[pyads.Connection], T], *, retry: bool = True) -> T:
        """Run ``fn`` under the lock; one reconnect and retry when the link dropped (with
        ``retry=False`` the caller retries, as it must when ``fn`` holds a handle)."""
        with self._lock:
            for attempt in (1, 2) if retry else (2,):
                if self._conn is None:
                    self._reconnect(AdsConnectionError(f"{what}: not connected", 0xD))
                assert self._conn is not None
                try:
                    return fn(self._conn)
                except pyads.ADSError as exc:
                    error = ads_error(exc, what, self.address)
                    if not isinstance(error, AdsConnectionError) or attempt == 2:
                        raise error from exc
                    self._reconnect(error)
            raise AssertionError("unreachable")

    # ---- tables ----------------------------------------------------------------------------------
    def _upload_tables(self) -> SymbolTable:
        info = self._read_raw(IG_UPLOAD_INFO2, 0, 24, "reading the upload info")
        _n_sym, sym_size, _n_types, type_size, _, _ = struct.unpack("<6I", info)
        symbols = decode_symbols(self._read_raw(IG_SYMBOL_UPLOAD, 0, sym_size, "symbol upload"))
        types = decode_types(self._read_raw(IG_DATATYPE_UPLOAD, 0, type_size, "data-type upload"))
        return SymbolTable(symbols, types)

    @property
    def symbols(self) -> SymbolTable:
        if self._table is None:
            raise AdsError("the session has no symbol table (not open, or opened without)", 0)
        return self._table

    @property
    def types(self) -> PlcTypeTable:
        return self.symbols.types

    def locate(self, name: str) -> Location:
        try:
            return self.symbols.locate(name)
        except SymbolError as exc:
            raise AdsError(f"{exc}; is the expected PLC program deployed?", 0x710) from None

    # ---- raw access ------------------------------------------------------------------------------
    def _read_raw(
        self, group: int, offset: int, size: int, what: str, *, retry: bool = True
    ) -> bytes:
        def read(conn: pyads.Connection) -> bytes:
            if size == 0:
                return b""
            data = conn.read(group, offset, ctypes.c_ubyte * size, return_ctypes=True)
            return bytes(data)

        return self._call(what, read, retry=retry)

    def read_bytes(self, group: int, offset: int, size: int) -> bytes:
        """``size`` bytes at index group/offset (e.g. a range of a symbol's area)."""
        return self._read_raw(group, offset, size, f"reading {size} bytes at {group:#x}:{offset}")

    def write_bytes(self, group: int, offset: int, data: bytes) -> None:
        def write(conn: pyads.Connection) -> None:
            conn.write(group, offset, list(data), ctypes.c_ubyte * len(data))

        self._call(f"writing {len(data)} bytes at {group:#x}:{offset}", write)

    def read_write_bytes(self, group: int, offset: int, read_size: int, data: bytes) -> bytes:
        """One ADS read/write (command 9); returns the bytes the target answered."""

        def read_write(conn: pyads.Connection) -> bytes:
            out = (ctypes.c_ubyte * max(1, read_size))()
            src = (ctypes.c_ubyte * max(1, len(data))).from_buffer_copy(data or b"\0")
            got = ctypes.c_ulong()
            err = pyads_ex._adsDLL.AdsSyncReadWriteReqEx2(  # pyads' wrapper special-cases sums
                conn._port,
                ctypes.pointer(conn._adr.amsAddrStruct()),
                ctypes.c_ulong(group),
                ctypes.c_ulong(offset),
                ctypes.c_ulong(read_size),
                ctypes.pointer(out),
                ctypes.c_ulong(len(data)),
                ctypes.pointer(src),
                ctypes.pointer(got),
            )
            if err:
                raise pyads.ADSError(err)
            return bytes(out)[: got.value]

        return self._call(f"read/write at {group:#x}:{offset}", read_write)

    # ---- by name ---------------------------------------------------------------------------------
    def _handle(self, name: str) -> tuple[int, Location]:
        hit = self._handles.get(name)
        if hit is None:
            where = self.locate(name)
            raw = self.read_write_bytes(IG_HANDLE_BY_NAME, 0, 4, name.encode("latin-1"))
            hit = (struct.unpack("<I", raw)[0], where)
            self._handles[name] = hit
        return hit

    def _with_handle(self, name: str, op: Callable[[int, Location], T]) -> T:
        """``op(handle, where)``; after a dropped link, reconnect, re-create the handle, retry."""
        with self._lock:
            for attempt in (1, 2):
                handle, where = self._handle(name)
                try:
                    return op(handle, where)
                except AdsConnectionError as exc:
                    if attempt == 2:
                        raise
                    self._reconnect(exc)  # clears the handles: the retry makes a new one
                except AdsError as exc:
                    # AdsLib reopens a dropped TCP link by itself; the target then no longer
                    # knows the old connection's handles (0x710), or the program was
                    # downloaded again (0x711): make the handle anew, once.
                    if attempt == 2 or exc.code not in _HANDLE_GONE:
                        raise
                    self._handles.pop(name, None)
            raise AssertionError("unreachable")

    def read(self, name: str) -> Any:
        """The value of a PLC variable by name: numbers, bool, str, dict (struct), list (array)."""

        def read(handle: int, where: Location) -> Any:
            data = self._read_raw(
                IG_VALUE_BY_HANDLE, handle, where.size, f"reading {name}", retry=False
            )
            return decode(self.types, where.type_name, data)

        return self._with_handle(name, read)

    def write(self, name: str, value: Any) -> None:
        """Write a PLC variable by name. A dict for a struct may set only some of its members."""

        def write(handle: int, where: Location) -> None:
            old = None
            if isinstance(value, dict):
                old = self._read_raw(
                    IG_VALUE_BY_HANDLE, handle, where.size, f"reading {name}", retry=False
                )
            data = self._encode(name, where, value, old)

            def put(conn: pyads.Connection) -> None:
                conn.write(IG_VALUE_BY_HANDLE, handle, list(data), ctypes.c_ubyte * len(data))

            self._call(f"writing {name}", put, retry=False)

        self._with_handle(name, write)

    def _encode(self, name: str, where: Location, value: Any, old: bytes | None) -> bytes:
        try:
            return encode(self.types, where.type_name, value, old)
        except (SymbolError, KeyError, TypeError) as exc:
            raise AdsError(f"{name}: {exc.args[0] if exc.args else exc}", 0x706) from None

    def read_many(self, names: Sequence[str]) -> list[Any]:
        """Values of several variables in one sum read (group/offset from the symbol table)."""
        with self._lock:
            places = [self.locate(n) for n in names]
            datas = self.sum_read_bytes([(p.index_group, p.index_offset, p.size) for p in places])
            return [decode(self.types, p.type_name, d) for p, d in zip(places, datas, strict=True)]

    def sum_read_bytes(self, requests: Sequence[tuple[int, int, int]]) -> list[bytes]:
        """Several (group, offset, size) reads in sum reads of at most 500 sub-reads."""
        out: list[bytes] = []
        for start in range(0, len(requests), MAX_SUM_ITEMS):
            part = requests[start : start + MAX_SUM_ITEMS]
            request = b"".join(struct.pack("<III", g, o, s) for g, o, s in part)
            size = 4 * len(part) + sum(s for _, _, s in part)
            answer = self.read_write_bytes(IG_SUM_READ, len(part), size, request)
            if len(answer) != size:
                raise AdsError(f"sum read answered {len(answer)} bytes, expected {size}", 0x705)
            pos = 4 * len(part)
            for i, (g, o, s) in enumerate(part):
                (code,) = struct.unpack_from("<I", answer, 4 * i)
                if code:
                    raise ads_error(pyads.ADSError(code), f"sum read of {g:#x}:{o}")
                out.append(answer[pos : pos + s])
                pos += s
        return out

    def write_many(self, items: Iterable[tuple[str, Any]]) -> None:
        """Several variables in one sum write (each value whole; structs as complete dicts)."""
        with self._lock:
            heads, datas = [], []
            for name, value in items:
                where = self.locate(name)
                datas.append(self._encode(name, where, value, None))
                heads.append(struct.pack("<III", where.index_group, where.index_offset, where.size))
            if not heads:
                return
            request = b"".join(heads) + b"".join(datas)
            answer = self.read_write_bytes(IG_SUM_WRITE, len(heads), 4 * len(heads), request)
            for i, code in enumerate(struct.unpack(f"<{len(heads)}I", answer)):
                if code:
                    raise ads_error(pyads.ADSError(code), f"sum write, item {i + 1}")

    # ---- device ----------------------------------------------------------------------------------
    def read_state(self) -> tuple[int, int]:
        """(ADS state, device state): 5 = RUN, 6 = STOP, 15 = CONFIG (system service)."""

        def state(conn: pyads.Connection) -> tuple[int, int]:
            result = conn.read_state()
            assert result is not None
            return int(result[0]), int(result[1])

        return self._call("reading the ADS state", state)

    def write_control(self, ads_state: int, device_state: int = 0) -> None:
        def control(conn: pyads.Connection) -> None:
            conn.write_control(ads_state, device_state, 0, pyads.PLCTYPE_BYTE)

        self._call(f"write control {ads_state}", control)

    def device_info(self) -> tuple[str, str]:
        """(device name, version "major.minor.build")."""

        def info(conn: pyads.Connection) -> tuple[str, str]:
            result = conn.read_device_info()
            assert result is not None
            name, v = result
            return name, f"{v.version}.{v.revision}.{v.build}"

        return self._call("reading the device info", info)
