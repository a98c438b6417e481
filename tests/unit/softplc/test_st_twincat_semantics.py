"""Semantics public TwinCAT libraries rely on, each in ST written here: VAR_INST kept per
instance, LREAL_TO_STRING's decimal point, interfaces that EXTEND interfaces with properties,
nested structure initialisers, the Tc2_EtherCAT DC time and Tc3_Module result codes."""

from __future__ import annotations

from pathlib import Path

import pytest

from fakes.softplc import PlcLoadError, load_project
from tests.unit.softplc.stproj import Dut, Gvl, Itf, Pou, run_main, write_project

FB_COUNTER = Pou(
    "FUNCTION_BLOCK FB_Counter\nVAR\n    nDummy : INT;\nEND_VAR",
    "",
    methods=[
        (
            "METHOD Count : INT\nVAR_INST\n    nCalls : INT := 100;\n    fbTon : TON;\nEND_VAR\n"
            "VAR\n    nLocal : INT;\nEND_VAR",
            "nCalls := nCalls + 1;\nnLocal := nLocal + 1;  // a plain VAR starts again each call\n"
            "fbTon(IN := TRUE, PT := T#3MS);\n"
            "Count := nCalls * 10 + nLocal + SEL(fbTon.Q, 0, 1000);",
        )
    ],
)


def test_var_inst_of_a_method_keeps_its_value_per_instance(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        "VAR\n    fbA : FB_Counter;\n    fbB : FB_Counter;\n    nA : INT;\n    nB : INT;\nEND_VAR",
        "nA := fbA.Count();\nnA := fbA.Count();\nnB := fbB.Count();",
        FB_COUNTER,
        cycles=1,
    )
    # TwinCAT: initialised once (:= 100), kept between calls, one copy per FB instance
    assert rt.read("MAIN.nA") == 1021
    assert rt.read("MAIN.nB") == 1011


def test_a_ton_in_var_inst_elapses_over_cycles(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        "VAR\n    fbA : FB_Counter;\n    nA : INT;\nEND_VAR",
        "nA := fbA.Count();",
        FB_COUNTER,
        cycles=5,
    )
    # call 5 at t = 4 ms: the 3 ms timer (started at t = 0) has elapsed (+1000), nCalls = 105
    assert rt.read("MAIN.nA") == 2051


@pytest.mark.parametrize(
    ("expr", "text"),
    [
        ("LREAL_TO_STRING(1.0)", "1.0"),
        ("LREAL_TO_STRING(-2.0)", "-2.0"),
        ("LREAL_TO_STRING(0.0)", "0.0"),
        ("LREAL_TO_STRING(1.5)", "1.5"),
        ("LREAL_TO_STRING(1.0 / 3.0)", "0.333333333333333"),
        ("REAL_TO_STRING(0.25)", "0.25"),
        ("LREAL_TO_STRING(1.0E20)", "1.0E+20"),
        ("TO_STRING(3.0)", "3.0"),
    ],
)
def test_real_to_string_keeps_a_decimal_point(tmp_path: Path, expr: str, text: str) -> None:
    rt = run_main(tmp_path, "VAR\n    s : STRING;\nEND_VAR", f"s := {expr};")
    assert rt.read("MAIN.s") == text


I_VEC = Itf("INTERFACE I_Vec", props=["PROPERTY x : LREAL"])
I_QUAT = Itf("INTERFACE I_Quat EXTENDS I_Vec", props=["PROPERTY w : LREAL"])
FB_QUAT = Pou(
    "FUNCTION_BLOCK FB_Quat IMPLEMENTS I_Quat\nVAR\n    fx : LREAL := 2.0;\n"
    "    fw : LREAL := 5.0;\nEND_VAR",
    "",
    props=[("PROPERTY x : LREAL", "x := fx;", None), ("PROPERTY w : LREAL", "w := fw;", None)],
)
F_SUM = Pou("FUNCTION F_Sum : LREAL\nVAR_INPUT\n    q : I_Quat;\nEND_VAR", "F_Sum := q.w + q.x;")


def test_an_interface_inherits_the_properties_of_the_one_it_extends(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        "VAR\n    fbQ : FB_Quat;\n    f : LREAL;\nEND_VAR",
        "f := F_Sum(fbQ);",
        I_VEC,
        I_QUAT,
        FB_QUAT,
        F_SUM,
    )
    assert rt.read("MAIN.f") == 7.0


