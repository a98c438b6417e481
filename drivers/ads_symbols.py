"""The target's symbol and data-type tables, decoded; names resolved to bytes and values.

Pure codec (bytes in, records out, no sockets). Input: the symbol upload (ADS index group 0xF00B)
and the data-type upload (0xF00E) of a TwinCAT 3 PLC, as ``drivers.ads_session`` reads them.
Entries are little endian; the layouts (Beckhoff's ADSSYMBOLENTRY and ADSDATATYPEENTRY):

    symbol:    u32 entryLength, iGroup, iOffs, size, dataType, flags;
               u16 nameLen, typeLen, commentLen; name NUL, type NUL, comment NUL; ...padding
    data type: u32 entryLength, version, hash, typeHash, size, offs, dataType, flags;
               u16 nameLen, typeLen, commentLen, arrayDim, subItems;
               name NUL, type NUL, comment NUL; arrayDim x (u32 lBound, u32 elements);
               subItems x data-type entry (offs = member offset); [attributes]; [enum infos]

Only what a client needs is kept: a ``PlcTypeTable`` (enums, struct layouts) and the symbols
with their index group, offset, size and type name. ``SymbolTable.locate`` resolves a path such as
``GVL_Ads.aSamples[5].fTime`` to (group, offset, size, type); ``decode``/``encode`` convert values
of elementary types, enums, strings, structs (dicts) and arrays (lists).
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np

from drivers.plc_types import PlcEnum, PlcMember, PlcStruct, PlcTypeTable

ENCODING = "latin-1"  # TwinCAT's tables use the Windows code page; names are ASCII
_FLAG_ATTRIBUTES = 0x1000  # ADSDATATYPEFLAG_ATTRIBUTES
_FLAG_ENUMINFOS = 0x2000  # ADSDATATYPEFLAG_ENUMINFOS

# elementary type -> struct format (little endian)
ELEMENTARY: dict[str, str] = {
    "BOOL": "?",
    "BYTE": "B",
    "USINT": "B",
    "SINT": "b",
    "WORD": "H",
    "UINT": "H",
    "INT": "h",
    "DWORD": "I",
    "UDINT": "I",
    "DINT": "i",
    "LWORD": "Q",
    "ULINT": "Q",
    "LINT": "q",
    "REAL": "f",
    "LREAL": "d",
    "TIME": "I",
    "TOD": "I",
    "TIME_OF_DAY": "I",
    "DATE": "I",
    "DT": "I",
    "DATE_AND_TIME": "I",
    "LTIME": "Q",
}
_STRING = re.compile(r"^STRING(?:\((\d+)\))?$", re.I)
_ARRAY = re.compile(r"^ARRAY\s*\[(.+?)\]\s*OF\s+(.+)$", re.I | re.S)
_STEP = re.compile(r"\.([A-Za-z_][A-Za-z0-9_]*)|\[([^\]]+)\]")


class SymbolError(ValueError):
    """A table that cannot be decoded, or a path or value that does not fit the PLC's types."""


@dataclass(frozen=True)
class SymbolInfo:
    """One ADS symbol of the target."""

    name: str
    type_name: str
    index_group: int
    index_offset: int
    size: int
    comment: str = ""


@dataclass(frozen=True)
class Location:
    """Where a path's bytes lie and what they hold."""

    index_group: int
    index_offset: int
    size: int
    type_name: str


class _Reader:
    """Sequential little-endian reads from a bytes buffer, with bounds checked."""

    def __init__(self, data: bytes, pos: int = 0, end: int | None = None) -> None:
        self.data = data
        self.pos = pos
        self.end = len(data) if end is None else end

    def take(self, n: int, what: str) -> bytes:
        if self.pos + n > self.end:
            raise SymbolError(f"truncated {what}: needs {n} bytes at {self.pos}, has {self.end}")
        chunk = self.data[self.pos : self.pos + n]
        self.pos += n
        return chunk

    def unpack(self, fmt: str, what: str) -> tuple[int, ...]:
        return struct.unpack("<" + fmt, self.take(struct.calcsize("<" + fmt), what))

    def text(self, n: int, what: str) -> str:
        raw = self.take(n + 1, what)  # the string and its NUL
        return raw[:n].decode(ENCODING)


