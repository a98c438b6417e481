"""TcUnit suites in ST, loaded and run by the soft PLC: passes, failures, multi-cycle tests."""

from __future__ import annotations

import uuid
from pathlib import Path

import pytest

from fakes.softplc import tcunit

SUITE = """FUNCTION_BLOCK FB_Fixture_Test EXTENDS TcUnit.FB_TestSuite
VAR
    fbTimer : TON;      // for the multi-cycle test
    nTimerCycles : INT; // cycles until the timer elapsed
END_VAR
"""
SUITE_BODY = """Passing();
Failing();
TimerElapses();
"""
METHODS = {
    "Passing": """TEST('Passing');
AssertEquals_LREAL(Expected := 3.0, Actual := 1.0 + 2.0, Delta := 1E-9, Message := 'sum');
AssertEquals_DINT(Expected := -7, Actual := -15 / 2, Message := 'division truncates');
AssertTrue(Condition := 5 MOD 3 = 2, Message := 'mod');
AssertEquals(Expected := 7, Actual := 3 + 4, Message := 'generic');
TEST_FINISHED();""",
    "Failing": """TEST('Failing');
AssertEquals_INT(Expected := 4, Actual := 2 + 3, Message := 'deliberately wrong');
TEST_FINISHED();""",
    "TimerElapses": """TEST('TimerElapses');
fbTimer(IN := TRUE, PT := T#5MS);
nTimerCycles := nTimerCycles + 1;
IF fbTimer.Q THEN
    AssertEquals_INT(Expected := 6, Actual := nTimerCycles, Message := 'Q on call 6');
    TEST_FINISHED();
END_IF""",
}
PRG_TEST = """PROGRAM PRG_TEST
VAR
    fbFixture : FB_Fixture_Test;
END_VAR
"""


def _guid() -> str:
    return "{" + str(uuid.UUID(int=uuid.uuid4().int)) + "}"


def _pou(name: str, decl: str, body: str, methods: dict[str, str]) -> str:
    parts = [
        '<?xml version="1.0" encoding="utf-8"?>',
        '<TcPlcObject Version="1.1.0.1" ProductVersion="3.1.4024.0">',
        f'  <POU Name="{name}" Id="{_guid()}" SpecialFunc="None">',
        f"    <Declaration><![CDATA[{decl}]]></Declaration>",
        f"    <Implementation><ST><![CDATA[{body}]]></ST></Implementation>",
    ]
    for m, text in methods.items():
        parts += [
            f'    <Method Name="{m}" Id="{_guid()}">',
            f"      <Declaration><![CDATA[METHOD {m}\n]]></Declaration>",
            f"      <Implementation><ST><![CDATA[{text}]]></ST></Implementation>",
            "    </Method>",
        ]
    parts += ["  </POU>", "</TcPlcObject>", ""]
    return "\n".join(parts)


def write_project(root: Path, call_run_in_task: bool) -> Path:
    (root / "POUs").mkdir()
    (root / "POUs" / "FB_Fixture_Test.TcPOU").write_text(
        _pou("FB_Fixture_Test", SUITE, SUITE_BODY, METHODS)
    )
    body = "TcUnit.RUN();" if call_run_in_task else ";"
    (root / "POUs" / "PRG_TEST.TcPOU").write_text(_pou("PRG_TEST", PRG_TEST, body, {}))
    (root / "PlcTask.TcTTO").write_text(
        '<?xml version="1.0" encoding="utf-8"?>\n<TcPlcObject Version="1.1.0.1">\n'
        f'  <Task Name="PlcTask" Id="{_guid()}"><CycleTime>1000</CycleTime>'
        "<Priority>20</Priority><PouCall><Name>PRG_TEST</Name></PouCall></Task>\n</TcPlcObject>\n"
    )
    items = ["POUs\\FB_Fixture_Test.TcPOU", "POUs\\PRG_TEST.TcPOU", "PlcTask.TcTTO"]
    compiles = "".join(f'<Compile Include="{i}"><SubType>Code</SubType></Compile>' for i in items)
    proj = root / "Fixture.plcproj"
    proj.write_text(
        '<?xml version="1.0" encoding="utf-8"?>\n'
        '<Project DefaultTargets="Build" xmlns="http://schemas.microsoft.com/developer/msbuild/2003">'
        "<PropertyGroup><Name>Fixture</Name></PropertyGroup>"
        f"<ItemGroup>{compiles}</ItemGroup>"
        '<ItemGroup><PlaceholderReference Include="TcUnit"><DefaultResolution>TcUnit, * '
        "(www.tcunit.org)</DefaultResolution><Namespace>TcUnit</Namespace>"
        "</PlaceholderReference></ItemGroup></Project>\n"
    )
    return proj


@pytest.mark.parametrize("call_run_in_task", [True, False], ids=["RUN-in-task", "harness-RUN"])
def test_st_suite_reports_passes_failures_and_multi_cycle_tests(
    tmp_path: Path, call_run_in_task: bool
) -> None:
    from fakes.softplc import load_project

    rt = load_project(write_project(tmp_path, call_run_in_task))
    state = tcunit.run_suites(rt, max_cycles=50)
    got = {c.id: c for c in tcunit.cases(state, 50)}
    prefix = "PRG_TEST.fbFixture::"
    assert set(got) == {prefix + "Passing", prefix + "Failing", prefix + "TimerElapses"}
    assert got[prefix + "Passing"].passed, got[prefix + "Passing"].message
    assert got[prefix + "TimerElapses"].passed, got[prefix + "TimerElapses"].message
    failing = got[prefix + "Failing"]
    assert not failing.passed
    assert failing.message == "EXP: 4, ACT: 5, MSG: deliberately wrong"
    assert state.cycles < 10  # stopped once the timer test finished, not at the budget


def test_a_run_time_error_in_a_suite_names_the_st_line(tmp_path: Path) -> None:
    from fakes.softplc import load_project

    proj = write_project(tmp_path, call_run_in_task=True)
    pou = tmp_path / "POUs" / "FB_Fixture_Test.TcPOU"
    broken = "nTimerCycles := 1;\nnTimerCycles := 10 / (nTimerCycles - 1);\n"
    pou.write_text(pou.read_text().replace(SUITE_BODY, broken + SUITE_BODY))
    state = tcunit.run_suites(load_project(proj), max_cycles=5)
    got = {c.id: c for c in tcunit.cases(state, 5)}
    problem = got["PRG_TEST.fbFixture::<suite>"].message
    assert "run-time error" in problem and "FB_Fixture_Test.TcPOU:" in problem
