"""TwinCAT's BIT type, as Beckhoff documents it (InfoSys "BIT"): only for single members of a
STRUCT or variables of a FUNCTION_BLOCK, TRUE or FALSE like a BOOL, one bit of memory, BIT members
declared one after another consolidated into bytes (Tc3_BA2_Common's ST_BA_Byte, eight BITs, is
one byte); the sizes and bytes below are what the process image and ADS see."""

from __future__ import annotations

from pathlib import Path

import pytest

from fakes.softplc import PlcLoadError, Runtime
from tests.unit.softplc.stproj import Dut, Gvl, Pou, run_main

ST_BYTE = Dut("""TYPE ST_BA_Byte :
STRUCT
    bBit1 : BIT;
    bBit2 : BIT;
    bBit3 : BIT;
    bBit4 : BIT;
    bBit5 : BIT;
    bBit6 : BIT;
    bBit7 : BIT;
    bBit8 : BIT;
END_STRUCT
END_TYPE""")
ST_MIX = Dut("""TYPE ST_Mix :
STRUCT
    nA : INT;
    bX : BIT;
    bW : BIT;
    nB : BYTE;
    bZ : BIT;
END_STRUCT
END_TYPE""")
ST_NINE = Dut("""TYPE ST_Nine :
STRUCT
    b1 : BIT; b2 : BIT; b3 : BIT; b4 : BIT; b5 : BIT; b6 : BIT; b7 : BIT; b8 : BIT;
    b9 : BIT;
    f : LREAL;
END_STRUCT
END_TYPE""")
FB_FLAGS = Pou(
    """FUNCTION_BLOCK FB_Flags
VAR_INPUT
    bOn : BIT;
END_VAR
VAR_OUTPUT
    bOut : BIT;
    bInv : BIT;
END_VAR
VAR
    nCount : INT;
END_VAR""",
    "bOut := bOn;\nbInv := NOT bOn;\nIF bOut THEN\n    nCount := nCount + 1;\nEND_IF",
)

DECL = """VAR
    stByte : ST_BA_Byte;
    stMix : ST_Mix;
    stNine : ST_Nine;
    fbFlags : FB_Flags;
    aSize : ARRAY[1..3] OF UDINT;
    bAll : BOOL;
END_VAR"""
BODY = """aSize[1] := SIZEOF(stByte);
aSize[2] := SIZEOF(stMix);
aSize[3] := SIZEOF(stNine);
stByte.bBit1 := TRUE;
stByte.bBit3 := stByte.bBit1 AND NOT stByte.bBit2;
stByte.bBit8 := TRUE;
stMix.nA := -1;
stMix.bW := TRUE;
stMix.nB := 16#5A;
stMix.bZ := stMix.bW;
stNine.b9 := TRUE;
stNine.f := 1.0;
fbFlags(bOn := TRUE);
bAll := fbFlags.bOut AND NOT fbFlags.bInv;"""


def _run(tmp_path: Path) -> Runtime:
    return run_main(tmp_path, DECL, BODY, ST_BYTE, ST_MIX, ST_NINE, FB_FLAGS)


def test_bit_members_are_booleans_of_their_own(tmp_path: Path) -> None:
    rt = _run(tmp_path)
    assert rt.read("MAIN.stByte") == {"bBit1": True, "bBit2": False, "bBit3": True,
                                      "bBit4": False, "bBit5": False, "bBit6": False,
                                      "bBit7": False, "bBit8": True}  # fmt: skip
    assert rt.read("MAIN.stMix") == {"nA": -1, "bX": False, "bW": True, "nB": 0x5A, "bZ": True}
    assert rt.read("MAIN.bAll") is True
    assert rt.read("MAIN.fbFlags.nCount") == 1


def test_consecutive_bits_share_bytes(tmp_path: Path) -> None:
    rt = _run(tmp_path)
    # eight BITs: one byte; INT, two BITs in byte 2, BYTE at 3, one BIT in byte 4, padded to
    # INT's 2: 6; nine BITs take two bytes and the LREAL after them sits at 8: 16
    assert rt.read("MAIN.aSize") == [1, 6, 16]
    lay = rt.image.layouts
    mix = {f.name: (f.offset, f.bit) for f in lay.fields(lay.named("ST_Mix"))}
    assert mix == {"nA": (0, None), "bX": (2, 0), "bW": (2, 1), "nB": (3, None), "bZ": (4, 0)}
    nine = {f.name: (f.offset, f.bit) for f in lay.fields(lay.named("ST_Nine"))}
    assert nine["b8"] == (0, 7) and nine["b9"] == (1, 0) and nine["f"] == (8, None)


