"""Less common constructs: struct values through functions, method outputs, interface
properties, arrays of FBs and strings, pointer misuse."""

from __future__ import annotations

from pathlib import Path

import pytest

from fakes.softplc import PlcLoadError
from tests.unit.softplc.stproj import Dut, Itf, Pou, run_main

ST_VEC = Dut("TYPE ST_Vec :\nSTRUCT\n    x : LREAL;\n    y : LREAL;\nEND_STRUCT\nEND_TYPE")


def test_structs_pass_by_value_into_and_out_of_functions(tmp_path: Path) -> None:
    f_scale = Pou(
        """FUNCTION F_Scale : ST_Vec
VAR_INPUT
    v : ST_Vec;
    k : LREAL;
END_VAR""",
        """v.x := v.x * k;   // a copy: the caller's struct is not changed
v.y := v.y * k;
F_Scale := v;""",
    )
    rt = run_main(tmp_path, "VAR\n a : ST_Vec := (x := 1.0, y := 2.0);\n b : ST_Vec;\nEND_VAR",
                  "b := F_Scale(a, 3.0);", ST_VEC, f_scale)  # fmt: skip
    assert rt.read("MAIN.a") == {"x": 1.0, "y": 2.0}
    assert rt.read("MAIN.b") == {"x": 3.0, "y": 6.0}


def test_method_outputs_and_named_method_arguments(tmp_path: Path) -> None:
    decl = "FUNCTION_BLOCK FB_Div\nVAR\n    nCalls : INT;\nEND_VAR"
    fb = Pou(
        decl,
        "",
        methods=[
            (
                """METHOD DivMod : BOOL
VAR_INPUT
    a : DINT;
    b : DINT;
END_VAR
VAR_OUTPUT
    q : DINT;
    r : DINT;
END_VAR""",
                """nCalls := nCalls + 1;
IF b = 0 THEN
    DivMod := FALSE;
    RETURN;
END_IF
q := a / b;
r := a MOD b;
DivMod := TRUE;""",
            )
        ],
    )
    rt = run_main(tmp_path, "VAR\n fb : FB_Div;\n bOk, bZero : BOOL;\n q, r : DINT;\nEND_VAR",
                  "bOk := fb.DivMod(a := -17, b := 5, q => q, r => r);\n"
                  "bZero := fb.DivMod(a := 1, b := 0);", fb)  # fmt: skip
    assert (rt.read("MAIN.bOk"), rt.read("MAIN.q"), rt.read("MAIN.r")) == (True, -3, -2)
    assert rt.read("MAIN.bZero") is False
    assert rt.read("MAIN.fb.nCalls") == 2


def test_interface_properties_and_arrays_of_fbs(tmp_path: Path) -> None:
    itf = Itf("INTERFACE I_Gain", ["METHOD Apply : LREAL\nVAR_INPUT\n    f : LREAL;\nEND_VAR"])
    fb = Pou("FUNCTION_BLOCK FB_Gain IMPLEMENTS I_Gain\nVAR_INPUT\n    fK : LREAL := 1.0;\n"
             "END_VAR\nVAR_OUTPUT\n    nCalls : INT;\nEND_VAR", "nCalls := nCalls + 1;",
             methods=[("METHOD Apply : LREAL\nVAR_INPUT\n    f : LREAL;\nEND_VAR",
                       "Apply := f * fK;")],
             props=[("PROPERTY K : LREAL", "K := fK;", "fK := K;")])  # fmt: skip
    rt = run_main(
        tmp_path,
        """VAR
    aFb : ARRAY[1..3] OF FB_Gain;
    itf : I_Gain;
    i : INT;
    f : LREAL := 1.0;
    fK2 : LREAL;
    aNames : ARRAY[0..1] OF STRING(4) := ['ab', 'cdefgh'];
END_VAR""",
        """FOR i := 1 TO 3 DO
    aFb[i].K := INT_TO_LREAL(i);
    aFb[i]();
    itf := aFb[i];
    f := itf.Apply(f);
END_FOR
fK2 := aFb[2].K;""",
        fb,
        itf,
    )
    assert rt.read("MAIN.f") == 6.0
    assert rt.read("MAIN.fK2") == 2.0
    assert [rt.read(f"MAIN.aFb[{i}].nCalls") for i in (1, 2, 3)] == [1, 1, 1]
    assert rt.read("MAIN.aNames") == ["ab", "cdef"]


