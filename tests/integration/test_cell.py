"""The composed cell: PLC cycle, I/O map and plant stepped together; hooks; fault injection.

Most tests run the cell with a stand-in runtime (a Python program doing what the fixture ST
project does), so they test the composition, not the compiler. ``test_fixture_project_*`` runs
the fixture ST project on the soft PLC itself.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import fakes.softplc
from fakes.cell import Cell
from fakes.plant import DriveState
from tests.unit.plant.fake_runtime import FakeRuntime

FIXTURE = Path(__file__).resolve().parent.parent / "fixtures" / "cell"
SIM = FIXTURE / "sim.yaml"
INC_PER_M = 10_000_000
K_E = 3000.0  # N/m, the fixture scenario's workpiece


def fake_cell() -> tuple[Cell, FakeRuntime]:
    runtime = FakeRuntime()
    return Cell.from_config(SIM, runtime=runtime), runtime


def test_drives_enable_and_the_tool_descends_to_contact() -> None:
    cell, rt = fake_cell()
    assert cell.cycle_s == 0.001
    cell.step(10)
    assert all(d.state is DriveState.OPERATION_ENABLED for d in cell.plant.drives)
    assert rt.read("GVL_IO.aAxisIn[3].nModeDisplay") == 9
    cell.run_for(0.5)
    vz = cell.plant.velocity_m_per_s[2]
    assert vz == pytest.approx(-0.02, rel=1e-3)
    assert rt.read("GVL_IO.aAxisIn[3].nVelocity") == round(vz * INC_PER_M)
    for _ in range(3000):
        cell.step()
        if rt.main.bContact:
            break
    assert rt.main.bContact
    assert 0.9 < cell.time_s < 1.3  # 20 mm at 20 mm/s, plus enabling and the servo lag
    assert rt.main.fFz > 5.0
    cell.run_for(0.5)
    assert abs(cell.plant.velocity_m_per_s[2]) < 1e-4
    state = cell.plant_state()
    assert state["drive_states"] == ["OPERATION_ENABLED"] * 3
    assert state["normal_force_n"] == cell.plant.normal_force_n > 5.0
    assert state["sensor_fault"] == "none"
    depth = -cell.plant.surface_distance_m
    assert cell.plant.normal_force_n == pytest.approx(K_E * depth)
    assert rt.main.fFz == pytest.approx(K_E * depth, abs=0.75)  # noise sigma 0.15 N


def test_plc_sees_the_plant_one_cycle_late_and_counters_agree() -> None:
    cell, rt = fake_cell()
    cell.run_for(0.3)
    z_before = cell.plant.outputs.axes[2].position
    cell.step()
    # The PLC ran on the feedback of the previous plant step.
    assert rt.read("GVL_IO.aAxisIn[3].nPosition") == z_before
    assert cell.plant.outputs.axes[2].position != z_before
    assert rt.read("GVL_IO.stFtIn.nSampleCounter") == cell.cycle_count - 1
    assert rt.cycle_count == cell.cycle_count


def test_hooks_run_after_every_cycle_in_order() -> None:
    cell, rt = fake_cell()
    seen: list[tuple[str, int, int]] = []

    def first(c: Cell) -> None:
        seen.append(("a", c.cycle_count, rt.cycle_count))

    def second(c: Cell) -> None:
        seen.append(("b", c.cycle_count, c.plant.cycle_count))

    cell.add_hook(first)
    cell.add_hook(second)
    cell.step(2)
    assert seen == [("a", 1, 1), ("b", 1, 1), ("a", 2, 2), ("b", 2, 2)]
    cell.remove_hook(first)
    cell.step()
    assert seen[-1] == ("b", 3, 3) and len(seen) == 5


def test_drive_fault_is_reset_by_the_plc_only_after_clearing() -> None:
    cell, rt = fake_cell()
    cell.step(10)
    cell.drive_fault(2)
    cell.step(20)  # the program keeps pulsing bit 7: refused while the cause is present
    assert cell.plant.drives[1].state is DriveState.FAULT
    assert rt.read("GVL_IO.aAxisIn[2].nErrorCode") == 0x2310
    cell.clear_faults()
    cell.step(10)
    assert cell.plant.drives[1].state is DriveState.OPERATION_ENABLED
    assert rt.read("GVL_IO.aAxisIn[2].nErrorCode") == 0


def test_estop_reaches_the_plc_and_the_program_stops_the_axis() -> None:
    cell, rt = fake_cell()
    cell.run_for(0.3)
    assert cell.plant.velocity_m_per_s[2] < -0.01
    cell.estop()
    cell.step()
    assert rt.read("GVL_IO.bEStopOk") is False
    cell.run_for(0.3)
    assert abs(cell.plant.velocity_m_per_s[2]) < 1e-4
    cell.estop(False)
    cell.run_for(0.3)
    assert rt.read("GVL_IO.bEStopOk") is True
    assert cell.plant.velocity_m_per_s[2] < -0.01


def test_sensor_faults_reach_the_plc() -> None:
    cell, rt = fake_cell()
    cell.step(5)
    cell.freeze_sensor()
    cell.step(2)
    frozen = rt.read("GVL_IO.stFtIn.nSampleCounter")
    cell.step(5)
    assert rt.read("GVL_IO.stFtIn.nSampleCounter") == frozen
    cell.clear_faults()
    cell.corrupt_sensor()
    cell.step(2)
    assert rt.read("GVL_IO.stFtIn.nStatus") & (1 << 31)
    assert rt.read("GVL_IO.stFtIn.nSampleCounter") > frozen


def test_shifted_surface_is_met_earlier() -> None:
    cell, rt = fake_cell()
    cell.shift_surface(+10.0)  # half of the 20 mm start height
    for _ in range(3000):
        cell.step()
        if rt.main.bContact:
            break
    assert 0.4 < cell.time_s < 0.8


def test_read_write_passthrough_and_base_tick() -> None:
    cell, _ = fake_cell()
    cell.write("MAIN.nCycle", 41)
    cell.step()
    assert cell.read("MAIN.nCycle") == 42
    slow = Cell.from_config(SIM, runtime=FakeRuntime(cycle_time_us=2000))
    assert slow.cycle_s == 0.002
    slow.step(3)
    assert slow.time_s == pytest.approx(0.006)
    assert slow.plant.time_s == pytest.approx(0.006)


def test_fixture_project_enables_drives_on_the_soft_plc() -> None:
    load = getattr(fakes.softplc, "load_project", None)
    if load is None:
        pytest.skip("fakes.softplc.load_project is not available yet")
    cell = Cell.from_config(SIM)
    assert [t.name for t in cell.runtime._task_configs] == ["PlcTask"]  # sim.yaml's plc_tasks
    assert cell.io.direct_count == cell.io.link_count == 33
    cell.step(10)
    assert all(d.state is DriveState.OPERATION_ENABLED for d in cell.plant.drives)
    # What the I/O map wrote into the instances is what the runtime (and so ADS) reads.
    assert cell.read("GVL_IO.aAxisIn[3].nStatusword") & 0x6F == 0x27
    assert cell.read("GVL_IO.aAxisOut[3].nControlword") == 0x0F
    for _ in range(3000):
        cell.step()
        if cell.read("MAIN.bContact"):
            break
    assert cell.read("MAIN.bContact") is True
    assert 0.9 < cell.time_s < 1.3
    assert cell.read("MAIN.fFz") > 5.0
    # The ST program resets a drive fault by pulsing bit 7, once the cause is cleared.
    cell.drive_fault(1)
    cell.step(20)
    assert cell.plant.drives[0].state is DriveState.FAULT
    assert cell.read("GVL_IO.aAxisIn[1].nErrorCode") == 0x2310
    cell.clear_faults()
    cell.step(10)
    assert cell.plant.drives[0].state is DriveState.OPERATION_ENABLED
