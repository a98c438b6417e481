"""POUs: FUNCTION, FB state, METHOD, PROPERTY, ACTION, EXTENDS, INTERFACE, references."""

from __future__ import annotations

from pathlib import Path

import pytest

from fakes.softplc import PlcLoadError, PlcRuntimeError
from tests.unit.softplc.stproj import Dut, Itf, Pou, run_main

FB_COUNTER = Pou(
    """FUNCTION_BLOCK FB_Counter
VAR_INPUT
    bEnable : BOOL;
    nStep : INT := 1;
END_VAR
VAR_OUTPUT
    nCount : INT;
    bWrapped : BOOL;
END_VAR
VAR
    nCalls : UDINT;
END_VAR
VAR_TEMP
    nTemp : INT;
END_VAR""",
    """nCalls := nCalls + 1;
nTemp := nTemp + 1;  // VAR_TEMP starts from 0 in every call
IF bEnable THEN
    nCount := nCount + nStep * nTemp;
END_IF
bWrapped := nCount > 5;""",
    methods=[
        (
            """METHOD M_Reset : BOOL
VAR_INPUT
    nTo : INT;
END_VAR""",
            """nCount := nTo;
M_Reset := TRUE;""",
        )
    ],
    props=[("PROPERTY P_Calls : UDINT", "P_Calls := nCalls;", "nCalls := P_Calls;")],
    actions=[("A_Clear", "nCount := 0;")],
)


def test_fb_instances_keep_state_between_calls_and_cycles(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    fbA, fbB : FB_Counter;
    n : INT;
    bW : BOOL;
END_VAR""",
        """fbA(bEnable := TRUE, nStep := 2, nCount => n, bWrapped => bW);
fbB(bEnable := fbA.nCount > 4);
fbB();""",
        FB_COUNTER,
        cycles=3,
    )
    assert rt.read("MAIN.fbA.nCount") == 6
    assert rt.read("MAIN.n") == 6
    assert rt.read("MAIN.bW") is True
    assert rt.read("MAIN.fbA.nStep") == 2  # inputs keep the last value given
    # fbB enabled from the third cycle on: two calls with step 1
    assert rt.read("MAIN.fbB.nCount") == 2
    assert rt.read("MAIN.fbB.nCalls") == 6


def test_methods_properties_and_actions(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    fb : FB_Counter;
    bOk : BOOL;
    nCalls : UDINT;
    nBefore : INT;
END_VAR""",
        """fb(bEnable := TRUE);
nBefore := fb.nCount;
bOk := fb.M_Reset(nTo := 40);
fb.P_Calls := fb.P_Calls + 100;
nCalls := fb.P_Calls;
fb.A_Clear();""",
        FB_COUNTER,
        cycles=2,
    )
    assert rt.read("MAIN.bOk") is True
    assert rt.read("MAIN.nBefore") == 1  # 0 cleared by the action, +1
    assert rt.read("MAIN.nCalls") == 202
    assert rt.read("MAIN.fb.nCount") == 0


def test_functions_with_outputs_in_outs_and_locals(tmp_path: Path) -> None:
    f_scale = Pou(
        """FUNCTION F_Scale : LREAL
VAR_INPUT
    fIn : LREAL;
    fGain : LREAL := 2.0;
END_VAR
VAR_OUTPUT
    bClipped : BOOL;
END_VAR
VAR_IN_OUT
    nCalls : DINT;
END_VAR
VAR
    fTmp : LREAL;
END_VAR""",
        """nCalls := nCalls + 1;
fTmp := fIn * fGain;
IF fTmp > 10.0 THEN
    fTmp := 10.0;
    bClipped := TRUE;
    F_Scale := fTmp;
    RETURN;
END_IF
F_Scale := fTmp;""",
    )
    f_sum = Pou(
        """FUNCTION F_Sum : DINT
VAR_INPUT
    a, b, c : DINT;
END_VAR""",
        "F_Sum := a + b + c;",
    )
    rt = run_main(
        tmp_path,
        """VAR
    f1, f2 : LREAL;
    bC1, bC2 : BOOL;
    nCalls : DINT;
    n : DINT;
END_VAR""",
        """f1 := F_Scale(fIn := 3.0, bClipped => bC1, nCalls := nCalls);
f2 := F_Scale(fIn := 3.0, fGain := 5.0, bClipped => bC2, nCalls := nCalls);
n := F_Sum(1, 2, 3) + F_Sum(a := 10, b := 20, c := 30);
F_Sum(1, 2, 3);""",
        f_scale,
        f_sum,
    )
    assert (rt.read("MAIN.f1"), rt.read("MAIN.bC1")) == (6.0, False)
    assert (rt.read("MAIN.f2"), rt.read("MAIN.bC2")) == (10.0, True)
    assert rt.read("MAIN.nCalls") == 2
    assert rt.read("MAIN.n") == 66


