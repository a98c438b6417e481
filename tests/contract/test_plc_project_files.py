"""plc/'s project files: the tasks TwinCAT runs (the cell's 1 ms loop and the tests' own slow
task), the local 64-bit target, the library references; and the soft PLC reading the same files."""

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


def test_system_tasks_and_task_objects_agree() -> None:
    tasks = _tasks_tsproj()
    contexts = {c.findtext("Name"): c for c in ET.parse(TSPROJ).getroot().iter("Context")}
    assert set(tasks) == set(contexts) == {"PlcTask", "TestTask"}
    for name, program in (("PlcTask", "MAIN"), ("TestTask", "PRG_Tests")):
        obj = _task_object(name)
        cycle_us = int(obj.findtext("CycleTime", "0"))
        assert int(tasks[name].get("CycleTime", "0")) == cycle_us * 10  # 100 ns units
        assert int(contexts[name].findtext("CycleTime", "0")) == cycle_us * 1000  # ns
        assert tasks[name].get("Priority") == obj.findtext("Priority")
        assert [n.text for n in obj.iter("Name")] == [program]
    assert int(_task_object("PlcTask").findtext("CycleTime", "0")) == CONTROL_CYCLE_US
    # the tests run in their own slower task, below the control loop's priority
    assert int(_task_object("TestTask").findtext("CycleTime", "0")) >= 10 * CONTROL_CYCLE_US
    assert int(tasks["TestTask"].get("Priority", "0")) > int(tasks["PlcTask"].get("Priority", "0"))


def test_the_usual_library_references() -> None:
    root = ET.parse(PLC_PROJECT).getroot()
    refs = {el.get("Include") for el in root.iter(f"{MSBUILD}PlaceholderReference")}
    assert {"Tc2_Standard", "Tc2_System", "Tc3_Module", "TcUnit"} <= refs
    compiled = {el.get("Include") for el in root.iter(f"{MSBUILD}Compile")}
    assert {"PlcTask.TcTTO", "TestTask.TcTTO"} <= compiled


def test_the_soft_plc_loads_the_references_and_runs_the_cell() -> None:
    from fakes.softplc import load_project

    rt = load_project(PLC_PROJECT, tasks=["PlcTask"])  # Tc3_Module need not resolve: unused
    assert [(t.name, t.programs) for t in rt._task_configs] == [("PlcTask", ["MAIN"])]
    rt.run(5)
    assert rt.read("GVL_Ads.stStatus.nCycleCount") >= 4


def test_the_soft_plc_runs_every_task_unless_told_which() -> None:
    import pytest

    from fakes.softplc import PlcLoadError, load_project

    rt = load_project(PLC_PROJECT)
    assert [(t.name, t.programs) for t in rt._task_configs] == [
        ("PlcTask", ["MAIN"]),
        ("TestTask", ["PRG_Tests"]),
    ]
    with pytest.raises(PlcLoadError, match=r"no task 'SlowTask'.*PlcTask, TestTask"):
        load_project(PLC_PROJECT, tasks=["PlcTask", "SlowTask"])
