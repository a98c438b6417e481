"""MIN, MAX, LIMIT, SQRT and REAL division generated inline, and short FOR loops unrolled: the
values, NaN and signed-zero results, evaluation order and single evaluation of the arguments,
and the FOR counter's values, are what the generic code (and IEC 61131-3) gives."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from fakes.softplc import PlcRuntimeError, load_project
from tests.unit.softplc.stproj import Gvl, Pou, run_main, write_project

GVL = Gvl(
    "GVL",
    """VAR_GLOBAL
    nCalls : INT;
    nShared : INT := 1;
END_VAR""",
)
# F_Next: a call with a side effect, 1, 2, 3, ... on successive calls
F_NEXT = Pou(
    "FUNCTION F_Next : INT\nVAR_INPUT\nEND_VAR",
    "GVL.nCalls := GVL.nCalls + 1;\nF_Next := GVL.nCalls;",
)
# F_Clobber: changes GVL.nShared (read by the other argument) and returns 0
F_CLOBBER = Pou(
    "FUNCTION F_Clobber : INT\nVAR_INPUT\nEND_VAR",
    "GVL.nShared := 5;\nF_Clobber := 0;",
)


def test_min_max_limit_values_nan_and_signed_zero(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    fNan : LREAL;
    fZero : LREAL := 0.0;
    fNegZero : LREAL := -0.0;
    a, b, c, d, e, f, g, h, k : LREAL;
    nMin, nMax, nLim : DINT;
    fLimLo, fLimHi, fLimNan : LREAL;
END_VAR""",
        """fNan := SQRT(-1.0);
a := MAX(fNan, 1.0);      (* NaN stays when it comes first *)
b := MAX(1.0, fNan);
c := MIN(fNan, 1.0);
d := MIN(1.0, fNan);
e := MAX(fZero, fNegZero);  (* equal: the first argument *)
f := MAX(fNegZero, fZero);
g := MIN(fZero, fNegZero);
h := MIN(fNegZero, fZero);
k := MAX(2.0 * fZero - 3.0, -4.0);
nMin := MIN(7, -3);
nMax := MAX(-7, 3);
nLim := LIMIT(-2, 9, 5);
fLimLo := LIMIT(1.5, -7.25, 2.5);
fLimHi := LIMIT(1.5, 3.0, 2.5);
fLimNan := LIMIT(1.5, fNan, 2.5);""",
    )
    assert math.isnan(rt.read("MAIN.a"))
    assert rt.read("MAIN.b") == 1.0
    assert math.isnan(rt.read("MAIN.c"))
    assert rt.read("MAIN.d") == 1.0
    assert [math.copysign(1.0, rt.read(f"MAIN.{n}")) for n in "efgh"] == [1.0, -1.0, 1.0, -1.0]
    assert rt.read("MAIN.k") == -3.0
    assert (rt.read("MAIN.nMin"), rt.read("MAIN.nMax"), rt.read("MAIN.nLim")) == (-3, 3, 5)
    assert (rt.read("MAIN.fLimLo"), rt.read("MAIN.fLimHi")) == (1.5, 2.5)
    assert math.isnan(rt.read("MAIN.fLimNan"))  # MIN(MAX(NaN, 1.5), 2.5): the NaN passes


def test_arguments_are_evaluated_once_and_in_order(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    nA, nB, nC, nD : INT;
    fRoot, fQ : LREAL;
END_VAR""",
        """nA := MAX(F_Next(), F_Next());      (* 1, 2 -> 2 *)
nB := MIN(F_Next(), F_Next());      (* 3, 4 -> 3 *)
nC := MAX(GVL.nShared, F_Clobber());  (* 1 read before the call changes it to 5 *)
nD := LIMIT(F_Next(), F_Next(), F_Next());  (* LIMIT(5, 6, 7) = 6 *)
fRoot := SQRT(INT_TO_LREAL(F_Next()) + 1.0);  (* 8 + 1 *)
fQ := 10.0 / INT_TO_LREAL(F_Next());  (* 9 *)""",
        GVL,
        F_NEXT,
        F_CLOBBER,
    )
    assert (rt.read("MAIN.nA"), rt.read("MAIN.nB")) == (2, 3)
    assert rt.read("MAIN.nC") == 1
    assert rt.read("GVL.nShared") == 5
    assert rt.read("MAIN.nD") == 6
    assert rt.read("MAIN.fRoot") == 3.0
    assert rt.read("MAIN.fQ") == 10.0 / 9.0
    assert rt.read("GVL.nCalls") == 9


def test_sqrt_and_division_by_expressions(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    fA : LREAL := 2.0;
    fB : LREAL := 2.0;
    fR : REAL := 2.0;
    fNeg, fRoot, fRootR, fInf, fNegInf, fNan, fQuot : LREAL;
END_VAR""",
        """fNeg := SQRT(fA - 3.0 * fB);
fRoot := SQRT(fA * fB);
fRootR := SQRT(fR);
fInf := 1.0 / (fA - fB);
fNegInf := -1.0 / (fA - fB);
fNan := (fA - fB) / (fA - fB);
fQuot := (fA + 1.0) / (fA * fB);""",
    )
    assert math.isnan(rt.read("MAIN.fNeg"))
    assert rt.read("MAIN.fRoot") == 2.0
    assert rt.read("MAIN.fRootR") == pytest.approx(1.4142135, abs=1e-7)
    assert rt.read("MAIN.fRootR") != math.sqrt(2.0)  # single precision, rounded as REAL
    assert (rt.read("MAIN.fInf"), rt.read("MAIN.fNegInf")) == (math.inf, -math.inf)
    assert math.isnan(rt.read("MAIN.fNan"))
    assert rt.read("MAIN.fQuot") == 0.75