FB_BASE = Pou(
    """FUNCTION_BLOCK FB_Base IMPLEMENTS I_Shape
VAR
    nBaseCalls : INT;
    fScale : LREAL := 1.0;
END_VAR""",
    "nBaseCalls := nBaseCalls + 1;",
    methods=[
        ("METHOD Area : LREAL", "Area := 0.0;"),
        ("METHOD Describe : INT", "Describe := 1;"),
    ],
)

FB_SQUARE = Pou(
    """FUNCTION_BLOCK FB_Square EXTENDS FB_Base
VAR_INPUT
    fSide : LREAL;
END_VAR
VAR
    nOwnCalls : INT;
END_VAR""",
    """SUPER^();
nOwnCalls := nOwnCalls + 1;""",
    methods=[
        ("METHOD Area : LREAL", "Area := fSide * fSide * THIS^.fScale;"),
        ("METHOD Describe : INT", "Describe := SUPER^.Describe() + 10;"),
    ],
)

FB_CIRCLE = Pou(
    """FUNCTION_BLOCK FB_Circle IMPLEMENTS I_Shape
VAR_INPUT
    fR : LREAL;
END_VAR""",
    "",
    methods=[
        ("METHOD Area : LREAL", "Area := 3.0 * fR * fR;"),
        ("METHOD Describe : INT", "Describe := 2;"),
    ],
)

I_SHAPE = Itf("INTERFACE I_Shape", ["METHOD Area : LREAL", "METHOD Describe : INT"])