def test_extending_an_unknown_interface_names_it(tmp_path: Path) -> None:
    bad = Itf("INTERFACE I_Bad EXTENDS I_Nowhere")
    with pytest.raises(PlcLoadError, match=r"I_Bad.TcIO:\d+: I_Bad EXTENDS I_Nowhere"):
        run_main(tmp_path, "VAR\n    n : INT;\nEND_VAR", "n := 1;", bad)


ST_INNER = Dut("TYPE ST_Inner :\nSTRUCT\n    a : INT;\n    b : INT;\nEND_STRUCT\nEND_TYPE")
ST_OUTER = Dut(
    "TYPE ST_Outer :\nSTRUCT\n    i1 : ST_Inner;\n    i2 : ST_Inner;\n    n : INT;\n"
    "    s : STRING;\nEND_STRUCT\nEND_TYPE"
)


def test_nested_structure_initialisers(tmp_path: Path) -> None:
    decl = (
        "VAR\n    st : ST_Outer := (i1 := (a := 1, b := 2), i2 := (a := 3, b := 4),\n"
        "        n := 5, s := 'six');\nEND_VAR"
    )
    rt = run_main(tmp_path, decl, ";", ST_INNER, ST_OUTER)
    assert rt.read("MAIN.st") == {
        "i1": {"a": 1, "b": 2},
        "i2": {"a": 3, "b": 4},
        "n": 5,
        "s": "six",
    }


def test_dc_time_and_its_text(tmp_path: Path) -> None:
    main = Pou(
        "PROGRAM MAIN\nVAR\n    t : T_DCTIME64;\n    s : STRING(29);\n    ok : BOOL;\nEND_VAR",
        "t := F_GetCurDcTaskTime64();\ns := DCTIME64_TO_STRING(in := t);\n"
        "ok := SUCCEEDED(S_OK) AND FAILED(E_FAIL);",
    )
    libs = ["Tc2_Standard", "Tc2_System", "Tc2_EtherCAT", "Tc3_Module"]
    rt = load_project(write_project(tmp_path, main, libraries=libs))
    rt.run(3)  # the third cycle starts at t = 2 ms
    assert rt.read("MAIN.s") == "2026-01-01-00:00:00.002000000"
    assert rt.read("MAIN.ok") is True


def test_standard_functions_take_their_documented_parameter_names(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        "VAR\n    s : STRING := 'hello';\n    n : INT;\n    t : STRING;\n    k : INT;\nEND_VAR",
        "n := LEN(STR := s);\nt := MID(STR := s, LEN := 3, POS := 2);\n"
        "k := LIMIT(MN := 0, IN := 42, MX := 10);",
    )
    assert (rt.read("MAIN.n"), rt.read("MAIN.t"), rt.read("MAIN.k")) == (5, "ell", 10)


def test_a_wrong_parameter_name_of_a_standard_function_is_named(tmp_path: Path) -> None:
    with pytest.raises(PlcLoadError, match=r"MAIN.TcPOU:\d+: LEN: unknown S .*STR"):
        run_main(tmp_path, "VAR\n    n : INT;\nEND_VAR", "n := LEN(S := 'x');")


def test_isvalidref_of_var_in_out(tmp_path: Path) -> None:
    fb = Pou(
        "FUNCTION_BLOCK FB_V\nVAR_IN_OUT\n    x : INT;\nEND_VAR\nVAR_OUTPUT\n    bValid : BOOL;\n"
        "END_VAR",
        "bValid := __ISVALIDREF(x);",
    )
    fn = Pou("FUNCTION F_R : INT\nVAR_IN_OUT\n    x : INT;\nEND_VAR",
             "IF __ISVALIDREF(x) THEN\n    F_R := x;\nEND_IF")  # fmt: skip
    rt = run_main(
        tmp_path,
        "VAR\n    fb : FB_V;\n    n : INT := 4;\n    r : INT;\n    bBefore : BOOL := TRUE;\n"
        "    bAfter : BOOL;\nEND_VAR",
        "bBefore := fb.bValid;\nfb(x := n);\nbAfter := fb.bValid;\nr := F_R(n);",
        fb,
        fn,
    )
    assert (rt.read("MAIN.bBefore"), rt.read("MAIN.bAfter"), rt.read("MAIN.r")) == (False, True, 4)