# ---- tables --------------------------------------------------------------------------------------
def decode_symbols(data: bytes) -> list[SymbolInfo]:
    """The entries of a symbol upload (0xF00B)."""
    symbols: list[SymbolInfo] = []
    pos = 0
    while pos < len(data):
        r = _Reader(data, pos)
        length, group, offset, size, _ads_type, _flags = r.unpack("6I", "symbol entry")
        if length < 30 or pos + length > len(data):
            raise SymbolError(f"symbol entry at {pos} has an impossible length {length}")
        r.end = pos + length
        n_name, n_type, n_comment = r.unpack("3H", "symbol entry")
        name = r.text(n_name, "symbol name")
        type_name = r.text(n_type, "symbol type")
        comment = r.text(n_comment, "symbol comment")
        symbols.append(SymbolInfo(name, type_name, group, offset, size, comment))
        pos += length
    return symbols


@dataclass(frozen=True)
class _RawType:
    name: str
    type_name: str
    comment: str
    size: int
    offset: int
    dims: tuple[tuple[int, int], ...]
    subs: tuple[_RawType, ...]
    enum_values: tuple[tuple[str, int], ...]


def _decode_type(data: bytes, pos: int) -> tuple[_RawType, int]:
    r = _Reader(data, pos)
    head = r.unpack("8I5H", "data-type entry")
    length, _version, _hash, _type_hash, size, offset, _ads_type, flags = head[:8]
    n_name, n_type, n_comment, n_dims, n_subs = head[8:]
    if length < 42 or pos + length > len(data):
        raise SymbolError(f"data-type entry at {pos} has an impossible length {length}")
    r.end = pos + length
    name = r.text(n_name, "type name")
    type_name = r.text(n_type, "base type name")
    comment = r.text(n_comment, "type comment")
    dims = []
    for _ in range(n_dims):
        lower, count = r.unpack("iI", "array dimension")
        dims.append((lower, count))
    subs = []
    for _ in range(n_subs):
        sub, r.pos = _decode_type(data[: r.end], r.pos)
        subs.append(sub)
    if flags & _FLAG_ATTRIBUTES:
        (count,) = r.unpack("H", "attribute count")
        for _ in range(count):
            n_key, n_value = r.unpack("BB", "attribute")
            r.take(n_key + 1 + n_value + 1, "attribute")
    enums = []
    if flags & _FLAG_ENUMINFOS:
        value_fmt = {1: "b", 2: "h", 4: "i", 8: "q"}.get(size, "i")
        (count,) = r.unpack("H", "enum count")
        for _ in range(count):
            (n_member,) = r.unpack("B", "enum member")
            member = r.text(n_member, "enum member")
            (value,) = r.unpack(value_fmt, "enum value")
            enums.append((member, value))
    return _RawType(
        name, type_name, comment, size, offset, tuple(dims), tuple(subs), tuple(enums)
    ), pos + length


def decode_types(data: bytes) -> PlcTypeTable:
    """The enums and structs of a data-type upload (0xF00E)."""
    table = PlcTypeTable()
    pos = 0
    while pos < len(data):
        raw, pos = _decode_type(data, pos)
        if raw.enum_values:
            base = raw.type_name or {1: "SINT", 2: "INT", 4: "DINT", 8: "LINT"}[raw.size]
            table.enums[raw.name] = PlcEnum(raw.name, base, dict(raw.enum_values))
        elif raw.subs:
            members = tuple(
                PlcMember(s.name, s.type_name, s.offset, s.size, s.comment) for s in raw.subs
            )
            table.structs[raw.name] = PlcStruct(raw.name, raw.size, members)
    return table


