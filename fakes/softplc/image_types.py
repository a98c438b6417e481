"""The data-type table of the memory image, and the ADS type ids and symbol flags of a type.

What TwinCAT offers in its data-type upload (index group 0xF00E) and data-type info by name
(0xF011): every type a symbol refers to, dependencies first, structs and function blocks with
their members at byte offsets (base members of EXTENDS included, hidden vtable and interface
pointers left out, as in the .tmc file), arrays with (lower bound, element count) per dimension,
enums with their values, aliases with their base. Elementary and STRING(n) types are listed too,
so a client can look up any member's type by name.
"""

from __future__ import annotations

from fakes.softplc import tables as t
from fakes.softplc.declarations import BIT
from fakes.softplc.layout import Layouts, resolve
from fakes.softplc.model import (
    POINTER_SIZE,
    AliasType,
    ArrayType,
    DataType,
    ElementaryType,
    EnumType,
    PointerType,
    PouKind,
    PouType,
    ReferenceType,
    StringType,
    StructType,
)
from fakes.softplc.tables import DataTypeEntry, DataTypeMember

ADSSYMBOLFLAG_REFERENCETO = 0x0004
ADSSYMBOLFLAG_READONLY = 0x0020
ADSDATATYPEFLAG_DATATYPE = 0x0001

_ADS_TYPE = {
    "BOOL": t.ADST_BIT,
    "BYTE": t.ADST_UINT8,
    "USINT": t.ADST_UINT8,
    "SINT": t.ADST_INT8,
    "WORD": t.ADST_UINT16,
    "UINT": t.ADST_UINT16,
    "INT": t.ADST_INT16,
    "DWORD": t.ADST_UINT32,
    "UDINT": t.ADST_UINT32,
    "DINT": t.ADST_INT32,
    "LWORD": t.ADST_UINT64,
    "ULINT": t.ADST_UINT64,
    "LINT": t.ADST_INT64,
    "REAL": t.ADST_REAL32,
    "LREAL": t.ADST_REAL64,
    "TIME": t.ADST_UINT32,
    "LTIME": t.ADST_UINT64,
    "DATE": t.ADST_UINT32,
    "DT": t.ADST_UINT32,
    "TOD": t.ADST_UINT32,
}
POINTER_ADS_TYPE = t.ADST_UINT32 if POINTER_SIZE == 4 else t.ADST_UINT64


def _is_pointer_like(dt: DataType) -> bool:
    return isinstance(dt, (PointerType, ReferenceType)) or (
        isinstance(dt, PouType) and dt.kind is PouKind.INTERFACE
    )


def ads_type_of(dt: DataType) -> int:
    """The ADSDATATYPEID TwinCAT reports; an array of scalars reports its element's id."""
    dt = resolve(dt)
    if isinstance(dt, EnumType):
        dt = dt.base
    if isinstance(dt, ElementaryType):
        return _ADS_TYPE[dt.name]
    if isinstance(dt, StringType):
        return t.ADST_WSTRING if dt.wide else t.ADST_STRING
    if isinstance(dt, ArrayType):
        return ads_type_of(dt.element)
    if _is_pointer_like(dt):
        return POINTER_ADS_TYPE
    return t.ADST_BIGTYPE


def symbol_flags(dt: DataType, readonly: bool, in_out: bool) -> int:
    flags = ADSSYMBOLFLAG_READONLY if readonly else 0
    if in_out or isinstance(resolve(dt), ReferenceType):
        flags |= ADSSYMBOLFLAG_REFERENCETO
    return flags


def _type_name(dt: DataType) -> str:
    return dt.name


def _entry(layouts: Layouts, dt: DataType) -> DataTypeEntry:
    if dt is BIT:  # TwinCAT's own elementary BIT (here a BOOL the layout packs)
        return DataTypeEntry("BIT", 1, t.ADST_BIT, flags=ADSDATATYPEFLAG_DATATYPE)
    size = layouts.size_align(dt)[0]
    if isinstance(dt, AliasType):
        return DataTypeEntry(
            dt.name,
            size,
            ads_type_of(dt),
            base_type=_type_name(dt.target),
            comment=dt.comment,
            attributes=dict(dt.attributes),
            flags=ADSDATATYPEFLAG_DATATYPE,
        )
    if isinstance(dt, EnumType):
        return DataTypeEntry(
            dt.name,
            size,
            ads_type_of(dt),
            base_type=dt.base.name,
            comment=dt.comment,
            enum_values=tuple(dt.values.items()),
            attributes=dict(dt.attributes),
            flags=ADSDATATYPEFLAG_DATATYPE,
        )
    if isinstance(dt, ArrayType):
        dims = tuple((lo, hi - lo + 1) for lo, hi in dt.dims)
        return DataTypeEntry(
            dt.name,
            size,
            ads_type_of(dt),
            base_type=_type_name(dt.element),
            array_dims=dims,
            flags=ADSDATATYPEFLAG_DATATYPE,
        )
    if isinstance(dt, (StructType, PouType)) and not _is_pointer_like(dt):
        members = []
        for f in layouts.fields(dt):
            if f.hidden or f.type is None or f.decl is None:
                continue
            name = f"REFERENCE TO {f.type.name}" if f.in_out else f.type.name
            members.append(
                DataTypeMember(
                    f.name,
                    name,
                    f.offset,
                    f.size,
                    POINTER_ADS_TYPE if f.in_out else ads_type_of(f.type),
                    comment=f.decl.comment,
                    attributes=dict(f.decl.attributes),
                )
            )
        return DataTypeEntry(
            dt.name,
            size,
            t.ADST_BIGTYPE,
            comment=dt.comment,
            members=tuple(members),
            attributes=dict(dt.attributes),
            flags=ADSDATATYPEFLAG_DATATYPE,
        )
    if isinstance(dt, (PointerType, ReferenceType)):
        return DataTypeEntry(
            dt.name,
            size,
            ads_type_of(dt),
            base_type=_type_name(dt.target),
            flags=ADSDATATYPEFLAG_DATATYPE,
        )
    return DataTypeEntry(dt.name, size, ads_type_of(dt), flags=ADSDATATYPEFLAG_DATATYPE)


def _children(layouts: Layouts, dt: DataType) -> list[DataType]:
    if isinstance(dt, AliasType):
        return [] if dt is BIT else [dt.target]
    if isinstance(dt, EnumType):
        return [dt.base]
    if isinstance(dt, ArrayType):
        return [dt.element]
    if isinstance(dt, (PointerType, ReferenceType)):
        return [dt.target]
    if isinstance(dt, (StructType, PouType)) and not _is_pointer_like(dt):
        out: list[DataType] = []
        for f in layouts.fields(dt):
            if f.type is None:
                continue
            out.append(ReferenceType(f.type) if f.in_out else f.type)
        return out
    return []


def data_type_table(layouts: Layouts, roots: list[DataType]) -> list[DataTypeEntry]:
    """Entries for ``roots`` and every type they use, each once, dependencies first."""
    entries: list[DataTypeEntry] = []
    seen: set[str] = set()
    visiting: set[str] = set()
    stack: list[tuple[DataType, bool]] = [(r, False) for r in reversed(roots)]
    while stack:
        dt, expanded = stack.pop()
        key = dt.name.upper()
        if expanded:
            if key not in seen:
                seen.add(key)
                entries.append(_entry(layouts, dt))
            continue
        if key in seen or key in visiting:
            continue
        visiting.add(key)
        stack.append((dt, True))
        for child in reversed(_children(layouts, dt)):
            ckey = child.name.upper()
            if ckey not in seen and ckey not in visiting:
                stack.append((child, False))
    return entries
