"""The soft PLC's parser setup (fakes.softplc.parser) and the parallel cold parse
(fakes.softplc.project._prefetch): the same trees as blark's own parser, libraries parsed in
the same pass as the project's objects."""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import blark.parse as bparse
import lark
import pytest
from lark.grammar import NonTerminal, Terminal

import fakes.softplc.project as project
from fakes.softplc.parser import get_parser
from tests.unit.softplc.stproj import Pou, write_project

FB = """FUNCTION_BLOCK FB_Mix EXTENDS FB_Base IMPLEMENTS I_Mix
VAR_INPUT
    fIn : LREAL := 1.5E-3;
    aTab : ARRAY[1..3] OF INT := [1, 2, 3];
END_VAR
VAR
    stP : ST_Point := (fX := 1.0, fZ := -2.0);
    pInt : POINTER TO DINT;
    sText : STRING(20) := 'a$'b';
    tWait : TIME := T#1s500ms;
END_VAR
"""
BODY = """IF fIn > 0.0 AND NOT bDone OR_ELSE aTab[2] <> 3 THEN
    stP.fX := stP.fX + fIn * EXPT(2.0, 2) - ABS(-fIn) / 3.0;
ELSIF pInt <> 0 THEN
    pInt^ := DINT#16#7FFF_FFFF MOD 7;
END_IF
CASE nState OF
    0, 1..3: fbTimer(IN := TRUE, PT := tWait, Q => bDone);
ELSE
    nState := E_State.IDLE;
END_CASE
FOR i := 1 TO 3 BY 1 DO
    aTab[i] := SHL(aTab[i], 1);
END_FOR
"""


def _shape(node: Any) -> Any:
    """A tree as nested tuples, tokens with their type and position."""
    if isinstance(node, lark.Token):
        return (node.type, str(node), node.line, node.column, node.end_line, node.end_column)
    if isinstance(node, lark.Tree):
        return (str(node.data), tuple(_shape(c) for c in node.children))
    return node


@pytest.mark.parametrize(("text", "rule"), [(FB, "function_block_type_declaration"),
                                            (BODY, "statement_list")])  # fmt: skip
def test_trees_are_blarks_own(text: str, rule: str) -> None:
    ours = get_parser().parse(text + ("END_FUNCTION_BLOCK" if rule != "statement_list" else ""),
                              start=rule)  # fmt: skip
    theirs = bparse.new_parser().parse(
        text + ("END_FUNCTION_BLOCK" if rule != "statement_list" else ""), start=rule
    )
    assert _shape(ours) == _shape(theirs)


def test_symbol_equality_keeps_its_meaning() -> None:
    get_parser()  # installs the identity shortcut
    a = NonTerminal("expression")
    assert a == a and a == NonTerminal("expression")
    assert a != NonTerminal("statement") and a != Terminal("expression")
    assert (a == "expression") is False


def _objects(tmp_path: Path) -> list[Path]:
    fbs = [Pou(f"FUNCTION_BLOCK FB_{i}\nVAR\n    n : INT;\nEND_VAR", f"n := n + {i};")
           for i in range(3)]  # fmt: skip
    proj = write_project(tmp_path / "p", Pou("PROGRAM MAIN\nVAR\nEND_VAR", ""), *fbs)
    return sorted(proj.parent.rglob("*.TcPOU"))


LIB = ("lib_text.st", "FUNCTION F_Lib : INT\nVAR_INPUT\n    n : INT;\nEND_VAR\nF_Lib := n;\n"
       "END_FUNCTION\n")  # fmt: skip


class _InlinePool:
    """multiprocessing's Pool, run in this process: what the workers do, without forking a
    test process that may run threads."""

    tasks: ClassVar[list[Any]] = []

    def __init__(self, workers: int) -> None:
        pass

    def __enter__(self) -> _InlinePool:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def map(self, fn: Any, tasks: list[Any], chunksize: int = 1) -> list[Any]:
        _InlinePool.tasks = list(tasks)
        return [fn(t) for t in tasks]


@pytest.fixture()
def inline_pool(monkeypatch: pytest.MonkeyPatch) -> type[_InlinePool]:
    class Ctx:
        Pool = _InlinePool

    monkeypatch.setattr(project.multiprocessing, "get_context", lambda method: Ctx)
    monkeypatch.setattr(project.threading, "active_count", lambda: 1)
    monkeypatch.setattr(project.os, "cpu_count", lambda: 2)
    return _InlinePool


def test_library_texts_are_parsed_with_the_objects_largest_first(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, inline_pool: type[_InlinePool]
) -> None:
    monkeypatch.setenv("SOFTPLC_CACHE_DIR", str(tmp_path / "cache"))
    file, text = LIB
    big = text.replace("F_Lib", "F_Big") + "(*" + " " * 5000 + "*)\n"
    project._prefetch(_objects(tmp_path), [(text, file, "MyLib"), (big, "big.st", "MyLib")])
    assert [t[0] for t in inline_pool.tasks].count("text") == 2
    assert inline_pool.tasks[0][2] == "big.st"  # the largest first
    assert project._on_disk(f"{file}|MyLib", text.encode(), "text")  # left by a worker
    parsed: list[str] = []
    monkeypatch.setattr(project, "_parse_st_text", lambda *a: parsed.append(a[1]) or [])
    (unit,) = project.parse_st_text(text, file, library="MyLib")
    assert unit.name == "F_Lib" and unit.library == "MyLib" and parsed == []


def test_without_a_disk_cache_the_units_come_back_from_the_workers(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, inline_pool: type[_InlinePool]
) -> None:
    monkeypatch.setenv("SOFTPLC_CACHE_DIR", "off")
    file, text = LIB
    text = text.replace("F_Lib", "F_Lib2")
    paths = _objects(tmp_path)
    project._prefetch(paths, [(text, file, "MyLib")])
    assert [u.name for u in project._TEXT_CACHE[(text, file, "MyLib")]] == ["F_Lib2"]
    st = paths[0].stat()
    assert (str(paths[0].resolve()), st.st_size, st.st_mtime_ns) in project._FILE_CACHE


def test_a_library_text_that_does_not_parse_is_reported_by_the_parent(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, inline_pool: type[_InlinePool]
) -> None:
    monkeypatch.setenv("SOFTPLC_CACHE_DIR", str(tmp_path / "cache"))
    bad = "FUNCTION F_Bad : INT\nF_Bad := (1 + ;\nEND_FUNCTION\n"
    project._prefetch(_objects(tmp_path), [(bad, "bad.st", "MyLib")])
    with pytest.raises(project.PlcLoadError, match=r"bad\.st:2: syntax error"):
        project.parse_st_text(bad, "bad.st", library="MyLib")