def test_inheritance_super_this_and_interface_dispatch(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    fbSq : FB_Square;
    fbCi : FB_Circle;
    itf : I_Shape;
    aShapes : ARRAY[0..1] OF I_Shape;
    fSq, fCi, fSum : LREAL;
    nDesc : INT;
    i : INT;
    bValid : BOOL;
END_VAR""",
        """fbSq(fSide := 3.0);
fbCi.fR := 1.0;
bValid := itf <> 0;
itf := fbSq;
fSq := itf.Area();
nDesc := itf.Describe();
itf := fbCi;
fCi := itf.Area();
aShapes[0] := fbSq;
aShapes[1] := fbCi;
fSum := 0;
FOR i := 0 TO 1 DO
    fSum := fSum + aShapes[i].Area();
END_FOR""",
        FB_BASE,
        FB_SQUARE,
        FB_CIRCLE,
        I_SHAPE,
        cycles=2,
    )
    assert rt.read("MAIN.fSq") == 9.0
    assert rt.read("MAIN.fCi") == 3.0
    assert rt.read("MAIN.fSum") == 12.0
    assert rt.read("MAIN.nDesc") == 11
    assert rt.read("MAIN.bValid") is True  # the second cycle sees the interface set in the first
    assert rt.read("MAIN.fbSq.nBaseCalls") == 2
    assert rt.read("MAIN.fbSq.nOwnCalls") == 2
    assert rt.model.data_types["FB_Square"].extends == "FB_Base"  # type: ignore[union-attr]


def test_call_through_unset_interface_faults(tmp_path: Path) -> None:
    with pytest.raises(PlcRuntimeError, match=r"MAIN\.TcPOU:\d+: .*invalid"):
        run_main(
            tmp_path,
            "VAR\n itf : I_Shape;\n f : LREAL;\nEND_VAR",
            "f := itf.Area();",
            FB_BASE,
            I_SHAPE,
        )


def test_assigning_an_fb_that_lacks_the_interface_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(PlcLoadError, match=r"MAIN\.TcPOU:\d+: .*implements I_Shape"):
        run_main(
            tmp_path,
            "VAR\n itf : I_Shape;\n fb : FB_Counter;\nEND_VAR",
            "itf := fb;",
            FB_COUNTER,
            I_SHAPE,
        )


def test_references_and_pointers(tmp_path: Path) -> None:
    st = Dut("TYPE ST_V :\nSTRUCT\n    fX : LREAL;\n    n : INT;\nEND_STRUCT\nEND_TYPE")
    rt = run_main(
        tmp_path,
        """VAR
    n : INT := 5;
    a : ARRAY[1..3] OF INT;
    st : ST_V;
    refN : REFERENCE TO INT;
    refSt : REFERENCE TO ST_V;
    pN : POINTER TO INT;
    pSt : POINTER TO ST_V;
    bValid1, bValid2 : BOOL;
    nRead : INT;
END_VAR""",
        """bValid1 := __ISVALIDREF(refN);
refN REF= n;
refN := refN + 1;
bValid2 := __ISVALIDREF(refN);
refN REF= a[2];
refN := 42;
refSt REF= st;
refSt.fX := 1.25;
pN := ADR(n);
pN^ := pN^ * 10;
pSt := ADR(st);
pSt^.n := 3;
IF pN <> 0 THEN
    nRead := pN^;
END_IF""",
        st,
    )
    assert rt.read("MAIN.n") == 60
    assert rt.read("MAIN.a") == [0, 42, 0]
    assert rt.read("MAIN.st") == {"fX": 1.25, "n": 3}
    assert (rt.read("MAIN.bValid1"), rt.read("MAIN.bValid2")) == (False, True)
    assert rt.read("MAIN.nRead") == 60


def test_fb_in_out_binds_the_callers_variable(tmp_path: Path) -> None:
    fb = Pou(
        """FUNCTION_BLOCK FB_Acc
VAR_IN_OUT
    nTotal : DINT;
    aLog : ARRAY[0..2] OF DINT;
END_VAR
VAR_INPUT
    nAdd : DINT;
END_VAR""",
        """nTotal := nTotal + nAdd;
aLog[0] := nTotal;""",
    )
    rt = run_main(
        tmp_path,
        """VAR
    fb : FB_Acc;
    nSum : DINT := 1;
    aL : ARRAY[0..2] OF DINT;
END_VAR""",
        "fb(nTotal := nSum, aLog := aL, nAdd := 4);",
        fb,
        cycles=3,
    )
    assert rt.read("MAIN.nSum") == 13
    assert rt.read("MAIN.aL") == [13, 0, 0]


def test_var_stat_is_shared_by_all_instances(tmp_path: Path) -> None:
    fb = Pou(
        """FUNCTION_BLOCK FB_Shared
VAR_STAT
    nAll : INT;
END_VAR
VAR_OUTPUT
    nSeen : INT;
END_VAR""",
        "nAll := nAll + 1;\nnSeen := nAll;",
    )
    rt = run_main(tmp_path, "VAR\n fb1, fb2 : FB_Shared;\nEND_VAR", "fb1();\nfb2();", fb, cycles=2)
    assert (rt.read("MAIN.fb1.nSeen"), rt.read("MAIN.fb2.nSeen")) == (3, 4)


def test_programs_call_programs_and_read_their_variables(tmp_path: Path) -> None:
    helper = Pou(
        "PROGRAM PRG_Helper\nVAR_INPUT\n    nIn : INT;\nEND_VAR\nVAR_OUTPUT\n"
        "    nOut : INT;\nEND_VAR",
        "nOut := nIn * 3;",
    )
    rt = run_main(
        tmp_path,
        "VAR\n n : INT;\nEND_VAR",
        "PRG_Helper(nIn := 4);\nn := PRG_Helper.nOut + 1;",
        helper,
    )
    assert rt.read("MAIN.n") == 13
    assert rt.read("PRG_Helper.nOut") == 12


def test_writing_an_fb_output_from_outside_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(
        PlcLoadError,
        match=r"MAIN\.TcPOU:\d+: assignment to fb\.nCount from "
        r"outside",
    ):
        run_main(tmp_path, "VAR\n fb : FB_Counter;\nEND_VAR", "fb.nCount := 3;", FB_COUNTER)


def test_wrong_call_arguments_are_rejected(tmp_path: Path) -> None:
    with pytest.raises(PlcLoadError, match=r"FB_Counter has no input or output nSpeed"):
        run_main(tmp_path, "VAR\n fb : FB_Counter;\nEND_VAR", "fb(nSpeed := 3);", FB_COUNTER)
    with pytest.raises(PlcLoadError, match=r"input nStep: cannot convert the literal 1.5 to INT"):
        run_main(tmp_path / "b", "VAR\n fb : FB_Counter;\nEND_VAR", "fb(nStep := 1.5);", FB_COUNTER)
