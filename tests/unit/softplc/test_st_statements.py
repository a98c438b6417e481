"""Statements: IF/ELSIF, CASE with lists and ranges, FOR with BY, WHILE, REPEAT, EXIT, CONTINUE,
RETURN, S=/R=."""

from __future__ import annotations

from pathlib import Path

from tests.unit.softplc.stproj import Dut, run_main


def test_if_elsif_else(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    aIn : ARRAY[0..3] OF INT := [-5, 0, 5, 50];
    aOut : ARRAY[0..3] OF INT;
    i : INT;
END_VAR""",
        """FOR i := 0 TO 3 DO
    IF aIn[i] < 0 THEN
        aOut[i] := -1;
    ELSIF aIn[i] = 0 THEN
        aOut[i] := 0;
    ELSIF aIn[i] < 10 THEN
        aOut[i] := 1;
    ELSE
        aOut[i] := 2;
    END_IF
END_FOR""",
    )
    assert rt.read("MAIN.aOut") == [-1, 0, 1, 2]


def test_case_with_lists_ranges_enums_and_else(tmp_path: Path) -> None:
    enum = Dut("TYPE E_S :\n(\n    Idle := 1,\n    Busy := 2,\n    Done := 3\n);\nEND_TYPE")
    rt = run_main(
        tmp_path,
        """VAR
    aOut : ARRAY[0..9] OF INT;
    i : INT;
    e : E_S := E_S.Busy;
    nE : INT;
END_VAR""",
        """FOR i := 0 TO 9 DO
    CASE i OF
        0: aOut[i] := 100;
        1, 3, 5: aOut[i] := 200;
        6..8: aOut[i] := 300;
    ELSE
        aOut[i] := -1;
    END_CASE
END_FOR
CASE e OF
    E_S.Idle: nE := 1;
    E_S.Busy, E_S.Done: nE := 2;
END_CASE""",
        enum,
    )
    assert rt.read("MAIN.aOut") == [100, 200, -1, 200, -1, 200, 300, 300, 300, -1]
    assert rt.read("MAIN.nE") == 2


def test_for_with_by_counts_and_leaves_the_counter_past_the_end(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    i, j, k : INT;
    nUp, nDown, nNone : INT;
END_VAR""",
        """FOR i := 1 TO 10 BY 3 DO
    nUp := nUp + i;        // 1 + 4 + 7 + 10
END_FOR
FOR j := 10 TO 1 BY -4 DO
    nDown := nDown * 10 + j;   // 10, 6, 2
END_FOR
FOR k := 5 TO 1 DO
    nNone := nNone + 1;
END_FOR""",
    )
    assert rt.read("MAIN.nUp") == 22
    assert rt.read("MAIN.i") == 13
    assert rt.read("MAIN.nDown") == 1062
    assert rt.read("MAIN.j") == -2
    assert (rt.read("MAIN.nNone"), rt.read("MAIN.k")) == (0, 5)


def test_exit_and_continue_in_all_loops(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    i, n : INT;
    nFor, nWhile, nRepeat : INT;
END_VAR""",
        """FOR i := 1 TO 100 DO
    IF i MOD 2 = 0 THEN
        CONTINUE;
    END_IF
    IF i > 9 THEN
        EXIT;
    END_IF
    nFor := nFor + i;       // 1 + 3 + 5 + 7 + 9
END_FOR
n := 0;
WHILE n < 10 DO
    n := n + 1;
    IF n = 3 THEN
        CONTINUE;
    END_IF
    IF n = 6 THEN
        EXIT;
    END_IF
    nWhile := nWhile + n;   // 1 + 2 + 4 + 5
END_WHILE
n := 0;
REPEAT
    n := n + 1;
    IF n = 2 THEN
        CONTINUE;
    END_IF
    nRepeat := nRepeat + n;  // 1 + 3 + 4
UNTIL n >= 4
END_REPEAT""",
    )
    assert rt.read("MAIN.nFor") == 25
    assert rt.read("MAIN.i") == 11
    assert rt.read("MAIN.nWhile") == 12
    assert rt.read("MAIN.nRepeat") == 8


def test_nested_loops_exit_only_the_inner_loop(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    i, j, n : INT;
END_VAR""",
        """FOR i := 1 TO 3 DO
    FOR j := 1 TO 3 DO
        IF j = 2 THEN
            EXIT;
        END_IF
        n := n + 1;
    END_FOR
END_FOR""",
    )
    assert rt.read("MAIN.n") == 3