# ---- types ---------------------------------------------------------------------------------------
def parse_array(type_name: str) -> tuple[list[tuple[int, int]], str] | None:
    """``ARRAY [0..9, 1..3] OF T`` -> ([(0, 10), (1, 3)], "T"); None for any other type."""
    m = _ARRAY.match(type_name.strip())
    if m is None:
        return None
    dims = []
    for part in m.group(1).split(","):
        low, _, high = part.partition("..")
        dims.append((int(low), int(high) - int(low) + 1))
    return dims, m.group(2).strip()


def type_size(types: PlcTypeTable, type_name: str) -> int:
    """Bytes of a value of this type."""
    name = type_name.strip()
    if name.upper() in ELEMENTARY:
        return struct.calcsize(ELEMENTARY[name.upper()])
    s = _STRING.match(name)
    if s:
        return int(s.group(1) or 80) + 1
    if name in types.enums:
        return type_size(types, types.enums[name].base_type)
    if name in types.structs:
        return types.structs[name].size
    arr = parse_array(name)
    if arr is not None:
        dims, element = arr
        n = 1
        for _, count in dims:
            n *= count
        return n * type_size(types, element)
    raise SymbolError(f"unknown PLC type {type_name!r}")


def decode(types: PlcTypeTable, type_name: str, data: bytes) -> Any:
    """A Python value from the PLC's bytes: numbers, bool, str, dict (struct), list (array)."""
    name = type_name.strip()
    fmt = ELEMENTARY.get(name.upper())
    if fmt is not None:
        return struct.unpack_from("<" + fmt, data)[0]
    if _STRING.match(name):
        return data.split(b"\0", 1)[0].decode(ENCODING)
    if name in types.enums:
        return decode(types, types.enums[name].base_type, data)
    if name in types.structs:
        return {
            m.name: decode(types, m.type_name, data[m.offset : m.offset + m.size])
            for m in types.structs[name].members
        }
    arr = parse_array(name)
    if arr is not None:
        _, element = arr
        size = type_size(types, element)
        count = len(data) // size
        return [decode(types, element, data[i * size : (i + 1) * size]) for i in range(count)]
    raise SymbolError(f"unknown PLC type {type_name!r}")


def encode(types: PlcTypeTable, type_name: str, value: Any, old: bytes | None = None) -> bytes:
    """The PLC's bytes of a value. A dict for a struct may name only some members: the others
    keep their bytes from ``old`` (the current value), which must then be given."""
    name = type_name.strip()
    fmt = ELEMENTARY.get(name.upper())
    try:
        if fmt is not None:
            if fmt in "fd":
                return struct.pack("<" + fmt, float(value))
            if fmt == "?":
                return struct.pack("<?", bool(value))
            return struct.pack("<" + fmt, _integer(value, name))
        s = _STRING.match(name)
        if s:
            raw = str(value).encode(ENCODING)
            size = int(s.group(1) or 80) + 1
            if len(raw) >= size:
                raise SymbolError(f"{name} holds at most {size - 1} characters, got {len(raw)}")
            return raw.ljust(size, b"\0")
    except struct.error as exc:
        raise SymbolError(f"{value!r} does not fit {name}: {exc}") from None
    if name in types.enums:
        enum = types.enums[name]
        number = enum.value_of(value) if isinstance(value, str) else value
        return encode(types, enum.base_type, number)
    if name in types.structs:
        return _encode_struct(types, types.structs[name], value, old)
    arr = parse_array(name)
    if arr is not None:
        _, element = arr
        return b"".join(encode(types, element, v) for v in value)
    raise SymbolError(f"unknown PLC type {type_name!r}")


