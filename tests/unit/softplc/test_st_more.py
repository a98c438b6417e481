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


def test_pointer_arithmetic_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(PlcLoadError, match=r"MAIN\.TcPOU:\d+: arithmetic \+ on POINTER TO INT"):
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