def test_short_constant_for_loops(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    i, j : INT;
    n : USINT;
    aA : ARRAY[1..3] OF LREAL := [1.0, 2.0, 3.0];
    aM : ARRAY[1..3, 1..3] OF INT;
    fSum : LREAL;
    nSeen, nNested, nExit, nWrap : INT;
END_VAR""",
        """FOR i := 1 TO 3 DO
    fSum := fSum + aA[i] * i;
    nSeen := nSeen * 10 + i;
END_FOR
FOR i := 1 TO 3 DO
    FOR j := 3 TO 1 BY -1 DO
        aM[i, j] := i * 10 + j;
        nNested := nNested + 1;
    END_FOR
END_FOR
FOR j := 1 TO 4 DO
    IF j = 2 THEN
        EXIT;
    END_IF
    nExit := nExit + j;
END_FOR
FOR n := 253 TO 255 DO
    nWrap := nWrap + 1;
END_FOR""",
    )
    assert rt.read("MAIN.fSum") == 14.0
    assert rt.read("MAIN.nSeen") == 123
    assert rt.read("MAIN.aM") == [11, 12, 13, 21, 22, 23, 31, 32, 33]
    assert rt.read("MAIN.nNested") == 9
    assert rt.read("MAIN.i") == 4
    assert (rt.read("MAIN.nExit"), rt.read("MAIN.j")) == (1, 2)
    # a counter at its type's maximum wraps past the end (the loop TwinCAT generates runs on;
    # the soft PLC runs the passes up to the end value and leaves the counter wrapped)
    assert rt.read("MAIN.nWrap") == 3
    assert rt.read("MAIN.n") == 0


def test_unrolled_loop_faults_at_the_pass_that_leaves_the_array(tmp_path: Path) -> None:
    main = Pou(
        "PROGRAM MAIN\nVAR\n    a : ARRAY[1..3] OF INT;\n    i : INT;\nEND_VAR",
        "FOR i := 1 TO 4 DO\n    a[i] := i;\nEND_FOR",
    )
    rt = load_project(write_project(tmp_path, main))
    with pytest.raises(PlcRuntimeError, match="array index out of bounds"):
        rt.run(1)
    assert rt.read("MAIN.a") == [1, 2, 3]
    assert rt.read("MAIN.i") == 4


def test_inline_functions_in_initial_values(tmp_path: Path) -> None:
    gvl = Gvl(
        "GVL_Init",
        """VAR_GLOBAL CONSTANT
    cK : LREAL := 4.0;
END_VAR
VAR_GLOBAL
    fRoot : LREAL := SQRT(cK * cK);
    fMax : LREAL := MAX(cK - 1.0, 2.0);
    fLim : LREAL := LIMIT(0.0, cK, 1.0);
END_VAR""",
    )
    fb = Pou(
        "FUNCTION_BLOCK FB_Init\nVAR\n"
        "    fLo : LREAL := MIN(GVL_Init.cK / (GVL_Init.cK - 2.0), 9.0);\nEND_VAR",
        "",
    )
    rt = run_main(tmp_path, "VAR\n    fb : FB_Init;\nEND_VAR", "fb();", gvl, fb)
    assert rt.read("GVL_Init.fRoot") == 4.0
    assert (rt.read("GVL_Init.fMax"), rt.read("GVL_Init.fLim")) == (3.0, 1.0)
    assert rt.read("MAIN.fb.fLo") == 2.0