def test_gvl_constants_and_sizeof_size_arrays_in_structs_and_constants(tmp_path: Path) -> None:
    gvl = Gvl("GVL_Dim", "VAR_GLOBAL CONSTANT\n    nRows : INT := 3;\nEND_VAR")
    dut = Dut(
        "TYPE ST_Table :\nSTRUCT\n    aRow : ARRAY[1..GVL_Dim.nRows] OF LREAL;\n"
        "    aRaw : ARRAY[1..nRows * SIZEOF(LREAL)] OF BYTE;\nEND_STRUCT\nEND_TYPE"
    )
    rt = run_main(
        tmp_path,
        "VAR CONSTANT\n    nBytes : UDINT := SIZEOF(DINT) * 2 + SIZEOF(T_MaxString);\nEND_VAR\n"
        "VAR\n    st : ST_Table;\n    n : UDINT;\n    m : DINT;\nEND_VAR",
        "n := nBytes;\nm := UPPER_BOUND(st.aRaw, 1) + UPPER_BOUND(st.aRow, 1);",
        gvl,
        dut,
    )
    assert (rt.read("MAIN.n"), rt.read("MAIN.m")) == (264, 27)


FB_TABLE = Pou(
    "FUNCTION_BLOCK FB_Table\nVAR_INPUT\n    fX : LREAL;\nEND_VAR\nVAR_OUTPUT\n    fY : LREAL;\n"
    "END_VAR\nVAR\n    aTable : ARRAY[0..3, 0..1] OF LREAL := [0.0, 0.0, 1.0, 10.0, 2.0, 20.0,"
    " 3.0, 30.0];\n    pRow : POINTER TO ARRAY[0..1] OF LREAL;\n    pNext : POINTER TO ARRAY[0..1]"
    " OF LREAL;\n    nRowSize : UDINT;\n    i : INT;\nEND_VAR",
    # a row walk as table look-ups in public libraries write it: byte offsets between rows
    "nRowSize := ADR(aTable[1, 0]) - ADR(aTable[0, 0]);\npRow := ADR(aTable[0, 0]);\n"
    "FOR i := 0 TO 2 DO\n    pNext := pRow + nRowSize;\n"
    "    IF fX >= pRow^[0] AND fX <= pNext^[0] THEN\n"
    "        fY := pRow^[1] + (fX - pRow^[0]) * (pNext^[1] - pRow^[1]) / (pNext^[0] - pRow^[0]);\n"
    "        RETURN;\n    END_IF\n    pRow := pNext;\nEND_FOR",
)


def test_pointer_arithmetic_walks_the_rows_of_an_array(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        "VAR\n    fb : FB_Table;\n    f : LREAL;\n    n : UDINT;\nEND_VAR",
        "fb(fX := 2.5);\nf := fb.fY;\nn := fb.nRowSize;",
        FB_TABLE,
    )
    assert (rt.read("MAIN.n"), rt.read("MAIN.f")) == (16, 25.0)


def test_pointer_indexing_is_an_element_offset(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        "VAR\n    a : ARRAY[0..3] OF INT := [1, 2, 3, 4];\n    p : POINTER TO INT;\n"
        "    n : INT;\nEND_VAR",
        "p := ADR(a[1]);\nn := p[2];\np[1] := 30;",
    )
    assert rt.read("MAIN.n") == 4 and rt.read("MAIN.a") == [1, 2, 30, 4]


def test_a_pointer_moved_out_of_its_array_faults(tmp_path: Path) -> None:
    from fakes.softplc import PlcRuntimeError

    with pytest.raises(PlcRuntimeError, match=r"MAIN\.TcPOU:.*index"):
        run_main(
            tmp_path,
            "VAR\n    a : ARRAY[0..1] OF INT;\n    p : POINTER TO INT;\n    n : INT;\nEND_VAR",
            "p := ADR(a[1]);\nn := p[5];",
        )


