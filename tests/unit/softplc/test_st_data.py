"""STRUCT, ENUM, ARRAY (bounds, dimensions, initialisers), GVLs and constants."""

from __future__ import annotations

from pathlib import Path

import pytest

from fakes.softplc import PlcLoadError, PlcRuntimeError
from tests.unit.softplc.stproj import Dut, Gvl, run_main

ST_POINT = Dut("""TYPE ST_Point :
STRUCT
    fX : LREAL := 1.5;
    fY : LREAL;
    fZ : REAL := 0.25;
    nTag : INT := 7;
END_STRUCT
END_TYPE""")

ST_PATH = Dut("""TYPE ST_Path :
STRUCT
    aPts : ARRAY[0..2] OF ST_Point;
    nCount : UINT := 3;
END_STRUCT
END_TYPE""")

E_MODE = Dut("""{attribute 'qualified_only'}
{attribute 'strict'}
TYPE E_Mode :
(
    Idle := 0,
    Run := 10,
    Stop,
    Fault := 100
) UINT;
END_TYPE""")

E_COLOR = Dut("""TYPE E_Color :
(
    Red,
    Green,
    Blue
);
END_TYPE""")


def test_structs_have_member_initial_values_and_copy_by_value(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    stA : ST_Point;
    stB : ST_Point := (fY := 2.0, nTag := 9);
    stPath : ST_Path;
END_VAR""",
        """stA.fY := stA.fY + 1.0;
stPath.aPts[1] := stB;
stB.fX := 100.0;""",
        ST_POINT,
        ST_PATH,
        cycles=1,
    )
    assert rt.read("MAIN.stA") == {"fX": 1.5, "fY": 1.0, "fZ": 0.25, "nTag": 7}
    assert rt.read("MAIN.stB.nTag") == 9
    # the copy in stPath does not alias stB
    assert rt.read("MAIN.stPath.aPts[1].fX") == 1.5
    assert rt.read("MAIN.stPath.aPts[1].fY") == 2.0
    assert rt.read("MAIN.stPath.nCount") == 3


def test_enums_explicit_values_qualified_access_base_type(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    eMode : E_Mode := E_Mode.Run;
    eNext : E_Mode;
    eColor : E_Color := Blue;
    nRaw : UINT;
    bIsRun : BOOL;
END_VAR""",
        """eNext := eMode;
IF eMode = E_Mode.Run THEN
    eNext := E_Mode.Stop;
END_IF
nRaw := eNext;
bIsRun := eMode = E_Mode.Run;
eColor := Green;""",
        E_MODE,
        E_COLOR,
    )
    assert rt.read("MAIN.eMode") == 10
    assert rt.read("MAIN.eNext") == 11
    assert rt.read("MAIN.nRaw") == 11
    assert rt.read("MAIN.bIsRun") is True
    assert rt.read("MAIN.eColor") == 1
    assert rt.model.data_types["E_Mode"].base.name == "UINT"  # type: ignore[union-attr]


def test_qualified_only_enum_rejects_bare_member(tmp_path: Path) -> None:
    with pytest.raises(
        PlcLoadError, match=r"MAIN\.TcPOU:\d+: .*Run must be qualified.*E_Mode\.Run"
    ):
        run_main(tmp_path, "VAR\n e : E_Mode;\nEND_VAR", "e := Run;", E_MODE)


def test_arrays_negative_bounds_multi_dim_and_initialisers(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    aBuf : ARRAY[-2..2] OF INT := [1, 2, 3(7)];
    aM : ARRAY[1..2, 0..2] OF DINT := [1, 2, 3, 4, 5, 6];
    aFill : ARRAY[0..9] OF BYTE := [2(1), 3(5)];
    aNest : ARRAY[0..1] OF ARRAY[0..1] OF INT;
    aPts : ARRAY[1..2] OF ST_Point := [(fX := 3.0), (fY := 4.0, nTag := 1)];
    n : DINT;
    i : INT;
    j : INT;
END_VAR""",
        """aBuf[-2] := aBuf[-2] + 10;
n := aM[2, 1] * 100 + aM[1, 2];
FOR i := 1 TO 2 DO
    FOR j := 0 TO 2 DO
        aM[i, j] := aM[i, j] * 2;
    END_FOR
END_FOR
aNest[1][0] := 5;
aPts[2].fX := aPts[1].fX * 2.0;""",
        ST_POINT,
    )
    assert rt.read("MAIN.aBuf") == [11, 2, 7, 7, 7]
    assert rt.read("MAIN.aBuf[-2]") == 11
    assert rt.read("MAIN.aBuf[2]") == 7
    assert rt.read("MAIN.n") == 503
    assert rt.read("MAIN.aM") == [2, 4, 6, 8, 10, 12]  # row-major, flat
    assert rt.read("MAIN.aM[2, 2]") == 12
    assert rt.read("MAIN.aFill") == [1, 1, 5, 5, 5, 0, 0, 0, 0, 0]
    assert rt.read("MAIN.aNest") == [[0, 0], [5, 0]]
    assert rt.read("MAIN.aPts[1]") == {"fX": 3.0, "fY": 0.0, "fZ": 0.25, "nTag": 7}
    assert rt.read("MAIN.aPts[2].fX") == 6.0
    assert rt.read("MAIN.aPts[2].nTag") == 1


def test_array_index_out_of_bounds_faults_with_location(tmp_path: Path) -> None:
    with pytest.raises(PlcRuntimeError, match=r"MAIN\.TcPOU:\d+: array index 3 outside -2\.\.2"):
        run_main(tmp_path, "VAR\n a : ARRAY[-2..2] OF INT;\n i : INT := 3;\nEND_VAR", "a[i] := 1;")


def test_constant_array_index_out_of_bounds_fails_at_load(tmp_path: Path) -> None:
    with pytest.raises(PlcLoadError, match=r"MAIN\.TcPOU:\d+: index 5 is outside 0\.\.4"):
        run_main(tmp_path, "VAR\n a : ARRAY[0..4] OF INT;\nEND_VAR", "a[5] := 1;")


def test_array_assignment_copies(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    a : ARRAY[0..2] OF INT := [1, 2, 3];
    b : ARRAY[0..2] OF INT;
END_VAR""",
        """b := a;
a[0] := 9;""",
    )
    assert rt.read("MAIN.b") == [1, 2, 3]
    assert rt.read("MAIN.a") == [9, 2, 3]


