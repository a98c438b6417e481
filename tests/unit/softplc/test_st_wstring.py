"""Tc2_Standard's WSTRING functions (WCONCAT, WLEN, WLEFT, WRIGHT, WMID, WFIND, WINSERT,
WDELETE, WREPLACE) with the examples of Beckhoff's documentation of them and of their STRING
counterparts (the same parameters, positions from 1)."""

from __future__ import annotations

from pathlib import Path

import pytest

from fakes.softplc import PlcLoadError
from tests.unit.softplc.stproj import run_main

DECL = """VAR
    w : WSTRING := "SUSI";
    w2 : WSTRING(3);
    aw : ARRAY[1..9] OF WSTRING;
    n : INT;
    nFind : INT;
    s : STRING := 'narrow';
END_VAR"""
BODY = """aw[1] := WCONCAT("SUS", "WILLI");
aw[2] := WLEFT(w, 3);
aw[3] := WRIGHT(w, 3);
aw[4] := WMID("ADBXGDG", 2, 2);
aw[5] := WINSERT(w, "XY", 2);
aw[6] := WDELETE("SUXYSI", 2, 3);
aw[7] := WREPLACE("SUXYSI", "K", 2, 2);
aw[8] := WCONCAT(STR1 := w, STR2 := "é€");
aw[9] := WCONCAT(STRING_TO_WSTRING(s), "!");
s := WSTRING_TO_STRING(aw[9]);
n := WLEN(aw[8]);
nFind := WFIND(STR1 := "SUXYSI", STR2 := "XY");
w2 := WLEFT(aw[1], 5);"""


def test_wstring_functions_give_the_documented_results(tmp_path: Path) -> None:
    rt = run_main(tmp_path, DECL, BODY)
    assert rt.read("MAIN.aw") == ["SUSWILLI", "SUS", "USI", "DB", "SUXYSI", "SUSI", "SKYSI",
                                  "SUSIé€", "narrow!"]  # fmt: skip
    assert rt.read("MAIN.n") == 6  # characters, not bytes: é and € are one WCHAR each
    assert rt.read("MAIN.nFind") == 3
    assert rt.read("MAIN.w2") == "SUS"  # WSTRING(3) keeps three characters
    assert rt.read("MAIN.s") == "narrow!"


def test_wstring_function_results_are_wstrings(tmp_path: Path) -> None:
    with pytest.raises(
        PlcLoadError, match=r"MAIN\.TcPOU:\d+: .*WSTRING.*STRING.*WSTRING_TO_STRING"
    ):
        run_main(tmp_path, "VAR\n    s : STRING;\nEND_VAR", 's := WCONCAT("a", "b");')


@pytest.mark.parametrize(
    ("call", "words"),
    [
        ("WLEN(s)", r"WLEN of a STRING.*use LEN or STRING_TO_WSTRING"),
        ("WLEN(n)", "WLEN needs WSTRING arguments"),
        ('WCONCAT("a")', r"WCONCAT takes 2 argument\(s\), got 1"),
        ('WLEFT("abc")', r"WLEFT takes 2 argument\(s\), got 1"),
    ],
)
def test_wstring_functions_reject_what_twincat_rejects(
    tmp_path: Path, call: str, words: str
) -> None:
    with pytest.raises(PlcLoadError, match=words):
        run_main(tmp_path, DECL, f"n := TO_INT({call});" if "LEN" in call else f"aw[1] := {call};")