def test_at_i_star_and_q_star_inside_a_function_block(tmp_path: Path) -> None:
    fb = Pou(
        "FUNCTION_BLOCK FB_Io\nVAR\n    bIn AT %I* : BOOL;\n    nOut AT %Q* : INT;\nEND_VAR",
        "nOut := SEL(bIn, 1, 2);",
    )
    rt = run_main(tmp_path, "VAR\n    fbA : FB_Io;\n    fbB : FB_Io;\nEND_VAR",
                  "fbA();\nfbB();", fb)  # fmt: skip
    rt.write("MAIN.fbB.bIn", True)  # as the I/O update would, for this instance only
    rt.run(1)
    assert (rt.read("MAIN.fbA.nOut"), rt.read("MAIN.fbB.nOut")) == (1, 2)
    assert {"MAIN.fbA", "MAIN.fbB"} <= {s.name for s in rt.symbols()}  # laid out in the image


def test_ltime_literals_with_days_and_sub_millisecond_parts(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        "VAR\n    t : LTIME := LTIME#1d2h3m4s5ms6us7ns;\n    u : LTIME := LTIME#1h7ns;\n"
        "    n : LINT;\n    s : STRING;\nEND_VAR",
        "n := LTIME_TO_LINT(u);\ns := LTIME_TO_STRING(t);",
    )
    assert rt.read("MAIN.n") == 3_600_000_000_007
    assert rt.read("MAIN.s") == "LTIME#1d2h3m4s5ms6us7ns"


FB_SCALED = Pou(
    "FUNCTION_BLOCK FB_Scaled\nVAR\n    fGain : LREAL;\n    nId : INT;\nEND_VAR",
    "",
    methods=[
        (
            "METHOD FB_init : BOOL\nVAR_INPUT\n    bInitRetains : BOOL;\n    bInCopyCode : BOOL;\n"
            "    fGain : LREAL;\n    nId : INT;\nEND_VAR",
            "THIS^.fGain := fGain;\nTHIS^.nId := nId;",
        )
    ],
)


def test_function_blocks_declared_with_fb_init_arguments(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        "VAR\n    fbA : FB_Scaled(2.5, 7);\n    fbB : FB_Scaled(nId := 3, fGain := 0.5);\n"
        "    fbC : FB_Scaled;\n    fbEdge : R_TRIG();\nEND_VAR",
        ";",
        FB_SCALED,
    )
    got = [(rt.read(f"MAIN.{n}.fGain"), rt.read(f"MAIN.{n}.nId")) for n in ("fbA", "fbB", "fbC")]
    assert got == [(2.5, 7), (0.5, 3), (0.0, 0)]


def test_initialisation_arguments_need_an_fb_init_that_takes_them(tmp_path: Path) -> None:
    fb = Pou("FUNCTION_BLOCK FB_Plain\nVAR\n    n : INT;\nEND_VAR", "")
    with pytest.raises(PlcLoadError, match=r"TcPOU:\d+: initialisation arguments for FB_Plain"):
        run_main(tmp_path, "VAR\n    fb : FB_Plain(3);\nEND_VAR", ";", fb)


def test_wstring_values_conversions_and_image_bytes(tmp_path: Path) -> None:
    from fakes.softplc.tables import ADST_WSTRING, IG_PLC_MEMORY

    rt = run_main(
        tmp_path,
        'VAR\n    w : WSTRING(5) := "aé$"";\n    s : STRING;\n    w2 : WSTRING;\n'
        "    bSame : BOOL;\nEND_VAR",
        "s := WSTRING_TO_STRING(w);\nw2 := STRING_TO_WSTRING('xy');\nbSame := w2 = \"xy\";",
    )
    assert (rt.read("MAIN.w"), rt.read("MAIN.s"), rt.read("MAIN.bSame")) == ('aé"', 'aé"', True)
    sym = rt.image.lookup("MAIN.w")
    assert (sym.size, sym.ads_type, sym.type_name) == (12, ADST_WSTRING, "WSTRING(5)")
    raw = rt.image.read_bytes(IG_PLC_MEMORY, sym.index_offset, sym.size)
    assert raw[:8] == 'aé"'.encode("utf-16-le") + b"\0\0"


def test_a_wstring_variable_needs_a_conversion_to_string(tmp_path: Path) -> None:
    with pytest.raises(PlcLoadError, match=r"convert WSTRING\(80\) to STRING.*WSTRING_TO_STRING"):
        run_main(tmp_path, "VAR\n    w : WSTRING;\n    s : STRING;\nEND_VAR", "s := w;")
