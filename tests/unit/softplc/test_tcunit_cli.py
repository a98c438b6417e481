"""``python -m fakes.softplc PROJECT --tcunit``: the summary, JUnit XML, DISABLED_ tests skipped,
exit statuses, and user errors as one line on stderr."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from fakes.softplc.__main__ import main
from tests.unit.softplc.stproj import Pou, write_project

SUITE = Pou(
    "FUNCTION_BLOCK FB_Cli_Test EXTENDS TcUnit.FB_TestSuite\nVAR\n    n : INT;\nEND_VAR",
    "Passing();\nFailing();\nDISABLED_Broken();\nTwoCycles();",
    methods=[
        (
            "METHOD Passing",
            "TEST('Passing');\nAssertEquals_INT(Expected := 3, Actual := 1 + 2, Message := 'sum');"
            "\nTEST_FINISHED();",
        ),
        (
            "METHOD Failing",
            "TEST('Failing');\nAssertTrue(Condition := FALSE, Message := 'on purpose');"
            "\nTEST_FINISHED();",
        ),
        (
            "METHOD DISABLED_Broken",
            "TEST('DISABLED_Broken');\nAssertTrue(Condition := FALSE, Message := 'never counted');",
        ),
        (
            "METHOD TwoCycles",
            "TEST('TwoCycles');\nn := n + 1;\nIF n = 2 THEN\n    TEST_FINISHED();\nEND_IF",
        ),
    ],
)
PRG = Pou("PROGRAM PRG_TEST\nVAR\n    fbCli : FB_Cli_Test;\nEND_VAR", "TcUnit.RUN();")


@pytest.fixture()
def project(tmp_path: Path) -> Path:
    libs = ["Tc2_Standard", "Tc2_System", "TcUnit"]
    return write_project(tmp_path, SUITE, PRG, tasks=[("PlcTask", 1000, ["PRG_TEST"])],
                         libraries=libs)  # fmt: skip


def test_summary_failures_and_exit_status(
    project: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([str(project), "--tcunit"]) == 1
    out = capsys.readouterr().out
    assert "tests: 4, passed: 2, failed: 1, skipped: 1" in out
    assert "FAILED PRG_TEST.fbCli::Failing\n    EXP: TRUE, ACT: FALSE, MSG: on purpose" in out
    assert "never counted" not in out


def test_junit_xml_has_one_testcase_per_test(project: Path, tmp_path: Path) -> None:
    junit = tmp_path / "out.xml"
    assert main([str(project), "--tcunit", "--junit", str(junit)]) == 1
    root = ET.parse(junit).getroot()
    assert root.tag == "testsuites" and root.get("tests") == "4"
    (suite,) = root.findall("testsuite")
    assert suite.get("name") == "PRG_TEST.fbCli" and suite.get("failures") == "1"
    cases = {c.get("name"): c for c in suite.findall("testcase")}
    assert list(cases) == ["Passing", "Failing", "DISABLED_Broken", "TwoCycles"]
    assert [c.get("status") for c in cases.values()] == ["PASS", "FAIL", "SKIP", "PASS"]
    failure = cases["Failing"].find("failure")
    assert failure is not None and "on purpose" in (failure.get("message") or "")
    assert cases["DISABLED_Broken"].find("skipped") is not None
    assert cases["Passing"].find("failure") is None


def test_a_test_that_never_finishes_fails_at_the_cycle_budget(
    project: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([str(project), "--tcunit", "--max-cycles", "1"]) == 1
    out = capsys.readouterr().out
    assert "FAILED PRG_TEST.fbCli::TwoCycles\n    did not call TEST_FINISHED() within 1" in out


def test_all_passing_exits_0(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    suite = Pou(SUITE.decl, "Passing();", methods=SUITE.methods[:1])
    proj = write_project(tmp_path, suite, PRG, tasks=[("PlcTask", 1000, ["PRG_TEST"])],
                         libraries=["TcUnit"])  # fmt: skip
    assert main([str(proj), "--tcunit"]) == 0
    assert "tests: 1, passed: 1, failed: 0, skipped: 0" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["missing.plcproj", "--tcunit"], "missing.plcproj: no such file"),
        (["{proj}", "--tcunit", "--max-cycles", "zero"], "'zero' is not a whole number"),
        (["{proj}", "--frobnicate"], "unrecognized arguments: --frobnicate"),
        (["{proj}", "--junit", "x.xml"], "--junit and --max-cycles go with --tcunit"),
        (["{proj}", "--tcunit", "--junit", "/no/such/dir/x.xml"], "does not exist"),
    ],
)
def test_user_errors_are_one_line_and_status_2(
    project: Path, capsys: pytest.CaptureFixture[str], args: list[str], says: str
) -> None:
    argv = [a.replace("{proj}", str(project)) for a in args]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and says in err and "Traceback" not in err


def test_a_project_that_does_not_load_is_one_line_with_file_and_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = Pou("PROGRAM MAIN\nVAR\n    n : T_Unknown;\nEND_VAR", "n := 1;")
    proj = write_project(tmp_path, bad)
    assert main([str(proj)]) == 2
    err = capsys.readouterr().err
    # line 6 of the .TcPOU file (the XML header and the POU element come first)
    assert err.count("\n") == 1 and "MAIN.TcPOU:6: unknown type T_Unknown" in err


def test_debug_shows_the_traceback_as_a_process() -> None:
    cmd = [sys.executable, "-m", "fakes.softplc", "nowhere.plcproj", "--debug"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 2
    assert "Traceback" in done.stderr and done.stderr.rstrip().endswith(
        "nowhere.plcproj: no such file (give the path of a .plcproj)"
    )


ARRAYS = Pou(
    "FUNCTION_BLOCK FB_Arr_Test EXTENDS TcUnit.FB_TestSuite\nVAR\n"
    "    a : ARRAY[1..3] OF INT := [1, 2, 3];\n    b : ARRAY[0..2] OF INT := [1, 2, 3];\n"
    "    c : ARRAY[0..2] OF INT := [1, 5, 3];\n    d : ARRAY[1..2] OF INT;\n"
    "    f : ARRAY[1..2, 1..2] OF LREAL := [1.0, 2.0, 3.0, 4.0];\n"
    "    g : ARRAY[0..1, 0..1] OF LREAL := [1.0, 2.0, 3.0, 4.05];\n"
    "    nLocked : INT;\nEND_VAR",
    "TEST('Equal');\nAssertArrayEquals_INT(Expecteds := a, Actuals := b, Message := 'same');\n"
    "AssertArray2dEquals_LREAL(Expecteds := f, Actuals := g, Delta := 0.1, Message := 'near');\n"
    "TEST_FINISHED();\n"
    "TEST('Element');\nAssertArrayEquals_INT(Expecteds := a, Actuals := c, Message := 'elem');\n"
    "TEST_FINISHED();\n"
    "TEST('Size');\nAssertArrayEquals_INT(Expecteds := a, Actuals := d, Message := 'size');\n"
    "TEST_FINISHED();\n"
    "TEST('WriteProtected');\nWRITE_PROTECTED_INT(ADR(nLocked), 7);\n"
    "AssertEquals_INT(Expected := 7, Actual := nLocked, Message := 'written');\n"
    "AssertEquals_UINT(Expected := 100, Message := 'param',\n"
    "    Actual := GVL_Param_TcUnit.MaxNumberOfTestsForEachTestSuite);\nTEST_FINISHED();",
)


def test_array_assertions_write_protected_and_parameters(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    prg = Pou("PROGRAM PRG_TEST\nVAR\n    fbArr : FB_Arr_Test;\nEND_VAR", "TcUnit.RUN();")
    proj = write_project(tmp_path, ARRAYS, prg, tasks=[("PlcTask", 1000, ["PRG_TEST"])],
                         libraries=["TcUnit"])  # fmt: skip
    assert main([str(proj), "--tcunit"]) == 1
    out = capsys.readouterr().out
    assert "tests: 4, passed: 2, failed: 2, skipped: 0" in out
    assert "EXP: ARRAY[2] = 2, ACT: ARRAY[1] = 5, MSG: elem" in out
    assert "EXP: SIZE = 3, ACT: SIZE = 2, MSG: size, size of arrays not matching." in out


def test_a_run_time_error_outside_the_suites_is_one_line_and_status_3(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    main_prg = Pou("PROGRAM MAIN\nVAR\n    a : ARRAY[0..1] OF INT;\n    i : INT := 5;\nEND_VAR",
                   "a[i] := 1;")  # fmt: skip
    proj = write_project(tmp_path, SUITE, PRG, main_prg,
                         tasks=[("PlcTask", 1000, ["MAIN", "PRG_TEST"])],
                         libraries=["TcUnit"])  # fmt: skip
    assert main([str(proj), "--tcunit"]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "MAIN.TcPOU:" in err and "Traceback" not in err
