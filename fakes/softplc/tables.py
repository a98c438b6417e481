"""Symbol and data-type tables of a loaded PLC project, and the byte-level image interface.

These records are what TwinCAT's target offers over ADS (symbol upload, data-type upload, memory by
index group and offset). The ADS server (``fakes.ads``) serves them; it never looks inside the
compiler. Names compare case-insensitively, as in TwinCAT.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

# Index groups of the PLC runtime's memory areas (TwinCAT 3, port 851).
IG_PLC_MEMORY = 0x4040  # internal variables: GVLs and program instances
IG_INPUTS = 0xF020  # process image inputs (AT %I*)
IG_OUTPUTS = 0xF030  # process image outputs (AT %Q*)

# ADS data type ids (ADSDATATYPEID) as carried in symbol and data-type entries.
ADST_VOID = 0
ADST_INT8 = 16
ADST_UINT8 = 17
ADST_INT16 = 2
ADST_UINT16 = 18
ADST_INT32 = 3
ADST_UINT32 = 19
ADST_INT64 = 20
ADST_UINT64 = 21
ADST_REAL32 = 4
ADST_REAL64 = 5
ADST_STRING = 30
ADST_WSTRING = 31
ADST_BIT = 33
ADST_BIGTYPE = 65  # structs, arrays, FBs, enums of user types


@dataclass(frozen=True)
class Symbol:
    """One entry of the symbol table (what symbol upload lists, and what handles resolve to).

    The table lists top-level symbols (``GVL_Ads.stStatus``, ``MAIN.fbCtrl``) and, for lookup by
    name, every member or element path below them resolves to a derived ``Symbol`` too
    (``MAIN.fbCtrl.fOut``, ``GVL_Ads.aSamples[3].fFz``).
    """

    name: str  # full name as declared, e.g. "GVL_Ads.stStatus"
    type_name: str  # e.g. "ST_Status", "LREAL", "ARRAY [0..2047] OF ST_Sample", "STRING(80)"
    index_group: int  # IG_PLC_MEMORY, IG_INPUTS or IG_OUTPUTS
    index_offset: int  # byte offset inside that area
    size: int  # bytes
    ads_type: int  # ADST_* id
    comment: str = ""
    attributes: dict[str, str] = field(default_factory=dict)
    flags: int = 0  # ADSSYMBOLFLAG_* bits (persistent, bit value, reference, type guid...)


@dataclass(frozen=True)
class DataTypeMember:
    name: str
    type_name: str
    offset: int  # bytes from the start of the enclosing type
    size: int
    ads_type: int
    comment: str = ""
    attributes: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class DataTypeEntry:
    """One entry of the data-type table (data-type upload / data-type info by name)."""

    name: str
    size: int
    ads_type: int
    base_type: str = ""  # alias/enum base, array element type, "" for structs
    comment: str = ""
    members: tuple[DataTypeMember, ...] = ()  # structs and FBs, in layout order
    array_dims: tuple[tuple[int, int], ...] = ()  # (lower bound, element count) per dimension
    enum_values: tuple[tuple[str, int], ...] = ()
    attributes: dict[str, str] = field(default_factory=dict)
    flags: int = 0


class ImageError(Exception):
    """A memory or symbol access the target refuses; ``ads_error`` is the ADS result code."""

    def __init__(self, ads_error: int, message: str) -> None:
        super().__init__(message)
        self.ads_error = ads_error


class PlcImage(Protocol):
    """What the ADS server needs from a running PLC: bytes by area and offset, and the tables.

    Reads serialise the live values at the moment of the call; writes take effect before the next
    cycle starts (the caller holds the runtime between cycles). Errors raise ``ImageError`` with
    the ADS code TwinCAT returns (0x702 bad group, 0x703 bad offset, 0x705 bad size,
    0x710 symbol not found, 0x706 invalid data such as a write to a reference).
    """

    def symbols(self) -> list[Symbol]:
        """Top-level symbols in upload order."""
        ...

    def data_types(self) -> list[DataTypeEntry]:
        """Every user and derived type a symbol refers to (upload order: dependencies first)."""
        ...

    def lookup(self, name: str) -> Symbol:
        """A symbol or a member/element path below one; raises ImageError(0x710)."""
        ...

    def data_type(self, name: str) -> DataTypeEntry:
        """A data type by name; raises ImageError(0x710)."""
        ...

    def read_bytes(self, index_group: int, index_offset: int, length: int) -> bytes: ...

    def write_bytes(self, index_group: int, index_offset: int, data: bytes) -> None: ...

    @property
    def symbol_version(self) -> int:
        """Changes whenever the symbol table changes (a new program was loaded)."""
        ...
