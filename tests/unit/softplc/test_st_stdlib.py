"""Standard function blocks (timers, edges, bistables, counters) and task information."""

from __future__ import annotations

from pathlib import Path

from fakes.softplc import load_project
from tests.unit.softplc.stproj import Pou, write_project


def _trace(
    tmp_path: Path,
    decl: str,
    body: str,
    watch: list[str],
    cycles: int,
    inputs: dict[int, dict[str, object]] | None = None,
) -> list[tuple[object, ...]]:
    """Run cycle by cycle, applying ``inputs[cycle]`` before it, recording ``watch`` after."""
    rt = load_project(write_project(tmp_path, Pou("PROGRAM MAIN\n" + decl, body)))
    out = []
    for c in range(cycles):
        for name, value in (inputs or {}).get(c, {}).items():
            rt.write(name, value)
        rt.run(1)
        out.append(tuple(rt.read(w) for w in watch))
    return out


def test_ton_turns_on_after_pt_counted_in_cycles(tmp_path: Path) -> None:
    # 1 ms task: IN rises in cycle 0 (t = 0 ms); Q at the first call with ET >= PT, cycle 3
    trace = _trace(
        tmp_path,
        "VAR\n t : TON;\n bIn : BOOL := TRUE;\nEND_VAR",
        "t(IN := bIn, PT := T#3MS);",
        ["MAIN.t.Q", "MAIN.t.ET"],
        6,
        {5: {"MAIN.bIn": False}},
    )
    assert trace == [(False, 0), (False, 1), (False, 2), (True, 3), (True, 3), (False, 0)]


def test_tof_holds_q_for_pt_after_in_falls(tmp_path: Path) -> None:
    trace = _trace(
        tmp_path,
        "VAR\n t : TOF;\n bIn : BOOL := TRUE;\nEND_VAR",
        "t(IN := bIn, PT := T#2MS);",
        ["MAIN.t.Q", "MAIN.t.ET"],
        5,
        {1: {"MAIN.bIn": False}},
    )
    assert trace == [(True, 0), (True, 0), (True, 1), (False, 2), (False, 2)]


def test_tp_gives_a_pulse_of_pt(tmp_path: Path) -> None:
    trace = _trace(
        tmp_path,
        "VAR\n t : TP;\n bIn : BOOL := TRUE;\nEND_VAR",
        "t(IN := bIn, PT := T#2MS);",
        ["MAIN.t.Q", "MAIN.t.ET"],
        5,
        {1: {"MAIN.bIn": False}},
    )
    # the pulse runs its full length although IN fell; ET resets once IN is FALSE after it
    assert trace == [(True, 0), (True, 1), (False, 2), (False, 0), (False, 0)]


def test_edges_bistables_and_counters(tmp_path: Path) -> None:
    decl = """VAR
    bClk : BOOL;
    rt : R_TRIG;
    ft : F_TRIG;
    rs : RS;
    sr : SR;
    cu : CTU;
    cd : CTD;
    nR, nF : INT;
END_VAR"""
    body = """rt(CLK := bClk);
ft(CLK := bClk);
IF rt.Q THEN nR := nR + 1; END_IF
IF ft.Q THEN nF := nF + 1; END_IF
rs(SET := bClk, RESET1 := ft.Q);
sr(SET1 := rt.Q, RESET := TRUE);
cu(CU := bClk, RESET := FALSE, PV := 2);
cd(CD := bClk, LOAD := cd.CV = 0 AND NOT bClk AND nR = 0, PV := 5);"""
    clk = [False, True, True, False, True, False, True]
    trace = _trace(
        tmp_path,
        decl,
        body,
        ["MAIN.nR", "MAIN.nF", "MAIN.rs.Q1", "MAIN.sr.Q1", "MAIN.cu.CV", "MAIN.cu.Q", "MAIN.cd.CV"],
        len(clk),
        {i: {"MAIN.bClk": v} for i, v in enumerate(clk)},
    )
    assert [t[0] for t in trace] == [0, 1, 1, 1, 2, 2, 3]  # rising edges
    assert [t[1] for t in trace] == [0, 0, 0, 1, 1, 2, 2]  # falling edges (none at start)
    assert [t[2] for t in trace] == [False, True, True, False, True, False, True]
    assert [t[3] for t in trace] == [False, True, False, False, True, False, True]  # set dominant
    assert [t[4] for t in trace] == [0, 1, 1, 1, 2, 2, 3]
    assert [t[5] for t in trace] == [False, False, False, False, True, True, True]
    assert [t[6] for t in trace] == [5, 4, 4, 4, 3, 3, 2]