def test_moving_a_pointer_off_a_scalar_variable_faults(tmp_path: Path) -> None:
    # TwinCAT would point into whatever follows n; the soft PLC stops the cycle instead
    from fakes.softplc import PlcRuntimeError

    with pytest.raises(PlcRuntimeError, match=r"MAIN\.TcPOU:\d+: pointer arithmetic outside"):
        run_main(tmp_path, "VAR\n n : INT;\n p : POINTER TO INT;\nEND_VAR", "p := ADR(n) + 2;")


def test_adr_of_a_function_local_is_rejected(tmp_path: Path) -> None:
    f = Pou("FUNCTION F_X : INT\nVAR\n    n : INT;\n    p : POINTER TO INT;\nEND_VAR",
            "p := ADR(n);\nF_X := n;")  # fmt: skip
    with pytest.raises(PlcLoadError, match=r"F_X\.TcPOU:\d+: ADR of .*move the variable"):
        run_main(tmp_path, "VAR\n n : INT;\nEND_VAR", "n := F_X();", f)


def test_enum_to_string_and_case_on_unqualified_members(tmp_path: Path) -> None:
    e = Dut("TYPE E_Light :\n(\n    Off,\n    Red := 5,\n    Green\n) DINT;\nEND_TYPE")
    rt = run_main(tmp_path, "VAR\n e : E_Light := Green;\n n : DINT;\nEND_VAR",
                  "CASE e OF\n    Off: n := 1;\n    Red, Green: n := 2;\nEND_CASE", e)  # fmt: skip
    assert rt.read("MAIN.n") == 2
    assert rt.read("MAIN.e") == 6


def test_nested_array_initialisers_enum_ranges_and_calls_in_loop_conditions(
    tmp_path: Path,
) -> None:
    e = Dut("TYPE E_L :\n(\n    A,\n    B,\n    C,\n    D\n);\nEND_TYPE")
    f = Pou("FUNCTION F_Next : BOOL\nVAR_INPUT\n    n : INT;\nEND_VAR\nVAR_OUTPUT\n"
            "    nOut : INT;\nEND_VAR\nVAR\n    _ret : INT;\nEND_VAR",
            "_ret := n + 1;\nnOut := _ret;\nF_Next := nOut < 5;")  # fmt: skip
    rt = run_main(
        tmp_path,
        """VAR
    aa : ARRAY[1..3] OF ARRAY[1..2] OF INT := [[1, 2], [3, 4], [5, 6]];
    bLess : BOOL;
    e : E_L := E_L.C;
    nCase : INT;
    n : INT;
    nLoops : INT;
END_VAR""",
        """bLess := 'abc' < 'abd';
CASE e OF
    E_L.A..E_L.B: nCase := 1;
    E_L.C..E_L.D: nCase := 2;
END_CASE
n := 0;
WHILE F_Next(n, nOut => n) DO
    nLoops := nLoops + 1;
END_WHILE""",
        e,
        f,
    )
    assert rt.read("MAIN.aa") == [[1, 2], [3, 4], [5, 6]]
    assert rt.read("MAIN.bLess") is True
    assert rt.read("MAIN.nCase") == 2
    assert (rt.read("MAIN.n"), rt.read("MAIN.nLoops")) == (5, 4)