def _integer(value: Any, type_name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        if isinstance(value, float) and value.is_integer():
            return int(value)
        raise SymbolError(f"{type_name} takes an integer, got {value!r}")
    return int(value)


def _encode_struct(types: PlcTypeTable, st: PlcStruct, value: Any, old: bytes | None) -> bytes:
    if not isinstance(value, dict):
        raise SymbolError(f"{st.name} takes a mapping of its members, got {type(value).__name__}")
    unknown = sorted(set(value) - {m.name for m in st.members})
    if unknown:
        raise SymbolError(f"{st.name} has no member {unknown[0]!r}")
    if old is None and len(value) < len(st.members):
        raise SymbolError(f"a write of {st.name} without its current bytes must set every member")
    out = bytearray(old if old is not None else bytes(st.size))
    for m in st.members:
        if m.name in value:
            out[m.offset : m.offset + m.size] = encode(types, m.type_name, value[m.name])
    return bytes(out)


def numpy_dtype(types: PlcTypeTable, struct_name: str) -> np.dtype[Any]:
    """A numpy dtype with the struct's exact layout (elementary and enum members only)."""
    st = types.struct(struct_name)
    names, formats, offsets = [], [], []
    for m in st.members:
        base = types.enums[m.type_name].base_type if m.type_name in types.enums else m.type_name
        fmt = ELEMENTARY.get(base.upper())
        if fmt is None:
            continue  # strings, nested structs and arrays are not needed in bulk reads
        names.append(m.name)
        formats.append("<" + fmt)
        offsets.append(m.offset)
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": st.size})


# ---- paths ---------------------------------------------------------------------------------------
class SymbolTable:
    """The target's symbols and types: resolves a path to the bytes that hold it."""

    def __init__(self, symbols: list[SymbolInfo], types: PlcTypeTable) -> None:
        self.types = types
        self._symbols = {s.name.lower(): s for s in symbols}
        self._cache: dict[str, Location] = {}

    def __contains__(self, name: str) -> bool:
        return name.lower() in self._symbols

    def symbol(self, name: str) -> SymbolInfo:
        try:
            return self._symbols[name.lower()]
        except KeyError:
            raise SymbolError(f"the PLC program has no symbol {name!r}") from None

    def locate(self, path: str) -> Location:
        """Group, offset, size and type of ``path`` (a symbol, its members, array elements)."""
        hit = self._cache.get(path)
        if hit is not None:
            return hit
        # Symbols are GVL members and program variables: the longest dotted prefix that is one.
        parts = path.split(".")
        for n in range(len(parts), 0, -1):
            head = ".".join(parts[:n])
            base, _, index = head.partition("[")
            if base.lower() in self._symbols:
                sym = self._symbols[base.lower()]
                rest = ("[" + index if index else "") + "".join("." + p for p in parts[n:])
                where = self._walk(sym, rest, path)
                self._cache[path] = where
                return where
        raise SymbolError(f"the PLC program has no symbol {path!r}")

    def _walk(self, sym: SymbolInfo, rest: str, path: str) -> Location:
        group, offset, type_name, size = sym.index_group, sym.index_offset, sym.type_name, sym.size
        pos = 0
        while pos < len(rest):
            m = _STEP.match(rest, pos)
            if m is None:
                raise SymbolError(f"{path!r}: cannot read {rest[pos:]!r}")
            pos = m.end()
            if m.group(1) is not None:
                st = self.types.structs.get(type_name)
                if st is None:
                    raise SymbolError(f"{path!r}: {type_name} has no members")
                try:
                    member = st.member(m.group(1))
                except KeyError as exc:
                    raise SymbolError(f"{path!r}: {exc.args[0]}") from None
                offset += member.offset
                type_name, size = member.type_name, member.size
            else:
                arr = parse_array(type_name)
                if arr is None:
                    raise SymbolError(f"{path!r}: {type_name} is not an array")
                dims, element = arr
                indexes = [int(i) for i in m.group(2).split(",")]
                if len(indexes) != len(dims):
                    raise SymbolError(f"{path!r}: {type_name} takes {len(dims)} indexes")
                flat = 0
                for i, (low, count) in zip(indexes, dims, strict=True):
                    if not low <= i < low + count:
                        raise SymbolError(f"{path!r}: index {i} outside {low}..{low + count - 1}")
                    flat = flat * count + (i - low)
                size = type_size(self.types, element)
                offset += flat * size
                type_name = element
        return Location(group, offset, size, type_name)
