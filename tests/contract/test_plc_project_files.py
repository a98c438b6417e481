"""plc/'s project files: the tasks TwinCAT runs, the local 64-bit target, the library references;
and the soft PLC reading the same files (the cell in PlcTask, the ST tests once in TestTask)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from tests.conftest import PLC_PROJECT, REPO

TSPROJ = REPO / "plc" / "CellCtl" / "CellCtl.tsproj"
MSBUILD = "{http://schemas.microsoft.com/developer/msbuild/2003}"
CONTROL_CYCLE_US = 1000  # the cell's 1 ms loop


def _tasks_tsproj() -> dict[str, ET.Element]:
    root = ET.parse(TSPROJ).getroot()
    return {t.findtext("Name", ""): t for t in root.iter("Task")}


def _task_object(name: str) -> ET.Element:
    task = ET.parse(PLC_PROJECT.parent / f"{name}.TcTTO").getroot().find("Task")
    assert task is not None
    return task


def test_the_project_targets_the_local_64_bit_runtime() -> None:
    project = ET.parse(TSPROJ).getroot().find("Project")
    assert project is not None
    assert "TargetNetId" not in project.attrib  # local target: XAE writes no NetId
    assert project.get("Target64Bit") == "true"


def test_system_tasks_and_plc_task_objects_agree() -> None:
    tasks = _tasks_tsproj()
    assert set(tasks) == {"PlcTask", "TestTask"}
    contexts = {
        c.findtext("Name"): c for c in ET.parse(TSPROJ).getroot().iter("Context")
    }  # the PLC instance's task contexts
    for name, task in tasks.items():
        obj = _task_object(name)
        cycle_us = int(obj.findtext("CycleTime", "0"))
        assert int(task.get("CycleTime", "0")) == cycle_us * 10  # 100 ns units
        assert int(contexts[name].findtext("CycleTime", "0")) == cycle_us * 1000  # ns
        assert (
            task.get("Priority") == obj.findtext("Priority") == contexts[name].findtext("Priority")
        )
    assert int(_task_object("PlcTask").findtext("CycleTime", "0")) == CONTROL_CYCLE_US
    test_task = _task_object("TestTask")
    assert [n.text for n in test_task.iter("Name")] == ["PRG_Tests"]
    # a slow task below the control loop's priority (a larger number is a lower priority)
    assert int(test_task.findtext("CycleTime", "0")) > CONTROL_CYCLE_US
    assert int(test_task.findtext("Priority", "0")) > int(
        _task_object("PlcTask").findtext("Priority", "0")
    )


def test_the_usual_library_references() -> None:
    root = ET.parse(PLC_PROJECT).getroot()
    refs = {el.get("Include") for el in root.iter(f"{MSBUILD}PlaceholderReference")}
    assert {"Tc2_Standard", "Tc2_System", "Tc3_Module", "TcUnit"} <= refs
    compiled = {el.get("Include") for el in root.iter(f"{MSBUILD}Compile")}
    assert {"PlcTask.TcTTO", "TestTask.TcTTO"} <= compiled


def test_the_soft_plc_runs_the_cell_each_cycle_and_the_st_tests_once() -> None:
    from fakes.softplc import load_project, tcunit

    rt = load_project(PLC_PROJECT)
    assert [(t.name, t.programs) for t in rt._task_configs] == [
        ("PlcTask", ["MAIN"]),
        ("TestTask", ["PRG_Tests"]),
    ]
    assert rt.tick_ns == CONTROL_CYCLE_US * 1000
    rt.run(25)  # TestTask runs at 0, 10 and 20 ms
    st = tcunit.state_of(rt)
    assert st.suites and st.all_finished()
    assert st.run_calls == 1  # every test finishes in its first cycle; then TcUnit stops
    assert all(t.passed for s, _ in st.suites for t in s.tests.values())
    assert rt.read("GVL_Ads.stStatus.nCycleCount") >= 24  # MAIN ran in every PlcTask cycle
