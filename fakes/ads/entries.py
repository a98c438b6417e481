"""Binary formats of symbolic access: symbol and data-type entries and upload info.

Pure codec over ``fakes.softplc.tables`` records. Little endian throughout.

ADSSYMBOLENTRY (symbol upload 0xF00B, symbol info by name 0xF009)::

    +-------------+--------+--------+------+----------+-------+
    | entryLength | iGroup | iOffs  | size | dataType | flags |   6 x u32
    +-------------+--------+--------+------+----------+-------+
    | nameLength u16 | typeLength u16 | commentLength u16 |       (lengths without the NUL)
    +----------------+----------------+-------------------+
    | name NUL | type NUL | comment NUL |
    | [attributes: u16 count, per attribute u8 nameLen, u8 valueLen, name NUL, value NUL]
    |  present when flags & ADSSYMBOLFLAG_ATTRIBUTES (TwinCAT 3 extension)]
    | padding to a multiple of 4 (counted in entryLength) |

ADSDATATYPEENTRY (data-type upload 0xF00E, data-type info by name 0xF011)::

    +-------------+---------+------+----------+------+------+----------+-------+
    | entryLength | version | hash | typeHash | size | offs | dataType | flags |   8 x u32
    +-------------+---------+------+----------+------+------+----------+-------+
    | nameLength | typeLength | commentLength | arrayDim | subItems |            5 x u16
    +------------+------------+---------------+----------+----------+
    | name NUL | type NUL | comment NUL |
    | arrayDim x (lBound u32, elements u32) |
    | subItems x ADSDATATYPEENTRY (recursively; offs = member offset) |
    | [attributes as above, when flags & ADSDATATYPEFLAG_ATTRIBUTES]   |
    | [enum infos: u16 count, per value u8 nameLen, name NUL, value[size],
    |  when flags & ADSDATATYPEFLAG_ENUMINFOS]                         |
    | padding to a multiple of 4 |

Upload info: 0xF00C answers ``nSymbols u32, nSymSize u32``; 0xF00F answers six u32: nSymbols,
nSymSize, nDatatypes, nDatatypeSize, nMaxDynSymbols, nUsedDynSymbols.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from fakes.ads.codec import PayloadError
from fakes.ads.constants import (
    ADSDATATYPEFLAG_ATTRIBUTES,
    ADSDATATYPEFLAG_DATAITEM,
    ADSDATATYPEFLAG_DATATYPE,
    ADSDATATYPEFLAG_ENUMINFOS,
    ADSSYMBOLFLAG_ATTRIBUTES,
)
from fakes.softplc.tables import DataTypeEntry, DataTypeMember, Symbol

_SYMBOL_HEAD = struct.Struct("<IIIIIIHHH")
_DT_HEAD = struct.Struct("<IIIIIIIIHHHHH")
_DIM = struct.Struct("<II")
_U16 = struct.Struct("<H")

DATATYPE_ENTRY_VERSION = 1
ENCODING = "latin-1"  # TwinCAT's symbol tables use the Windows code page; names are ASCII


def _text(value: str) -> bytes:
    return value.encode(ENCODING, errors="replace")


def _pad4(data: bytes) -> bytes:
    return data + bytes(-len(data) % 4)


def _encode_attributes(attributes: dict[str, str]) -> bytes:
    parts = [_U16.pack(len(attributes))]
    for name, value in attributes.items():
        raw_name, raw_value = _text(name)[:255], _text(value)[:255]
        parts.append(bytes((len(raw_name), len(raw_value))) + raw_name + b"\0" + raw_value + b"\0")
    return b"".join(parts)


def _decode_attributes(data: bytes, pos: int) -> tuple[dict[str, str], int]:
    _need(data, pos + 2, "attribute count")
    (count,) = _U16.unpack_from(data, pos)
    pos += 2
    out: dict[str, str] = {}
    for _ in range(count):
        _need(data, pos + 2, "attribute lengths")
        name_len, value_len = data[pos], data[pos + 1]
        pos += 2
        _need(data, pos + name_len + value_len + 2, "attribute text")
        name = data[pos : pos + name_len].decode(ENCODING)
        pos += name_len + 1
        out[name] = data[pos : pos + value_len].decode(ENCODING)
        pos += value_len + 1
    return out, pos


def _need(data: bytes, size: int, what: str) -> None:
    if len(data) < size:
        raise PayloadError(f"{what}: {len(data)} bytes, needs at least {size}")


# --- Symbol entries ---------------------------------------------------------------------------


def encode_symbol_entry(symbol: Symbol) -> bytes:
    name, type_name, comment = _text(symbol.name), _text(symbol.type_name), _text(symbol.comment)
    flags = symbol.flags & ~ADSSYMBOLFLAG_ATTRIBUTES
    tail = name + b"\0" + type_name + b"\0" + comment + b"\0"
    if symbol.attributes:
        flags |= ADSSYMBOLFLAG_ATTRIBUTES
        tail += _encode_attributes(symbol.attributes)
    length = _SYMBOL_HEAD.size + len(tail)
    length += -length % 4
    head = _SYMBOL_HEAD.pack(
        length,
        symbol.index_group,
        symbol.index_offset,
        symbol.size,
        symbol.ads_type,
        flags,
        len(name),
        len(type_name),
        len(comment),
    )
    return _pad4(head + tail)


def decode_symbol_entry(data: bytes, pos: int = 0) -> tuple[Symbol, int]:
    """One symbol entry at ``pos``; returns it and the position of the next entry."""
    _need(data, pos + _SYMBOL_HEAD.size, "symbol entry")
    length, ig, io, size, ads_type, flags, n_len, t_len, c_len = _SYMBOL_HEAD.unpack_from(data, pos)
    if length < _SYMBOL_HEAD.size + n_len + t_len + c_len + 3:
        raise PayloadError(f"symbol entry length {length} shorter than its strings")
    _need(data, pos + length, "symbol entry body")
    p = pos + _SYMBOL_HEAD.size
    name = data[p : p + n_len].decode(ENCODING)
    p += n_len + 1
    type_name = data[p : p + t_len].decode(ENCODING)
    p += t_len + 1
    comment = data[p : p + c_len].decode(ENCODING)
    p += c_len + 1
    attributes: dict[str, str] = {}
    if flags & ADSSYMBOLFLAG_ATTRIBUTES:
        attributes, p = _decode_attributes(data[: pos + length], p)
    symbol = Symbol(name, type_name, ig, io, size, ads_type, comment, attributes, flags)
    return symbol, pos + length


def encode_symbol_table(symbols: list[Symbol]) -> bytes:
    return b"".join(encode_symbol_entry(s) for s in symbols)


def decode_symbol_table(data: bytes, count: int) -> list[Symbol]:
    out: list[Symbol] = []
    pos = 0
    for _ in range(count):
        symbol, pos = decode_symbol_entry(data, pos)
        out.append(symbol)
    return out


# --- Data-type entries ------------------------------------------------------------------------


def _type_hash(name: str) -> int:
    """A stable 32-bit hash of a type name (TwinCAT's own hash is opaque to clients)."""
    value = 2166136261
    for byte in name.lower().encode(ENCODING, errors="replace"):
        value = ((value ^ byte) * 16777619) & 0xFFFFFFFF
    return value


def _encode_dt(
    name: str,
    type_name: str,
    comment: str,
    size: int,
    offset: int,
    ads_type: int,
    flags: int,
    dims: tuple[tuple[int, int], ...],
    subs: list[bytes],
    attributes: dict[str, str],
    enum_values: tuple[tuple[str, int], ...],
) -> bytes:
    raw_name, raw_type, raw_comment = _text(name), _text(type_name), _text(comment)
    tail = [raw_name, b"\0", raw_type, b"\0", raw_comment, b"\0"]
    tail += [_DIM.pack(lower & 0xFFFFFFFF, count) for lower, count in dims]
    tail += subs
    if attributes:
        flags |= ADSDATATYPEFLAG_ATTRIBUTES
        tail.append(_encode_attributes(attributes))
    if enum_values:
        flags |= ADSDATATYPEFLAG_ENUMINFOS
        value_size = size if size in (1, 2, 4, 8) else 4
        tail.append(_U16.pack(len(enum_values)))
        for enum_name, value in enum_values:
            raw = _text(enum_name)[:255]
            mask = (1 << (8 * value_size)) - 1
            tail.append(
                bytes((len(raw),)) + raw + b"\0" + (value & mask).to_bytes(value_size, "little")
            )
    body = b"".join(tail)
    length = _DT_HEAD.size + len(body)
    length += -length % 4
    head = _DT_HEAD.pack(
        length,
        DATATYPE_ENTRY_VERSION,
        _type_hash(name),
        _type_hash(type_name),
        size,
        offset,
        ads_type,
        flags,
        len(raw_name),
        len(raw_type),
        len(raw_comment),
        len(dims),
        len(subs),
    )
    return _pad4(head + body)


def _encode_member(member: DataTypeMember) -> bytes:
    return _encode_dt(
        member.name,
        member.type_name,
        member.comment,
        member.size,
        member.offset,
        member.ads_type,
        ADSDATATYPEFLAG_DATAITEM,
        (),
        [],
        member.attributes,
        (),
    )


def encode_datatype_entry(entry: DataTypeEntry) -> bytes:
    flags = (entry.flags | ADSDATATYPEFLAG_DATATYPE) & ~(
        ADSDATATYPEFLAG_ATTRIBUTES | ADSDATATYPEFLAG_ENUMINFOS
    )
    return _encode_dt(
        entry.name,
        entry.base_type,
        entry.comment,
        entry.size,
        0,
        entry.ads_type,
        flags,
        entry.array_dims,
        [_encode_member(m) for m in entry.members],
        entry.attributes,
        entry.enum_values,
    )


@dataclass(frozen=True)
class DecodedDataType:
    """A data-type entry as read back from the wire (sub-items decoded recursively)."""

    name: str
    type_name: str
    comment: str
    size: int
    offset: int
    ads_type: int
    flags: int
    array_dims: tuple[tuple[int, int], ...]
    sub_items: tuple[DecodedDataType, ...]
    attributes: dict[str, str]
    enum_values: tuple[tuple[str, int], ...]


def decode_datatype_entry(data: bytes, pos: int = 0) -> tuple[DecodedDataType, int]:
    _need(data, pos + _DT_HEAD.size, "data-type entry")
    fields = _DT_HEAD.unpack_from(data, pos)
    length, _version, _h, _th, size, offset, ads_type, flags = fields[:8]
    n_len, t_len, c_len, n_dims, n_subs = fields[8:]
    if length < _DT_HEAD.size + n_len + t_len + c_len + 3:
        raise PayloadError(f"data-type entry length {length} shorter than its strings")
    _need(data, pos + length, "data-type entry body")
    end = pos + length
    view = data[:end]
    p = pos + _DT_HEAD.size
    name = view[p : p + n_len].decode(ENCODING)
    p += n_len + 1
    type_name = view[p : p + t_len].decode(ENCODING)
    p += t_len + 1
    comment = view[p : p + c_len].decode(ENCODING)
    p += c_len + 1
    dims: list[tuple[int, int]] = []
    for _ in range(n_dims):
        _need(view, p + _DIM.size, "array dimension")
        lower, count = _DIM.unpack_from(view, p)
        dims.append((lower - (1 << 32) if lower >= 1 << 31 else lower, count))
        p += _DIM.size
    subs: list[DecodedDataType] = []
    for _ in range(n_subs):
        sub, p = decode_datatype_entry(view, p)
        subs.append(sub)
    attributes: dict[str, str] = {}
    if flags & ADSDATATYPEFLAG_ATTRIBUTES:
        attributes, p = _decode_attributes(view, p)
    enums: list[tuple[str, int]] = []
    if flags & ADSDATATYPEFLAG_ENUMINFOS:
        value_size = size if size in (1, 2, 4, 8) else 4
        _need(view, p + 2, "enum count")
        (count,) = _U16.unpack_from(view, p)
        p += 2
        for _ in range(count):
            _need(view, p + 1, "enum name length")
            e_len = view[p]
            p += 1
            _need(view, p + e_len + 1 + value_size, "enum value")
            e_name = view[p : p + e_len].decode(ENCODING)
            p += e_len + 1
            enums.append((e_name, int.from_bytes(view[p : p + value_size], "little", signed=True)))
            p += value_size
    entry = DecodedDataType(
        name,
        type_name,
        comment,
        size,
        offset,
        ads_type,
        flags,
        tuple(dims),
        tuple(subs),
        attributes,
        tuple(enums),
    )
    return entry, end


def encode_datatype_table(entries: list[DataTypeEntry]) -> bytes:
    return b"".join(encode_datatype_entry(e) for e in entries)


# --- Upload info ------------------------------------------------------------------------------


def encode_upload_info(n_symbols: int, symbol_bytes: int) -> bytes:
    return struct.pack("<II", n_symbols, symbol_bytes)


def encode_upload_info2(
    n_symbols: int, symbol_bytes: int, n_datatypes: int, datatype_bytes: int
) -> bytes:
    # No dynamic symbols: the soft PLC has no online-change symbol area.
    return struct.pack("<IIIIII", n_symbols, symbol_bytes, n_datatypes, datatype_bytes, 0, 0)
