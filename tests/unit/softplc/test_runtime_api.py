"""The Runtime API: read/write by path, accessors, reset, the CLI, the memory image hook."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from fakes.softplc import PlcLoadError, PlcRuntimeError, load_project
from fakes.softplc.__main__ import main as cli_main
from tests.unit.softplc.stproj import Dut, Gvl, Pou, write_project

ST_POINT = Dut("""TYPE ST_Point :
STRUCT
    fX : LREAL;
    fZ : REAL;
    aTags : ARRAY[1..2] OF INT;
END_STRUCT
END_TYPE""")
GVL_IO = Gvl(
    "GVL_IO",
    """{attribute 'qualified_only'}
VAR_GLOBAL
    nIn AT %I* : DINT;
    nOut AT %Q* : DINT;
END_VAR""",
)
MAIN = Pou(
    """PROGRAM MAIN
VAR
    stPoint : ST_Point;
    aBuf : ARRAY[-2..2] OF INT;
    aM : ARRAY[0..1, 0..2] OF BYTE;
    nCount : UDINT;
    bFlag : BOOL;
    sName : STRING(8) := 'cell';
    fbT : TON;
    fR : REAL;
END_VAR""",
    """nCount := nCount + 1;
GVL_IO.nOut := GVL_IO.nIn * 2;
stPoint.fZ := stPoint.fZ + 0.5;
aBuf[-2] := aBuf[-2] + 1;
fbT(IN := bFlag, PT := T#2MS);""",
)


@pytest.fixture()
def rt(tmp_path: Path):  # type: ignore[no-untyped-def]
    return load_project(write_project(tmp_path, ST_POINT, GVL_IO, MAIN))


def test_read_write_member_and_element_paths(rt) -> None:  # type: ignore[no-untyped-def]
    rt.write("GVL_IO.nIn", 21)
    rt.write("MAIN.aM[1, 2]", 200)
    rt.write("main.stpoint.ATAGS[2]", -3)  # names compare case-insensitively
    rt.run(3)
    assert rt.read("GVL_IO.nOut") == 42
    assert rt.read("MAIN.aBuf[-2]") == 3
    assert rt.read("MAIN.aM") == [0, 0, 0, 0, 0, 200]
    assert rt.read("MAIN.stPoint") == {"fX": 0.0, "fZ": 1.5, "aTags": [0, -3]}
    assert rt.read("MAIN.fbT.Q") is False
    assert rt.instances["MAIN"].stPoint.aTags == [0, -3]  # live objects, declared spelling
    assert rt.cycle_count == 3 and rt.time_ns == 3_000_000


def test_write_checks_types_and_ranges(rt) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match="outside UDINT"):
        rt.write("MAIN.nCount", -1)
    with pytest.raises(TypeError, match="BOOL needs"):
        rt.write("MAIN.bFlag", 1)
    with pytest.raises(ValueError, match="exceed STRING"):
        rt.write("MAIN.sName", "much too long")
    with pytest.raises(KeyError, match=r"index 3 outside -2\.\.2"):
        rt.read("MAIN.aBuf[3]")
    with pytest.raises(KeyError, match="no member nNope"):
        rt.read("MAIN.nNope")
    rt.write("MAIN.fR", 0.1)
    assert rt.read("MAIN.fR") == pytest.approx(0.1, abs=1e-8) and rt.read("MAIN.fR") != 0.1
    rt.write("MAIN.stPoint", {"fX": 2.0, "aTags": [5, 6]})
    assert rt.read("MAIN.stPoint") == {"fX": 2.0, "fZ": 0.0, "aTags": [5, 6]}


def test_element_paths_resolve_as_the_whole_path_does(rt) -> None:  # type: ignore[no-untyped-def]
    # elements of one array share the array's resolution (a ring read element by element);
    # each one still lands where locate() says and fails with locate()'s words
    from fakes.softplc.access import locate

    for path in ("MAIN.aBuf[-1]", "MAIN.aBuf[2]", "MAIN.aM[1,0]", "MAIN.stPoint.aTags[1]"):
        rt.write(path, 7)
        acc = rt._acc
        assert acc._locate(path) == locate(rt.model, path, acc.roots)
        assert rt.read(path) == 7
    assert rt.read("MAIN.aM") == [0, 0, 0, 7, 0, 0]
    rt.instances["MAIN"].aBuf[4] = 9
    assert rt.read("MAIN.aBuf[2]") == 9 and rt.read(" MAIN.aBuf [ 1 ] ") == 0
    assert rt.read("MAIN.aM[0, 2]") == 0 and "MAIN.aM[0, 2]" not in rt._acc.cache
    bad_paths = {
        "MAIN.aBuf[9]": r"index 9 outside -2\.\.2",
        "MAIN.aM[1]": "needs 2 index",
        "MAIN.aBuf[x]": "must be integers",
        "MAIN.nCount[1]": "non-array",
        "MAIN.aNope[1]": "no member aNope",
    }
    for bad, words in bad_paths.items():
        with pytest.raises(KeyError, match=words):
            rt.read(bad)