def test_task_info_cycle_time_and_count(tmp_path: Path) -> None:
    main = Pou(
        """PROGRAM MAIN
VAR
    nIdx : DINT;
    nCycleTime : UDINT;
    nCount : UDINT;
    fbIdx : GETCURTASKINDEX;
    nIdx2 : BYTE;
    bFirst : BOOL;
    nFirsts : INT;
END_VAR""",
        """nIdx := GETCURTASKINDEXEX();
fbIdx();
nIdx2 := fbIdx.index;
nCycleTime := TwinCAT_SystemInfoVarList._TaskInfo[nIdx].CycleTime;
nCount := _TaskInfo[fbIdx.index].CycleCount;
IF _TaskInfo[nIdx].FirstCycle THEN
    nFirsts := nFirsts + 1;
END_IF""",
    )
    rt = load_project(write_project(tmp_path, main, tasks=[("PlcTask", 2000, ["MAIN"])]))
    rt.run(7)
    assert rt.read("MAIN.nIdx") == 1
    assert rt.read("MAIN.nIdx2") == 1
    assert rt.read("MAIN.nCycleTime") == 20000  # 2 ms in 100 ns units
    assert rt.read("MAIN.nCount") == 7
    assert rt.read("MAIN.nFirsts") == 1
    assert rt.time_ns == 14_000_000


def test_tasks_run_at_their_own_cycle_times(tmp_path: Path) -> None:
    fast = Pou(
        "PROGRAM PRG_Fast\nVAR\n    n : UDINT;\n    nTask : DINT;\nEND_VAR",
        "n := n + 1;\nnTask := GETCURTASKINDEXEX();",
    )
    slow = Pou(
        "PROGRAM PRG_Slow\nVAR\n    n : UDINT;\n    nSeenFast : UDINT;\n    t : TON;\n"
        "    nTask : DINT;\nEND_VAR",
        "n := n + 1;\nnSeenFast := PRG_Fast.n;\nt(IN := TRUE, PT := T#10MS);\n"
        "nTask := GETCURTASKINDEXEX();",
    )
    proj = write_project(
        tmp_path,
        fast,
        slow,
        tasks=[("SlowTask", 5000, ["PRG_Slow"]), ("FastTask", 1000, ["PRG_Fast"])],
    )
    rt = load_project(proj)
    rt.run(12)  # base tick 1 ms: fast runs 12 times, slow at 0, 5 and 10 ms
    assert rt.read("PRG_Fast.n") == 12
    assert rt.read("PRG_Slow.n") == 3
    assert rt.read("PRG_Slow.t.Q") is True
    assert (rt.read("PRG_Fast.nTask"), rt.read("PRG_Slow.nTask")) == (2, 1)
    assert rt.cycle_count == 12
    assert rt.tick_ns == 1_000_000


def test_time_function_reads_the_cycle_start(tmp_path: Path) -> None:
    main = Pou("PROGRAM MAIN\nVAR\n    t : TIME;\n    lt : LTIME;\nEND_VAR",
               "t := TIME();\nlt := LTIME();")  # fmt: skip
    rt = load_project(write_project(tmp_path, main, tasks=[("PlcTask", 2000, ["MAIN"])]))
    rt.run(4)
    assert (rt.read("MAIN.t"), rt.read("MAIN.lt")) == (6, 6_000_000)