def test_the_image_holds_the_packed_bits(tmp_path: Path) -> None:
    rt = _run(tmp_path)
    image = rt.image
    sym = image.lookup("MAIN.stByte")
    assert sym.size == 1
    assert image.read_bytes(sym.index_group, sym.index_offset, 1) == bytes([0b1000_0101])
    mix = image.lookup("MAIN.stMix")
    assert mix.size == 6
    assert image.read_bytes(mix.index_group, mix.index_offset, 6) == bytes(
        [0xFF, 0xFF, 0b10, 0x5A, 0b1, 0]
    )
    image.write_bytes(sym.index_group, sym.index_offset, bytes([0b0100_0010]))  # an ADS write
    assert rt.read("MAIN.stByte.bBit2") is True and rt.read("MAIN.stByte.bBit7") is True
    assert rt.read("MAIN.stByte.bBit1") is False and rt.read("MAIN.stByte.bBit8") is False
    with pytest.raises(Exception, match="is a BIT"):  # no byte of its own to read by name
        image.lookup("MAIN.stByte.bBit1")


def test_the_data_type_table_lists_bit_members(tmp_path: Path) -> None:
    from fakes.softplc import tables as t
    from fakes.softplc.image_types import data_type_table

    rt = _run(tmp_path)
    lay = rt.image.layouts
    entries = {e.name: e for e in data_type_table(lay, [lay.named("ST_Mix")])}
    members = {m.name: (m.type_name, m.offset, m.ads_type) for m in entries["ST_Mix"].members}
    assert members["bW"] == ("BIT", 2, t.ADST_BIT) and members["nB"][1] == 3
    assert entries["BIT"].size == 1 and entries["ST_Mix"].size == 6


@pytest.mark.parametrize(
    ("where", "extra"),
    [
        ("VAR_IN_OUT\n    b : BIT;\nEND_VAR", ()),
        ("VAR_TEMP\n    b : BIT;\nEND_VAR", ()),
        ("VAR\n    a : ARRAY[1..8] OF BIT;\nEND_VAR", ()),
        ("VAR\n    p : POINTER TO BIT;\nEND_VAR", ()),
    ],
)
def test_bit_outside_a_struct_or_fb_member_is_a_load_error(
    tmp_path: Path, where: str, extra: tuple[object, ...]
) -> None:
    fb = Pou("FUNCTION_BLOCK FB_Bad\n" + where, ";")
    with pytest.raises(PlcLoadError, match=r"FB_Bad\.TcPOU:\d+: .*BIT.*use BOOL"):
        run_main(tmp_path, "VAR\n    fb : FB_Bad;\nEND_VAR", "fb();", fb)


def test_a_global_bit_is_a_load_error(tmp_path: Path) -> None:
    gvl = Gvl("GVL_Bits", "VAR_GLOBAL\n    bFlag : BIT;\nEND_VAR")
    with pytest.raises(PlcLoadError, match=r"GVL_Bits\.TcGVL:\d+: bFlag : BIT in VAR_GLOBAL"):
        run_main(tmp_path, "VAR\nEND_VAR", ";", gvl)


def test_a_program_bit_is_a_load_error(tmp_path: Path) -> None:
    with pytest.raises(PlcLoadError, match=r"MAIN\.b \(MAIN\.TcPOU:\d+\): BIT outside a STRUCT"):
        run_main(tmp_path, "VAR\n    b : BIT;\nEND_VAR", "b := TRUE;")


@pytest.mark.parametrize(
    ("pou", "owner"),
    [
        (Pou("FUNCTION F_Bits : INT\nVAR_INPUT\n    b : BIT;\nEND_VAR", "F_Bits := 1;"),
         r"FUNCTION F_Bits: b : BIT"),
        (Pou("FUNCTION F_Bits : INT\nVAR\n    b : BIT;\nEND_VAR", "F_Bits := 1;"),
         r"FUNCTION F_Bits: b : BIT"),
        (Pou("FUNCTION F_Bits : BIT\n", "F_Bits := TRUE;"), r"FUNCTION F_Bits : BIT"),
        (Pou("FUNCTION_BLOCK F_Bits", ";",
             methods=[("METHOD M : INT\nVAR_OUTPUT\n    b : BIT;\nEND_VAR", "M := 1;")]),
         r"METHOD F_Bits\.M: b : BIT"),
        (Pou("FUNCTION_BLOCK F_Bits", ";",
             methods=[("METHOD M : INT\nVAR\n    b : BIT;\nEND_VAR", "M := 1;")]),
         r"METHOD F_Bits\.M: b : BIT"),
    ],
)  # fmt: skip
def test_a_bit_in_a_function_or_method_is_a_load_error(
    tmp_path: Path, pou: Pou, owner: str
) -> None:
    # not a member of a STRUCT or FUNCTION_BLOCK: TwinCAT rejects it; the error names file:line
    with pytest.raises(PlcLoadError, match=rf"F_Bits\.TcPOU:\d+: {owner}.*use BOOL"):
        run_main(tmp_path, "VAR\nEND_VAR", ";", pou)