def test_return_leaves_the_program_body(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    n : INT;
    m : INT;
END_VAR""",
        """n := n + 1;
IF n > 1 THEN
    RETURN;
END_IF
m := m + 1;""",
        cycles=3,
    )
    assert (rt.read("MAIN.n"), rt.read("MAIN.m")) == (3, 1)


def test_set_reset_and_multiple_assignment(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        """VAR
    bA, bB : BOOL;
    bTrue : BOOL := TRUE;
    x, y : INT;
END_VAR""",
        """bA S= bTrue;
bB R= bTrue;
x := y := 7;""",
    )
    assert (rt.read("MAIN.bA"), rt.read("MAIN.bB")) == (True, False)
    assert (rt.read("MAIN.x"), rt.read("MAIN.y")) == (7, 7)


def test_and_then_short_circuits_and_plain_and_evaluates_both(tmp_path: Path) -> None:
    from tests.unit.softplc.stproj import Pou

    f = Pou(
        """FUNCTION F_Bump : BOOL
VAR_IN_OUT
    n : INT;
END_VAR""",
        "n := n + 1;\nF_Bump := TRUE;",
    )
    rt = run_main(
        tmp_path,
        """VAR
    nA, nB : INT;
    b : BOOL;
END_VAR""",
        """b := FALSE AND_THEN F_Bump(n := nA);
b := FALSE AND F_Bump(n := nB);""",
        f,
    )
    assert (rt.read("MAIN.nA"), rt.read("MAIN.nB")) == (0, 1)


def test_for_counter_changed_by_an_own_method_is_honoured(tmp_path: Path) -> None:
    """A method called in the body may move the counter: the loop must see it (TwinCAT reads
    the counter variable each iteration)."""
    from tests.unit.softplc.stproj import Pou

    fb = Pou(
        """FUNCTION_BLOCK FB_Skip
VAR_OUTPUT
    nVisited : INT;
    nLast : INT;
END_VAR
VAR
    i : INT;
END_VAR""",
        """FOR i := 1 TO 10 DO
    nVisited := nVisited + 1;
    M_Skip();
END_FOR
nLast := i;""",
        methods=[("METHOD M_Skip : BOOL", "i := i + 2;")],
    )
    rt = run_main(tmp_path, "VAR\n fb : FB_Skip;\nEND_VAR", "fb();", fb)
    assert rt.read("MAIN.fb.nVisited") == 4  # i = 1, 4, 7, 10
    assert rt.read("MAIN.fb.nLast") == 13


def test_for_counter_of_a_function_and_exit_value(tmp_path: Path) -> None:
    from tests.unit.softplc.stproj import Pou

    f = Pou(
        """FUNCTION F_FirstAbove : INT
VAR_INPUT
    nLimit : INT;
END_VAR
VAR
    k : INT;
END_VAR""",
        """FOR k := 0 TO 100 BY 7 DO
    IF k > nLimit THEN
        EXIT;
    END_IF
END_FOR
F_FirstAbove := k;""",
    )
    rt = run_main(tmp_path, "VAR\n a, b : INT;\nEND_VAR",
                  "a := F_FirstAbove(20);\nb := F_FirstAbove(1000);", f)  # fmt: skip
    assert (rt.read("MAIN.a"), rt.read("MAIN.b")) == (21, 105)


def test_for_end_value_changed_in_the_body_is_compared_each_iteration(tmp_path: Path) -> None:
    rt = run_main(
        tmp_path,
        "VAR\n    i, nEnd, nRuns : INT;\nEND_VAR",
        """nEnd := 10;
FOR i := 1 TO nEnd DO
    nEnd := nEnd - 1;
    nRuns := nRuns + 1;
END_FOR""",
    )
    assert rt.read("MAIN.nRuns") == 5  # i = 1..5 against end 9, 8, 7, 6, 5
    assert rt.read("MAIN.i") == 6