def test_gvls_qualified_only_and_constants(tmp_path: Path) -> None:
    gvl_q = Gvl(
        "GVL_Q",
        """{attribute 'qualified_only'}
VAR_GLOBAL
    nCount : DINT;
    aSamples : ARRAY[0..GVL_C.cN - 1] OF ST_Point;
END_VAR""",
    )
    gvl_c = Gvl(
        "GVL_C",
        """VAR_GLOBAL CONSTANT
    cN : INT := 4;
    cGain : LREAL := 2.5;
END_VAR
VAR_GLOBAL
    nFree : INT := cN * 2;
END_VAR""",
    )
    rt = run_main(
        tmp_path,
        """VAR CONSTANT
    cLocal : INT := cN + 1;
END_VAR
VAR
    aLoc : ARRAY[1..cLocal] OF INT;
    f : LREAL;
END_VAR""",
        """GVL_Q.nCount := GVL_Q.nCount + 1;
GVL_Q.aSamples[GVL_C.cN - 1].fX := cGain;
nFree := nFree + 1;
aLoc[cLocal] := cLocal;
f := cGain * 2;""",
        gvl_q,
        gvl_c,
        ST_POINT,
        cycles=3,
    )
    assert rt.read("GVL_Q.nCount") == 3
    assert rt.read("GVL_Q.aSamples[3].fX") == 2.5
    assert rt.read("GVL_C.nFree") == 11
    assert rt.read("MAIN.aLoc") == [0, 0, 0, 0, 5]
    assert rt.read("MAIN.f") == 5.0
    assert rt.model.globals[0].qualified_only is True
    consts = {v.name: v for g in rt.model.globals for v in g.vars if v.constant}
    assert consts["cN"].initial == 4


def test_qualified_only_gvl_rejects_bare_name(tmp_path: Path) -> None:
    gvl = Gvl("GVL_Q", "{attribute 'qualified_only'}\nVAR_GLOBAL\n    nCount : DINT;\nEND_VAR")
    with pytest.raises(PlcLoadError, match=r"nCount must be qualified.*GVL_Q\.nCount"):
        run_main(tmp_path, "", "nCount := 1;", gvl)


def test_assignment_to_a_constant_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(PlcLoadError, match=r"MAIN\.TcPOU:9: assignment to the constant cMax"):
        run_main(tmp_path, "VAR CONSTANT\n    cMax : INT := 3;\nEND_VAR", "cMax := 4;")


def test_struct_extends(tmp_path: Path) -> None:
    base = Dut("TYPE ST_Base :\nSTRUCT\n    nId : INT := 4;\nEND_STRUCT\nEND_TYPE")
    derived = Dut(
        "TYPE ST_Derived EXTENDS ST_Base :\nSTRUCT\n    fVal : LREAL;\nEND_STRUCT\nEND_TYPE"
    )
    rt = run_main(
        tmp_path, "VAR\n st : ST_Derived;\nEND_VAR", "st.fVal := st.nId * 2;", base, derived
    )
    assert rt.read("MAIN.st") == {"nId": 4, "fVal": 8.0}


def test_alias_types(tmp_path: Path) -> None:
    alias = Dut("TYPE T_Counts : DINT;\nEND_TYPE")
    arr = Dut("TYPE T_Vec3 : ARRAY[1..3] OF LREAL;\nEND_TYPE")
    rt = run_main(
        tmp_path,
        "VAR\n n : T_Counts;\n v : T_Vec3;\nEND_VAR",
        "n := n + 2147483647 + 1;\nv[3] := 1.0;",
        alias,
        arr,
    )
    assert rt.read("MAIN.n") == -(2**31)
    assert rt.read("MAIN.v") == [0.0, 0.0, 1.0]


def test_enum_variables_start_at_the_first_member_unless_one_is_zero(tmp_path: Path) -> None:
    e_no_zero = Dut("TYPE E_Prio :\n(\n    Low := 3,\n    High := 7\n);\nEND_TYPE")
    e_zero_later = Dut("TYPE E_Z :\n(\n    First := 5,\n    Zero := 0\n);\nEND_TYPE")
    e_default = Dut("TYPE E_D :\n(\n    P := 1,\n    Q := 2\n) := Q;\nEND_TYPE")
    rt = run_main(tmp_path, "VAR\n a : E_Prio;\n b : E_Z;\n c : E_D;\nEND_VAR", "",
                  e_no_zero, e_zero_later, e_default)  # fmt: skip
    assert (rt.read("MAIN.a"), rt.read("MAIN.b"), rt.read("MAIN.c")) == (3, 0, 2)