def test_this_method_calls_interface_inputs_and_fbs_inside_structs(tmp_path: Path) -> None:
    itf = Itf("INTERFACE I_Src", ["METHOD Get : LREAL"])
    src = Pou("FUNCTION_BLOCK FB_Src IMPLEMENTS I_Src\nVAR\n    f : LREAL := 2.0;\nEND_VAR", "",
              methods=[("METHOD Get : LREAL", "Get := THIS^.f * 2.0;"),
                       ("METHOD Twice : LREAL", "Twice := THIS^.Get() * 2.0;")])  # fmt: skip
    user = Pou("FUNCTION_BLOCK FB_User\nVAR_INPUT\n    iSrc : I_Src;\nEND_VAR\nVAR_OUTPUT\n"
               "    fOut : LREAL;\nEND_VAR\nVAR\n    refG : REFERENCE TO DINT;\nEND_VAR",
               "IF iSrc <> 0 THEN\n    fOut := iSrc.Get();\nEND_IF\nrefG REF= GVL_X.nG;\n"
               "refG := refG + 1;")  # fmt: skip
    from tests.unit.softplc.stproj import Gvl

    gvl = Gvl("GVL_X", "VAR_GLOBAL\n    nG : DINT;\n    aSt : ARRAY[0..1] OF ST_Box;\nEND_VAR")
    box = Dut("TYPE ST_Box :\nSTRUCT\n    fbT : TON;\n    s : STRING(10) := 'box';\n"
              "END_STRUCT\nEND_TYPE")  # fmt: skip
    rt = run_main(
        tmp_path,
        """VAR
    fbS : FB_Src;
    fbU : FB_User;
    f2 : LREAL;
    n : UDINT;
    nLen : INT;
END_VAR""",
        """fbU(iSrc := fbS);
f2 := fbS.Twice();
n := LREAL_TO_UDINT(2.5);
GVL_X.aSt[1].fbT(IN := TRUE, PT := T#1MS);
nLen := LEN(GVL_X.aSt[0].s);""",
        itf,
        src,
        user,
        gvl,
        box,
        cycles=3,
    )
    assert (rt.read("MAIN.fbU.fOut"), rt.read("MAIN.f2")) == (4.0, 8.0)
    assert rt.read("MAIN.n") == 3
    assert rt.read("GVL_X.nG") == 3
    assert rt.read("GVL_X.aSt[1].fbT.Q") is True
    assert rt.read("MAIN.nLen") == 3


def test_memset_and_memcpy_of_whole_variables(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    a : ST_Vec := (x := 1.0, y := 2.0);
    b : ST_Vec;
    aN : ARRAY[0..3] OF INT := [1, 2, 3, 4];
    aM : ARRAY[0..3] OF INT;
    n : DINT := 7;
END_VAR""",
        """MEMCPY(ADR(b), ADR(a), SIZEOF(b));
MEMCPY(ADR(aM), ADR(aN), SIZEOF(aM));
MEMSET(ADR(a), 0, SIZEOF(a));
MEMSET(ADR(n), 0, SIZEOF(n));""",
        ST_VEC,
    )
    assert rt.read("MAIN.b") == {"x": 1.0, "y": 2.0}
    assert rt.read("MAIN.aM") == [1, 2, 3, 4]
    assert rt.read("MAIN.a") == {"x": 0.0, "y": 0.0}
    assert rt.read("MAIN.n") == 0


def test_partial_memcpy_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(PlcLoadError, match=r"MEMCPY of 4 bytes of a 8-byte variable"):
        run_main(tmp_path, "VAR\n a, b : LREAL;\nEND_VAR", "MEMCPY(ADR(b), ADR(a), 4);")


def test_struct_property_set_as_a_whole_and_members_of_its_value_are_read_only(
    tmp_path: Path,
) -> None:
    fb = Pou("FUNCTION_BLOCK FB_Holder\nVAR\n    stV : ST_Vec;\nEND_VAR", "",
             props=[("PROPERTY PV : ST_Vec", "PV := stV;", "stV := PV;")])  # fmt: skip
    decl = "VAR\n fb : FB_Holder;\n v : ST_Vec := (x := 3.0);\n f : LREAL;\nEND_VAR"
    rt = run_main(tmp_path, decl, "fb.PV := v;\nf := fb.PV.x;", fb, ST_VEC)
    assert rt.read("MAIN.fb.stV") == {"x": 3.0, "y": 0.0}
    assert rt.read("MAIN.f") == 3.0
    with pytest.raises(PlcLoadError, match=r"part of a value returned by a property"):
        run_main(tmp_path / "b", "VAR\n fb : FB_Holder;\nEND_VAR", "fb.PV.x := 1.0;", fb, ST_VEC)


def test_fb_output_bound_to_a_property(tmp_path: Path) -> None:
    fb = Pou(
        "FUNCTION_BLOCK FB_Flag\nVAR\n    bStored : BOOL;\n    t : TON;\nEND_VAR",
        "t(IN := TRUE, PT := T#0MS, Q => PFlag);",
        props=[("PROPERTY PFlag : BOOL", "PFlag := bStored;", "bStored := PFlag;")],
    )
    rt = run_main(tmp_path, "VAR\n fb : FB_Flag;\nEND_VAR", "fb();", fb)
    assert rt.read("MAIN.fb.bStored") is True
