"""The library subsets in ST (fakes/softplc/lib/): Tc2_System's counters, clock and logger,
Tc2_Utilities' text functions, and the load error for a library the soft PLC does not have."""

from __future__ import annotations

from pathlib import Path

import pytest

from fakes.softplc import PlcLoadError, Runtime, load_project
from tests.unit.softplc.stproj import Pou, write_project

LIBS = ["Tc2_Standard", "Tc2_System", "Tc2_Utilities"]


def _run(
    tmp_path: Path, decl: str, impl: str, cycles: int = 1, libs: list[str] | None = None
) -> Runtime:
    rt = load_project(write_project(tmp_path, Pou("PROGRAM MAIN\n" + decl, impl),
                                    libraries=libs or LIBS))  # fmt: skip
    rt.run(cycles)
    return rt


def test_tc2_system_counter_clock_and_log(tmp_path: Path) -> None:
    rt = _run(
        tmp_path,
        "VAR\n    fbCpu : GETCPUCOUNTER;\n    fbSys : GETSYSTEMTIME;\n    nLo : UDINT;\n"
        "    nSys : ULINT;\n    nMax : UDINT;\n    s : T_MaxString;\nEND_VAR",
        "fbCpu();\nnLo := fbCpu.cpuCntLoDW;\nfbSys();\nnSys := F_GetSystemTime();\n"
        "nMax := MAX_STRING_LENGTH;\n"
        "ADSLOGSTR(msgCtrlMask := ADSLOG_MSGTYPE_WARN, msgFmtStr := 'axis %s', strArg := 'X');",
        cycles=4,
    )
    assert rt.read("MAIN.nLo") == 30_000  # the 4th cycle starts at 3 ms = 30 000 x 100 ns
    assert rt.read("MAIN.nMax") == 255
    # 2026-01-01 as a FILETIME (100 ns since 1601-01-01), plus the 3 ms
    assert rt.read("MAIN.nSys") == 134_116_992_000_000_000 + 30_000
    assert rt.library_state("Tc2_System")["log"][-1] == (2, "axis X")


@pytest.mark.parametrize(
    ("expr", "text"),
    [
        ("F_ToLCase('AbC')", "abc"),
        ("F_ToUCase('AbC')", "ABC"),
        ("F_LTrim('  x ')", "x "),
        ("F_RTrim('  x ')", "  x"),
        ("DWORD_TO_HEXSTR(255, 4, FALSE)", "00FF"),
        ("DWORD_TO_HEXSTR(in := 171, iPrecision := 0, bLoCase := TRUE)", "ab"),
        ("DWORD_TO_DECSTR(42, 5)", "00042"),
        ("DWORD_TO_BINSTR(5, 8)", "00000101"),
        ("LREAL_TO_FMTSTR(2.3456, 2, TRUE)", "2.35"),
        ("LREAL_TO_FMTSTR(2.3456, 2, FALSE)", "2.34"),
    ],
)
def test_tc2_utilities_text_functions(tmp_path: Path, expr: str, text: str) -> None:
    rt = _run(tmp_path, "VAR\n    s : T_MaxString;\nEND_VAR", f"s := {expr};")
    assert rt.read("MAIN.s") == text


def test_systemtime_to_string(tmp_path: Path) -> None:
    rt = _run(
        tmp_path,
        "VAR\n    t : TIMESTRUCT := (wYear := 2026, wMonth := 3, wDay := 9, wHour := 7,"
        " wMinute := 5, wSecond := 4, wMilliseconds := 21);\n    s : STRING(24);\nEND_VAR",
        "s := SYSTEMTIME_TO_STRING(t);",
    )
    assert rt.read("MAIN.s") == "2026-03-09-07:05:04.021"


def test_a_name_from_an_unreferenced_library_names_the_library(tmp_path: Path) -> None:
    with pytest.raises(PlcLoadError, match=r"TcPOU:\d+: unknown name F_ToLCase.*Tc2_Utilities"):
        _run(tmp_path, "VAR\n    s : T_MaxString;\nEND_VAR", "s := F_ToLCase('A');",
             libs=["Tc2_Standard", "Tc2_System"])  # fmt: skip


def test_a_name_from_a_library_the_soft_plc_lacks_names_it(tmp_path: Path) -> None:
    with pytest.raises(PlcLoadError, match=r"TcPOU:\d+: unknown type MC_MoveAbsolute.*Tc2_MC2"):
        _run(tmp_path, "VAR\n    fbMove : MC_MoveAbsolute;\nEND_VAR", "fbMove();")


def test_mc_power_and_mc_reset_on_an_axis_ref(tmp_path: Path) -> None:
    rt = _run(
        tmp_path,
        "VAR\n    stAxis : AXIS_REF;\n    fbPower : MC_Power;\n    fbReset : MC_Reset;\n"
        "    bReset : BOOL;\n    bStatus : BOOL;\n    nCtrl : DWORD;\nEND_VAR",
        "fbPower(Enable := TRUE, Enable_Positive := TRUE, Override := 50.0, Axis := stAxis);\n"
        "fbReset(Execute := bReset, Axis := stAxis);\n"
        "bStatus := fbPower.Status;\nnCtrl := stAxis.PlcToNc.ControlDWord;",
        libs=[*LIBS, "Tc2_MC2"],
    )
    assert rt.read("MAIN.nCtrl") == 0b011 and rt.read("MAIN.stAxis.PlcToNc.Override") == 500_000
    assert rt.read("MAIN.bStatus") is False  # the drive has not reported itself enabled
    rt.write("MAIN.stAxis.NcToPlc.StateDWord", 1)
    rt.write("MAIN.stAxis.NcToPlc.ErrorCode", 0x4550)
    rt.run(1)
    assert rt.read("MAIN.fbPower.Error") is True and rt.read("MAIN.fbPower.ErrorID") == 0x4550
    rt.write("MAIN.bReset", True)
    rt.run(2)
    assert rt.read("MAIN.fbReset.Done") is True and rt.read("MAIN.bStatus") is True


def test_an_mc_function_block_the_subset_lacks_is_named(tmp_path: Path) -> None:
    with pytest.raises(PlcLoadError, match=r"MC_Home is part of Tc2_MC2; the soft PLC"):
        _run(tmp_path, "VAR\n    fbMove : MC_Home;\nEND_VAR", "fbMove();",
             libs=[*LIBS, "Tc2_MC2"])  # fmt: skip


def test_a_library_constant_in_an_array_bound_names_the_library(tmp_path: Path) -> None:
    # S_OK is Tc3_Module's; the project does not reference Tc3_Module
    with pytest.raises(PlcLoadError, match=r"MAIN\.TcPOU:\d+: unknown name S_OK.*Tc3_Module"):
        _run(tmp_path, "VAR\n    a : ARRAY[0..S_OK] OF INT;\nEND_VAR", ";")