def test_accessor_closures_track_the_live_value(rt) -> None:  # type: ignore[no-untyped-def]
    get, set_ = rt.accessor("GVL_IO.nIn")
    get_out, _ = rt.accessor("GVL_IO.nOut")
    for v in (1, 2, 3):
        set_(v)
        rt.run(1)
        assert get() == v and get_out() == 2 * v


def test_reset_is_a_cold_start(rt) -> None:  # type: ignore[no-untyped-def]
    rt.write("MAIN.bFlag", True)
    get, _ = rt.accessor("MAIN.nCount")
    rt.run(5)
    assert rt.read("MAIN.fbT.Q") is True
    rt.reset()
    assert (rt.cycle_count, rt.time_ns, get()) == (0, 0, 0)
    assert rt.read("MAIN.sName") == "cell"
    assert rt.read("MAIN.bFlag") is False
    rt.run(2)
    assert get() == 2
    assert rt.read("TwinCAT_SystemInfoVarList._TaskInfo[1].CycleCount") == 2


def test_image_is_built_from_the_model(rt) -> None:  # type: ignore[no-untyped-def]
    names = {s.name for s in rt.symbols()}
    assert {"GVL_IO.nIn", "MAIN.stPoint"} <= names


def test_runtime_errors_name_the_st_line(tmp_path: Path) -> None:
    main = Pou("PROGRAM MAIN\nVAR\n    a : ARRAY[0..3] OF INT;\n    i : UINT := 2;\nEND_VAR",
               "i := i + 1;\na[i] := 1;")  # fmt: skip
    rt = load_project(write_project(tmp_path, main))
    rt.run(1)
    with pytest.raises(PlcRuntimeError, match=r"MAIN\.TcPOU:11: array index out of bounds"):
        rt.run(1)


def test_cli_prints_json_after_n_cycles(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    proj = write_project(tmp_path, ST_POINT, GVL_IO, MAIN)
    rc = cli_main([str(proj), "--cycles", "4", "--json", "--watch", "MAIN.nCount",
                   "MAIN.stPoint.fZ", "MAIN.aBuf[-2]", "MAIN.stPoint"])  # fmt: skip
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out == {"MAIN.nCount": 4, "MAIN.stPoint.fZ": 2.0, "MAIN.aBuf[-2]": 4,
                   "MAIN.stPoint": {"fX": 0.0, "fZ": 2.0, "aTags": [0, 0]}}  # fmt: skip


def test_cli_exits_non_zero_with_the_load_error(tmp_path: Path) -> None:
    main = Pou("PROGRAM MAIN\nVAR\n    n : INT;\nEND_VAR", "n := nMissing;")
    proj = write_project(tmp_path, main)
    res = subprocess.run([sys.executable, "-m", "fakes.softplc", str(proj), "--json"],
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert res.returncode != 0
    assert "MAIN.TcPOU:9: undeclared name nMissing" in res.stderr
    assert res.stdout == ""


def test_tasks_selects_which_tasks_run(tmp_path: Path) -> None:
    """As a TwinCAT configuration that disables a task: the test task's program is not called."""
    prg = Pou("PROGRAM PRG_Tests\nVAR\n    nRuns : UDINT;\nEND_VAR", "nRuns := nRuns + 1;")
    proj = write_project(
        tmp_path,
        ST_POINT,
        GVL_IO,
        MAIN,
        prg,
        tasks=[("PlcTask", 1000, ["MAIN"]), ("TestTask", 10000, ["PRG_Tests"])],
    )
    every = load_project(proj)
    every.run(20)
    assert (every.read("MAIN.nCount"), every.read("PRG_Tests.nRuns")) == (20, 2)
    cell = load_project(proj, tasks=["plctask"])  # names as TwinCAT's: case-insensitive
    cell.run(20)
    assert (cell.read("MAIN.nCount"), cell.read("PRG_Tests.nRuns")) == (20, 0)
    assert cell.tick_ns == 1_000_000
    with pytest.raises(PlcLoadError, match=r"no task 'SlowTask'.*its tasks: PlcTask, TestTask"):
        load_project(proj, tasks=["SlowTask"])
    with pytest.raises(PlcLoadError, match="no task selected"):
        load_project(proj, tasks=[])
