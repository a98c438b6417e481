"""UNION types: every member at offset 0 of the same bytes, as Beckhoff's documentation of UNION
shows (an assignment to one member changes what the others read; the size is the largest
member's); elementary, STRING and array members."""

from __future__ import annotations

from pathlib import Path

import pytest

from fakes.softplc import PlcLoadError
from tests.unit.softplc.stproj import Dut, run_main

U_NAME = Dut("""TYPE U_Name :
UNION
    fA : LREAL;
    nB : LINT;
    nC : WORD;
END_UNION
END_TYPE""")
U_2BYTE = Dut("""TYPE U_2Byte :
UNION
    nUINT : UINT;
    a2Byte : ARRAY[1..2] OF BYTE;
    sText : STRING(1);
END_UNION
END_TYPE""")


def test_an_assignment_to_one_member_changes_the_others(tmp_path: Path) -> None:
    # Beckhoff's sample 1: uName.fA := 1 gives nB = 16#3FF0000000000000 and nC = 0
    rt = run_main(tmp_path, "VAR\n    uName : U_Name;\n    nSize : UDINT;\nEND_VAR",
                  "uName.fA := 1;\nnSize := SIZEOF(uName);", U_NAME)  # fmt: skip
    assert rt.read("MAIN.uName") == {"fA": 1.0, "nB": 0x3FF0000000000000, "nC": 0}
    assert rt.read("MAIN.nSize") == 8


def test_array_and_string_members_overlay_the_same_bytes(tmp_path: Path) -> None:
    decl = ("VAR\n    u : U_2Byte;\n    u2 : U_2Byte;\n    aTrace : ARRAY[1..4] OF UINT;\n"
            "    nSum : UINT;\n    b : BYTE;\nEND_VAR")  # fmt: skip
    body = """u.nUINT := 5;
aTrace[1] := u.a2Byte[1] + 256 * u.a2Byte[2];
u.nUINT := 256;
aTrace[2] := u.a2Byte[2];
u.a2Byte[1] := 16#34;
u.a2Byte[2] := 16#12;
aTrace[3] := u.nUINT;
u2 := u;
u.nUINT := 0;
aTrace[4] := u2.nUINT;
FOR b := 1 TO 2 DO
    nSum := nSum + u2.a2Byte[b];
END_FOR
u.sText := 'A';"""
    rt = run_main(tmp_path, decl, body, U_2BYTE)
    assert rt.read("MAIN.aTrace") == [5, 1, 0x1234, 0x1234]  # u2 := u copies the bytes
    assert rt.read("MAIN.nSum") == 0x34 + 0x12
    assert rt.read("MAIN.u") == {"nUINT": 0x41, "a2Byte": [0x41, 0], "sText": "A"}


def test_a_union_variable_takes_an_initial_value_for_a_member(tmp_path: Path) -> None:
    rt = run_main(tmp_path, "VAR\n    u : U_Name := (nC := 16#FFFF);\nEND_VAR", ";", U_NAME)
    assert rt.read("MAIN.u.nB") == 0xFFFF and rt.read("MAIN.u.nC") == 0xFFFF
    rt.write("MAIN.u.nB", -1)
    assert rt.read("MAIN.u.nC") == 0xFFFF and rt.read("MAIN.u.fA") != rt.read("MAIN.u.fA")  # NaN


def test_a_member_the_union_cannot_overlay_is_a_load_error(tmp_path: Path) -> None:
    point = Dut("TYPE ST_P :\nSTRUCT\n    x : INT;\nEND_STRUCT\nEND_TYPE")
    bad = Dut("TYPE U_Bad :\nUNION\n    n : DINT;\n    st : ST_P;\nEND_UNION\nEND_TYPE")
    with pytest.raises(
        PlcLoadError, match=r"U_Bad\.TcDUT:\d+: UNION U_Bad: member st of type ST_P"
    ):
        run_main(tmp_path, "VAR\n    u : U_Bad;\nEND_VAR", ";", point, bad)


def test_the_memory_image_holds_the_unions_bytes(tmp_path: Path) -> None:
    # what an ADS client reads and writes: the same 8 bytes, whichever member it names
    rt = run_main(tmp_path, "VAR\n    uName : U_Name;\nEND_VAR", "uName.fA := 1;", U_NAME)
    sym = rt.image.lookup("MAIN.uName")
    assert sym.size == 8
    data = rt.image.read_bytes(sym.index_group, sym.index_offset, 8)
    assert data == (0x3FF0000000000000).to_bytes(8, "little")
    rt.image.write_bytes(sym.index_group, sym.index_offset, (7).to_bytes(8, "little"))
    assert rt.read("MAIN.uName.nC") == 7 and rt.read("MAIN.uName.nB") == 7
