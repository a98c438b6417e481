"""The composed plant: three drives, surface and sensor stepped together; E-stop and faults."""

from __future__ import annotations

import pytest

from fakes.plant import DriveParams, DriveState, Plant, PlantParams, SensorParams, SurfaceParams
from fakes.plant.drive import ERROR_INJECTED, MODE_CSV

CYCLE_S = 0.001
INC_PER_M = 10_000_000


def make_plant(**kw: object) -> Plant:
    drive = DriveParams(tau_s=0.02)
    settings: dict[str, object] = {
        "drives": (drive, drive, drive),
        "surface": SurfaceParams(stiffness_n_per_m=3000.0),
        "sensor": SensorParams(noise_force_n=0.0, noise_torque_nm=0.0),
        "start_position_m": (0.0, 0.0, 0.01),
    }
    settings.update(kw)
    params = PlantParams(**settings)  # type: ignore[arg-type]
    return Plant(params)


def enable_all(plant: Plant) -> None:
    for cmd in plant.inputs.axes:
        cmd.mode_of_operation = MODE_CSV
    for cw in (0x06, 0x06, 0x07, 0x0F):
        for cmd in plant.inputs.axes:
            cmd.controlword = cw
        plant.step(CYCLE_S)
    assert all(d.state is DriveState.OPERATION_ENABLED for d in plant.drives)


def test_io_records_are_the_drives_own() -> None:
    plant = make_plant()
    assert plant.inputs.axes[2] is plant.drives[2].command
    assert plant.outputs.axes[0] is plant.drives[0].feedback
    assert plant.outputs.ft is plant.sensor.reading
    assert plant.outputs.axes[2].position == 100_000


def test_falling_tool_meets_the_surface_and_the_sensor_reads_it() -> None:
    plant = make_plant()
    enable_all(plant)
    plant.inputs.axes[2].target_velocity = int(-0.02 * INC_PER_M)
    for _ in range(1000):
        plant.step(CYCLE_S)
    assert plant.surface_distance_m < 0.0
    depth = -plant.position_m[2]
    assert plant.normal_force_n == pytest.approx(3000.0 * depth)
    assert plant.outputs.ft.fz == round(3000.0 * depth * 1e6)
    assert plant.outputs.ft.sample_counter == plant.cycle_count
    assert plant.time_s == pytest.approx(plant.cycle_count * CYCLE_S)


def test_shift_surface_moves_the_contact() -> None:
    plant = make_plant()
    plant.shift_surface(+5.0)
    assert plant.surface_distance_m == pytest.approx(0.005)
    plant.shift_surface(-10.0)
    assert plant.surface_distance_m == pytest.approx(0.015)


def test_traverse_with_friction_shows_in_the_lateral_force() -> None:
    plant = make_plant(start_position_m=(0.0, 0.0, -0.003))
    plant.surface.friction_mu = 0.3
    enable_all(plant)
    plant.inputs.axes[0].target_velocity = int(0.02 * INC_PER_M)
    for _ in range(200):
        plant.step(CYCLE_S)
    fn = plant.normal_force_n
    assert fn == pytest.approx(9.0)
    assert plant.outputs.ft.fx == round(-0.3 * fn * 1e6)
    assert plant.position_m[2] == pytest.approx(-0.003)  # friction does not move a stiff servo


def test_estop_only_signals_without_sto_delay() -> None:
    plant = make_plant()
    enable_all(plant)
    plant.estop(True)
    assert plant.outputs.estop_ok is False
    for _ in range(100):
        plant.step(CYCLE_S)
    assert plant.outputs.estop_ok is False
    assert all(d.state is DriveState.OPERATION_ENABLED for d in plant.drives)
    plant.estop(False)
    plant.step(CYCLE_S)
    assert plant.outputs.estop_ok is True


def test_estop_removes_drive_power_after_the_sto_delay() -> None:
    plant = make_plant(estop_sto_delay_s=0.05)
    enable_all(plant)
    plant.estop(True)
    for _ in range(49):
        plant.step(CYCLE_S)
    assert plant.drives[2].state is DriveState.OPERATION_ENABLED
    for _ in range(3):
        plant.step(CYCLE_S)
    assert all(d.state is DriveState.FAULT for d in plant.drives)
    plant.clear_faults()  # releasing the E-stop is part of clearing injected faults
    assert plant.outputs.estop_ok is True
    assert all(d.power_ok for d in plant.drives)


def test_drive_fault_injection_and_clear() -> None:
    plant = make_plant()
    enable_all(plant)
    plant.drive_fault(2)
    plant.step(CYCLE_S)
    assert plant.drives[1].state is DriveState.FAULT
    assert plant.outputs.axes[1].error_code == ERROR_INJECTED
    assert plant.drives[0].state is DriveState.OPERATION_ENABLED
    plant.clear_faults()
    plant.inputs.axes[1].controlword = 0x80
    plant.step(CYCLE_S)
    assert plant.drives[1].state is DriveState.SWITCH_ON_DISABLED
    with pytest.raises(ValueError, match="axis"):
        plant.drive_fault(4)


def test_sensor_fault_injection_through_the_plant() -> None:
    plant = make_plant()
    plant.step(CYCLE_S)
    plant.freeze_sensor()
    counter = plant.outputs.ft.sample_counter
    plant.step(CYCLE_S)
    assert plant.outputs.ft.sample_counter == counter
    plant.clear_faults()
    plant.corrupt_sensor()
    plant.step(CYCLE_S)
    assert plant.outputs.ft.status & (1 << 31)
    plant.corrupt_sensor(garbage=True)
    plant.step(CYCLE_S)
    assert plant.outputs.ft.status == 0


def test_the_sensor_reads_the_tools_inertial_force_while_braking() -> None:
    mass_kg = 2.0
    plant = make_plant(
        sensor=SensorParams(noise_force_n=0.0, noise_torque_nm=0.0, tool_mass_kg=mass_kg),
        start_position_m=(0.0, 0.0, 0.2),
    )
    enable_all(plant)
    at_rest_n = plant.sensor.last_force_n[2]
    for cmd in plant.inputs.axes[2:]:
        cmd.target_velocity = int(-0.1 * INC_PER_M)  # start moving down: the tool accelerates
    for _ in range(5):
        plant.step(CYCLE_S)
    az = plant.tool_accel_m_per_s2[2]
    assert az < -1.0  # accelerating downwards through the lag
    assert plant.sensor.last_force_n[2] - at_rest_n == pytest.approx(-mass_kg * az, rel=1e-9)
