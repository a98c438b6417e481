"""Load-time errors name file:line, the construct and what to do."""

from __future__ import annotations

from pathlib import Path

import pytest

from fakes.softplc import PlcLoadError, load_project
from tests.unit.softplc.stproj import Pou, run_main, write_project

# In the generated MAIN.TcPOU the declaration starts at line 4, so the body starts at line 12.
DECL = "VAR\n    n : INT;\n    f : LREAL;\n    b : BOOL;\n    s : STRING;\nEND_VAR"
BODY_LINE = 12


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("n := nUnknown + 1;", r"undeclared name nUnknown"),
        ("n := f;", r"assignment to n: cannot convert LREAL to INT \(use LREAL_TO_INT"),
        ("n := b;", r"cannot convert BOOL to INT \(use BOOL_TO_INT\)"),
        ("b := n;", r"cannot convert INT to BOOL"),
        ("s := n;", r"cannot convert INT to STRING"),
        ("IF n THEN n := 1; END_IF", r"condition of type INT"),
        ("n := F_Missing(3);", r"undeclared name F_Missing"),
        ("n := SQRT(1.0, 2.0);", r"SQRT takes 1 argument"),
        ("n := 70000;", r"the constant 70000 is outside -32768\.\.32767"),
        ("f := b + 1;", r"arithmetic \+ on BOOL"),
        ("n := n.q;", r"\.q on INT"),
        ("EXIT;", r"EXIT outside a loop"),
    ],
)
def test_semantic_errors_carry_file_line_and_hint(tmp_path: Path, body: str, message: str) -> None:
    with pytest.raises(PlcLoadError, match=rf"^MAIN\.TcPOU:{BODY_LINE}: .*{message}"):
        run_main(tmp_path, DECL, body)


def test_syntax_error_names_the_line(tmp_path: Path) -> None:
    with pytest.raises(PlcLoadError, match=rf"MAIN\.TcPOU:{BODY_LINE + 1}: syntax error"):
        run_main(tmp_path, DECL, "n := 1;\nn := * 2;")


def test_unknown_type_names_the_declaration_line(tmp_path: Path) -> None:
    with pytest.raises(PlcLoadError, match=r"MAIN\.TcPOU:7: unknown type ST_Nope"):
        run_main(tmp_path, "VAR\n    n : INT;\n    st : ST_Nope;\nEND_VAR", "")


def test_missing_file_and_task_problems(tmp_path: Path) -> None:
    proj = write_project(
        tmp_path,
        Pou("PROGRAM MAIN\nVAR\n    n : INT;\nEND_VAR", ""),
        tasks=[("PlcTask", 1000, ["PRG_Missing"])],
    )
    with pytest.raises(PlcLoadError, match=r"PlcTask calls PRG_Missing, which is not a PROGRAM"):
        load_project(proj)
    (tmp_path / "POUs" / "MAIN.TcPOU").unlink()
    with pytest.raises(PlcLoadError, match=r"names a missing file"):
        load_project(proj)


def test_unsupported_construct_is_reported(tmp_path: Path) -> None:
    with pytest.raises(PlcLoadError, match=r"JMP and labels are not supported"):
        run_main(tmp_path, DECL, "JMP lbl;\nlbl: n := 1;")


def test_missing_library_is_named_when_a_name_is_unresolved(tmp_path: Path) -> None:
    proj = write_project(
        tmp_path,
        Pou("PROGRAM MAIN\n" + DECL, "n := F_FromLib(1);"),
        libraries=["Tc2_Standard", "Tc3_JsonXml"],
    )
    with pytest.raises(PlcLoadError, match=r"undeclared name F_FromLib.*Tc3_JsonXml"):
        load_project(proj)


def test_cold_parse_of_several_files_reports_the_syntax_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SOFTPLC_CACHE_DIR", str(tmp_path / "cache"))  # nothing cached yet
    fbs = [Pou(f"FUNCTION_BLOCK FB_{i}\nVAR\n    n : INT;\nEND_VAR", f"n := n + {i};")
           for i in range(3)]  # fmt: skip
    bad = Pou("FUNCTION_BLOCK FB_Bad\nVAR\n    n : INT;\nEND_VAR", "n := (n + ;")
    proj = write_project(tmp_path / "p", Pou("PROGRAM MAIN\n" + DECL, ""), *fbs, bad)
    with pytest.raises(PlcLoadError, match=r"FB_Bad\.TcPOU:\d+: syntax error"):
        load_project(proj)
    assert any((tmp_path / "cache").iterdir())  # the good files were cached


def test_duplicate_declarations_are_rejected(tmp_path: Path) -> None:
    with pytest.raises(PlcLoadError, match=r"MAIN\.TcPOU:7: MAIN\.N is declared twice.*TcPOU:6"):
        run_main(tmp_path, "VAR\n    n : INT;\n    N : DINT;\nEND_VAR", "")


@pytest.mark.parametrize(
    ("decl", "body", "line"),
    [
        (DECL, "n := 1;\nn := 2;\nn := * 2;", BODY_LINE + 2),
        (DECL, "n := 1;\nn := 1 $ 2;", BODY_LINE + 1),
        (DECL, "n := 1;\nIF n > 0 THEN\n    n := 2;", BODY_LINE + 2),  # end of input
        ("VAR\n    n : INT;\n    f LREAL;\nEND_VAR", "n := 1;", 7),
        ("VAR\n    n : INT;\n    f : LREAL;\n    b : := 3;\nEND_VAR", "n := 1;", 8),
    ],
)
def test_syntax_errors_name_the_file_line(tmp_path: Path, decl: str, body: str, line: int) -> None:
    with pytest.raises(PlcLoadError, match=rf"^MAIN\.TcPOU:{line}: syntax error") as info:
        run_main(tmp_path, decl, body)
    assert " at line " not in str(info.value)  # no second, section-relative line number


def test_a_file_that_does_not_parse_is_not_parsed_again(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import fakes.softplc.project as project

    monkeypatch.setenv("SOFTPLC_CACHE_DIR", str(tmp_path / "cache"))
    bad = Pou("FUNCTION_BLOCK FB_Bad\nVAR\n    n : INT;\nEND_VAR", "n := (n + ;")
    proj = write_project(tmp_path / "p", Pou("PROGRAM MAIN\n" + DECL, ""), bad)
    with pytest.raises(PlcLoadError, match=r"FB_Bad\.TcPOU:9: syntax error"):
        load_project(proj)
    project._FAILED.clear()  # as a new process would start: only the disk cache is left
    calls: list[Path] = []
    monkeypatch.setattr(project, "_parse_object_file", lambda p: calls.append(p) or [])
    with pytest.raises(PlcLoadError, match=r"FB_Bad\.TcPOU:9: syntax error"):
        load_project(proj)
    assert not any(p.name == "FB_Bad.TcPOU" for p in calls)
