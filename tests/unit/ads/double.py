"""A small hand-laid PLC image (the ``PlcImage`` protocol) for testing the ADS server alone.

Layout (pack mode 1, as the ADS-exchanged structs of the cell):
    0x4040 @0    GVL_Test.nCounter   UDINT
    0x4040 @4    GVL_Test.fValue     LREAL
    0x4040 @12   GVL_Test.bFlag      BOOL
    0x4040 @13   GVL_Test.stStatus   ST_Status {nState INT @0, fPos LREAL @2, bOk BOOL @10} (11)
    0x4040 @24   GVL_Test.aValues    ARRAY [0..9] OF INT (20)
    0x4040 @44   GVL_Test.sText      STRING(80) (81)
    0xF020 @0    GVL_IO.nInput       DINT
    0xF030 @0    GVL_IO.nOutput      DINT
"""

from __future__ import annotations

import re
import struct

from fakes.softplc.tables import (
    ADST_BIGTYPE,
    ADST_BIT,
    ADST_INT16,
    ADST_INT32,
    ADST_REAL64,
    ADST_STRING,
    ADST_UINT32,
    IG_INPUTS,
    IG_OUTPUTS,
    IG_PLC_MEMORY,
    DataTypeEntry,
    DataTypeMember,
    ImageError,
    Symbol,
)

STATUS = DataTypeEntry(
    "ST_Status",
    11,
    ADST_BIGTYPE,
    members=(
        DataTypeMember("nState", "INT", 0, 2, ADST_INT16, "state code"),
        DataTypeMember("fPos", "LREAL", 2, 8, ADST_REAL64, "position [m]"),
        DataTypeMember("bOk", "BOOL", 10, 1, ADST_BIT),
    ),
    attributes={"pack_mode": "1"},
)
ARRAY = DataTypeEntry("ARRAY [0..9] OF INT", 20, ADST_INT16, base_type="INT", array_dims=((0, 10),))
E_MODE = DataTypeEntry(
    "E_Mode", 2, ADST_INT16, base_type="INT", enum_values=(("Idle", 0), ("Run", 1), ("Fault", -1))
)

SYMBOLS = [
    Symbol("GVL_Test.nCounter", "UDINT", IG_PLC_MEMORY, 0, 4, ADST_UINT32, "cycle counter"),
    Symbol("GVL_Test.fValue", "LREAL", IG_PLC_MEMORY, 4, 8, ADST_REAL64),
    Symbol("GVL_Test.bFlag", "BOOL", IG_PLC_MEMORY, 12, 1, ADST_BIT),
    Symbol("GVL_Test.stStatus", "ST_Status", IG_PLC_MEMORY, 13, 11, ADST_BIGTYPE),
    Symbol("GVL_Test.aValues", "ARRAY [0..9] OF INT", IG_PLC_MEMORY, 24, 20, ADST_INT16),
    Symbol("GVL_Test.sText", "STRING(80)", IG_PLC_MEMORY, 44, 81, ADST_STRING),
    Symbol("GVL_IO.nInput", "DINT", IG_INPUTS, 0, 4, ADST_INT32, attributes={"TcLinkTo": "x"}),
    Symbol("GVL_IO.nOutput", "DINT", IG_OUTPUTS, 0, 4, ADST_INT32),
]
AREA_BYTES = {IG_PLC_MEMORY: 128, IG_INPUTS: 16, IG_OUTPUTS: 16}


class DoubleImage:
    """Byte areas plus the tables above; ``tick`` plays the PLC program (counts cycles)."""

    def __init__(self) -> None:
        self.areas = {group: bytearray(size) for group, size in AREA_BYTES.items()}
        self._by_name = {s.name.lower(): s for s in SYMBOLS}
        self.version = 1

    def tick(self) -> None:
        counter = struct.unpack_from("<I", self.areas[IG_PLC_MEMORY], 0)[0]
        struct.pack_into("<I", self.areas[IG_PLC_MEMORY], 0, (counter + 1) & 0xFFFFFFFF)

    def symbols(self) -> list[Symbol]:
        return list(SYMBOLS)

    def data_types(self) -> list[DataTypeEntry]:
        return [STATUS, ARRAY, E_MODE]

    def lookup(self, name: str) -> Symbol:
        key = name.lower()
        if key in self._by_name:
            return self._by_name[key]
        base = self._by_name.get("gvl_test.ststatus")
        assert base is not None
        for member in STATUS.members:
            if key == f"gvl_test.ststatus.{member.name.lower()}":
                return Symbol(
                    f"{base.name}.{member.name}",
                    member.type_name,
                    base.index_group,
                    base.index_offset + member.offset,
                    member.size,
                    member.ads_type,
                )
        match = re.fullmatch(r"gvl_test\.avalues\[(\d+)\]", key)
        if match and int(match.group(1)) < 10:
            index = int(match.group(1))
            return Symbol(name, "INT", IG_PLC_MEMORY, 24 + 2 * index, 2, ADST_INT16)
        raise ImageError(0x710, f"symbol {name!r} not found")

    def data_type(self, name: str) -> DataTypeEntry:
        for entry in self.data_types():
            if entry.name.lower() == name.lower():
                return entry
        raise ImageError(0x710, f"data type {name!r} not found")

    def _area(self, group: int) -> bytearray:
        area = self.areas.get(group)
        if area is None:
            raise ImageError(0x702, f"index group 0x{group:X} not served")
        return area

    def read_bytes(self, index_group: int, index_offset: int, length: int) -> bytes:
        area = self._area(index_group)
        if index_offset > len(area):
            raise ImageError(0x703, "offset beyond the area")
        if index_offset + length > len(area):
            raise ImageError(0x705, "read beyond the area")
        return bytes(area[index_offset : index_offset + length])

    def write_bytes(self, index_group: int, index_offset: int, data: bytes) -> None:
        area = self._area(index_group)
        if index_offset > len(area):
            raise ImageError(0x703, "offset beyond the area")
        if index_offset + len(data) > len(area):
            raise ImageError(0x705, "write beyond the area")
        area[index_offset : index_offset + len(data)] = data

    @property
    def symbol_version(self) -> int:
        return self.version
