"""Edges of the CiA 402 drive model that mutation testing found unchecked (docs/mutation.md).

The statusword of every state bit by bit (CiA 402 bit numbers written here), the start-up
delay, transitions that must hold their state, longer transport delays, the lag inside an
acceleration limit that does not act, the second-order loop's travel and settling, software
limits at rest, the DINT wrap of the feedback, and the checks of the parameters. Expected values
come from the CiA 402 definitions and the lag's exact solution, not from the model.
"""

from __future__ import annotations

import math

import pytest

from fakes.plant.drive import MODE_CSV, Drive, DriveParams, DriveState
from tests.unit.plant.test_drive import CYCLE_S, INC_PER_M, enabled_drive

# CiA 402 statusword bits
READY, SWITCHED_ON, OP_ENABLED, FAULT = 0x0001, 0x0002, 0x0004, 0x0008
VOLTAGE, QUICK_STOP_OFF, SWITCH_ON_DISABLED, WARNING = 0x0010, 0x0020, 0x0040, 0x0080
REMOTE, FOLLOWS = 0x0200, 0x1000


def _run(drive: Drive, cycles: int) -> None:
    for _ in range(cycles):
        drive.step(CYCLE_S)


def test_the_whole_statusword_of_each_state() -> None:
    drive = Drive(DriveParams())
    assert drive.feedback.statusword == REMOTE  # not ready to switch on: no state bit
    assert drive.feedback.error_code == 0
    drive.step(CYCLE_S)
    assert drive.feedback.statusword == REMOTE | SWITCH_ON_DISABLED  # no voltage bit
    drive.command.mode_of_operation = MODE_CSV
    expected = [
        (0x06, REMOTE | VOLTAGE | QUICK_STOP_OFF | READY),
        (0x07, REMOTE | VOLTAGE | QUICK_STOP_OFF | SWITCHED_ON | READY),
        (0x0F, REMOTE | FOLLOWS | VOLTAGE | QUICK_STOP_OFF | OP_ENABLED | SWITCHED_ON | READY),
        (0x02, REMOTE | VOLTAGE | OP_ENABLED | SWITCHED_ON | READY),  # quick stop active
    ]
    for cw, sw in expected:
        drive.command.controlword = cw
        drive.step(CYCLE_S)
        assert drive.feedback.statusword == sw, hex(cw)


def test_the_warning_bit_adds_to_the_state_bits() -> None:
    drive = enabled_drive(velocity_limit_m_per_s=0.01)
    drive.command.target_velocity = int(0.02 * INC_PER_M)
    drive.step(CYCLE_S)
    enabled = REMOTE | FOLLOWS | VOLTAGE | QUICK_STOP_OFF | OP_ENABLED | SWITCHED_ON | READY
    assert drive.feedback.statusword == enabled | WARNING


def test_a_target_exactly_at_the_velocity_limit_is_no_warning() -> None:
    # 1024 increments per metre: 512 inc/s is exactly 0.5 m/s
    drive = enabled_drive(increments_per_m=1024.0, velocity_limit_m_per_s=0.5)
    drive.command.target_velocity = 512
    _run(drive, 5)
    assert not drive.feedback.statusword & WARNING
    drive.command.target_velocity = 513
    drive.step(CYCLE_S)
    assert drive.feedback.statusword & WARNING


def test_the_startup_takes_exactly_startup_cycles() -> None:
    drive = Drive(DriveParams(startup_cycles=3))
    drive.command.controlword = 0x06
    for _ in range(2):
        drive.step(CYCLE_S)
        assert drive.state is DriveState.NOT_READY_TO_SWITCH_ON
    drive.step(CYCLE_S)
    assert drive.state is DriveState.SWITCH_ON_DISABLED
    drive.step(CYCLE_S)
    assert drive.state is DriveState.READY_TO_SWITCH_ON


@pytest.mark.parametrize(("cw", "state"), [(0x06, "READY_TO_SWITCH_ON"), (0x07, "SWITCHED_ON")])
def test_a_held_controlword_holds_its_state(cw: int, state: str) -> None:
    drive = Drive(DriveParams())
    drive.command.controlword = 0x06
    _run(drive, 2)  # startup, then transition 2 to ready to switch on
    drive.command.controlword = cw
    _run(drive, 5)
    assert drive.state is DriveState[state]


@pytest.mark.parametrize("cw", [0x06, 0x07])
def test_quick_stop_active_is_left_by_enable_operation_only(cw: int) -> None:
    drive = enabled_drive()
    drive.command.controlword = 0x02
    drive.step(CYCLE_S)
    drive.command.controlword = cw  # shutdown or switch on: neither leaves quick stop (16)
    _run(drive, 3)
    assert drive.state is DriveState.QUICK_STOP_ACTIVE
    drive.command.controlword = 0x0F
    drive.step(CYCLE_S)
    assert drive.state is DriveState.OPERATION_ENABLED


@pytest.mark.parametrize(("cw", "steps"), [(0x06, 2), (0x07, 3), (0x02, 5)])
def test_power_removed_outside_operation_enabled_disables_without_a_fault(
    cw: int, steps: int
) -> None:
    drive = Drive(DriveParams())
    drive.command.mode_of_operation = MODE_CSV
    for c in (0x06, 0x06, 0x07, 0x0F, 0x02)[:steps]:
        drive.command.controlword = c
        drive.step(CYCLE_S)
    drive.command.controlword = cw
    drive.step(CYCLE_S)
    assert drive.state in (
        DriveState.READY_TO_SWITCH_ON,
        DriveState.SWITCHED_ON,
        DriveState.QUICK_STOP_ACTIVE,
    )
    drive.power_ok = False
    drive.step(CYCLE_S)
    assert drive.state is DriveState.SWITCH_ON_DISABLED
    assert drive.error_code == 0


def test_a_fault_reset_needs_a_rising_edge_even_when_other_inputs_change() -> None:
    drive = enabled_drive()
    drive.inject_fault()
    drive.command.controlword = 0x80
    _run(drive, 2)  # the reset is refused: the cause is still there
    assert drive.state is DriveState.FAULT
    drive.clear_fault()
    drive.command.mode_of_operation = 8  # another input changes; bit 7 stays high: no edge
    drive.step(CYCLE_S)
    assert drive.state is DriveState.FAULT
    drive.command.controlword = 0x00
    drive.step(CYCLE_S)
    drive.command.controlword = 0x80
    drive.step(CYCLE_S)
    assert drive.state is DriveState.SWITCH_ON_DISABLED


@pytest.mark.parametrize("delay", [2, 3])
def test_a_longer_transport_delay_holds_the_target_that_many_cycles(delay: int) -> None:
    drive = enabled_drive(delay_cycles=delay)
    drive.command.target_velocity = 100_000  # a one-cycle pulse of 0.01 m/s ...
    drive.step(CYCLE_S)
    drive.command.target_velocity = 0
    _run(drive, delay - 1)
    assert drive.velocity_m_per_s == 0.0
    drive.step(CYCLE_S)  # ... reaches the lag `delay` cycles after it was commanded
    v = drive.velocity_m_per_s
    assert v == pytest.approx(0.01 * (1.0 - math.exp(-CYCLE_S / 0.060)), rel=1e-9)
    drive.step(CYCLE_S)  # then the zeros that followed it
    assert drive.velocity_m_per_s == pytest.approx(v * math.exp(-CYCLE_S / 0.060), rel=1e-9)


@pytest.mark.parametrize("tau_s", [0.020, 0.060])
def test_an_acceleration_limit_that_does_not_act_leaves_the_exact_lag(tau_s: float) -> None:
    # 0.02 m/s step: at most 0.02 / tau = 1 m/s^2, well inside a 100 m/s^2 current limit
    drive = enabled_drive(tau_s=tau_s, accel_limit_m_per_s2=100.0)
    target = 0.02
    drive.command.target_velocity = int(target * INC_PER_M)
    _run(drive, 1 + round(tau_s / CYCLE_S))
    assert drive.velocity_m_per_s / target == pytest.approx(1.0 - math.exp(-1.0), abs=1e-9)
    assert drive.position_m == pytest.approx(target * tau_s * math.exp(-1.0), rel=1e-9)


def test_a_limited_deceleration_ramps_down_at_the_limit() -> None:
    # the lag alone would slow down by 18 % of 0.01 m/s in 1 ms; 1 m/s^2 allows 0.001 m/s
    drive = enabled_drive(tau_s=0.005, accel_limit_m_per_s2=1.0, increments_per_m=1024.0)
    drive.command.target_velocity = 16  # 1/64 m/s
    _run(drive, 300)
    assert drive.velocity_m_per_s == 1 / 64
    drive.command.target_velocity = 0
    _run(drive, 2)  # the delay cycle, then one cycle limited to 1 m/s^2
    assert drive.velocity_m_per_s == pytest.approx(1 / 64 - 1.0 * CYCLE_S, rel=1e-9)


def test_exactly_one_metre_per_second_starts_and_stops() -> None:
    drive = enabled_drive(increments_per_m=1024.0, tau_s=0.01)
    drive.command.target_velocity = 1024  # exactly 1 m/s
    _run(drive, 2)
    assert drive.velocity_m_per_s > 0.0
    _run(drive, 1000)
    assert drive.velocity_m_per_s == 1.0
    drive.command.target_velocity = 0
    _run(drive, 2)
    assert 0.0 < drive.velocity_m_per_s < 1.0


def test_a_drive_stepped_at_one_second_cycles_follows_the_exact_lag() -> None:
    drive = Drive(DriveParams(tau_s=0.5, delay_cycles=0))
    drive.command.mode_of_operation = MODE_CSV
    for cw in (0x06, 0x06, 0x07, 0x0F):
        drive.command.controlword = cw
        drive.step(1.0)
    drive.command.target_velocity = int(0.1 * INC_PER_M)
    drive.step(1.0)
    assert drive.velocity_m_per_s == pytest.approx(0.1 * (1.0 - math.exp(-2.0)), rel=1e-9)


def test_a_position_set_at_rest_reaches_the_feedback() -> None:
    drive = enabled_drive()
    _run(drive, 3)
    drive.position_m = 0.25
    drive.step(CYCLE_S)
    assert drive.feedback.position == round(0.25 * INC_PER_M)


def test_power_lost_while_moving_brakes_the_axis_to_rest() -> None:
    drive = enabled_drive(tau_s=0.01)
    drive.command.target_velocity = int(0.05 * INC_PER_M)
    _run(drive, 200)
    drive.power_ok = False
    _run(drive, 500)
    assert abs(drive.velocity_m_per_s) < 1e-9


@pytest.mark.parametrize("model", ["first-order", "second-order"])
def test_a_software_limit_crossed_at_steady_speed_faults(model: str) -> None:
    drive = enabled_drive(tau_s=0.01, model=model, position_min_m=-0.05)
    drive.command.target_velocity = int(-0.1 * INC_PER_M)
    for _ in range(1000):
        drive.step(CYCLE_S)
        if drive.state is not DriveState.OPERATION_ENABLED:
            break
    assert drive.state is DriveState.FAULT_REACTION_ACTIVE
    assert -0.0502 < drive.position_m < -0.05  # 0.1 mm a cycle at 0.1 m/s


def test_an_axis_beyond_its_limit_may_rest_and_come_back_but_not_go_further() -> None:
    drive = Drive(DriveParams(position_max_m=0.1, tau_s=0.01), position_m=0.2)
    drive.command.mode_of_operation = MODE_CSV
    for cw in (0x06, 0x06, 0x07, 0x0F):
        drive.command.controlword = cw
        drive.step(CYCLE_S)
    _run(drive, 10)  # at rest beyond the limit: no fault
    assert drive.state is DriveState.OPERATION_ENABLED
    drive.command.target_velocity = int(0.01 * INC_PER_M)  # 0.01 m/s further out
    _run(drive, 3)
    assert drive.state is DriveState.FAULT


@pytest.mark.parametrize("model", ["first-order", "second-order"])
def test_a_settled_drive_travels_its_speed_times_the_time(model: str) -> None:
    """A step to v: the axis follows v, lagging by the equivalent lag tau and the delay, so
    after it settles x = v (t - tau - one cycle) for either model."""
    tau = 0.01
    drive = enabled_drive(tau_s=tau, model=model, damping_ratio=0.7, increments_per_m=1024.0)
    v = 0.0625
    drive.command.target_velocity = 64  # exactly v
    _run(drive, 1000)
    assert drive.velocity_m_per_s == v  # settled exactly
    assert drive.acceleration_m_per_s2 == 0.0
    x1 = drive.position_m
    assert x1 == pytest.approx(v * (1.0 - tau - CYCLE_S), rel=1e-4)
    _run(drive, 100)
    assert drive.position_m - x1 == pytest.approx(v * 0.1, rel=1e-9)


def test_second_order_settles_only_with_both_velocity_and_acceleration() -> None:
    """The second-order loop takes its target as reached when the velocity AND the
    acceleration are settled: a current limit of 5e-10 m/s^2, below the acceleration's
    settling threshold, keeps the axis creeping at that limit, with no jump to the target."""
    a_max = 5e-10
    drive = enabled_drive(tau_s=0.01, model="second-order", accel_limit_m_per_s2=a_max)
    drive.command.target_velocity = int(0.01 * INC_PER_M)
    _run(drive, 1)  # the target reaches the loop one cycle later (transport delay)
    _run(drive, 10)
    assert drive.velocity_m_per_s == pytest.approx(10 * a_max * CYCLE_S, rel=1e-6)
    assert abs(drive.acceleration_m_per_s2) == a_max


def test_second_order_software_limit_faults() -> None:
    drive = enabled_drive(tau_s=0.01, model="second-order", position_min_m=-0.01)
    drive.command.target_velocity = int(-0.1 * INC_PER_M)
    _run(drive, 300)
    assert drive.state is DriveState.FAULT


def test_second_order_after_a_quick_stop_rests_until_commanded() -> None:
    drive = enabled_drive(tau_s=0.01, model="second-order")
    drive.command.target_velocity = int(0.05 * INC_PER_M)
    _run(drive, 50)  # still accelerating: the loop's acceleration is not zero
    drive.command.controlword = 0x02
    drive.command.target_velocity = 0
    _run(drive, 20)
    assert drive.velocity_m_per_s == 0.0
    drive.command.controlword = 0x0F
    x = drive.position_m
    _run(drive, 50)
    assert drive.position_m == x and drive.velocity_m_per_s == 0.0
    drive.command.target_velocity = int(0.05 * INC_PER_M)
    _run(drive, 500)
    assert drive.velocity_m_per_s == pytest.approx(0.05, rel=1e-6)


def test_feedback_wraps_as_a_dint_beyond_its_range() -> None:
    # 2^31 increments at 1e7 per metre are 214.7483648 m
    drive = Drive(DriveParams(), position_m=215.0)
    assert drive.feedback.position == round(215.0 * INC_PER_M) - (1 << 32)
    drive = enabled_drive(increments_per_m=1e9, tau_s=0.005)  # 2^31 inc/s = 2.147 m/s
    drive.command.target_velocity = 2_000_000_000  # 2 m/s: fits
    _run(drive, 300)
    assert drive.feedback.velocity == 2_000_000_000
    drive.position_m = 0.0
    drive.command.target_velocity = -2_000_000_000
    _run(drive, 300)
    assert drive.feedback.velocity == -2_000_000_000
    # 3 m/s does not fit: the counter wraps
    fast = Drive(DriveParams(increments_per_m=1e9))
    fast.velocity_m_per_s = 3.0
    fast.position_m = -3.0
    fast.step(CYCLE_S)
    counts = round(fast.velocity_m_per_s * 1e9)
    assert counts > (1 << 31)
    assert fast.feedback.velocity == (counts + (1 << 31)) % (1 << 32) - (1 << 31)


def test_parameter_bounds_and_messages() -> None:
    Drive(DriveParams(substeps=1))
    Drive(DriveParams(delay_cycles=0))
    with pytest.raises(ValueError, match=r"^substeps must be >= 1 and delay_cycles >= 0$"):
        Drive(DriveParams(substeps=0))
    with pytest.raises(ValueError, match=r"^substeps must be >= 1 and delay_cycles >= 0$"):
        Drive(DriveParams(delay_cycles=-1))
    Drive(DriveParams(accel_limit_m_per_s2=0.5))
    with pytest.raises(ValueError, match=r"^accel_limit_m_per_s2 must be > 0 or None, got 0\.0$"):
        Drive(DriveParams(accel_limit_m_per_s2=0.0))


@pytest.mark.parametrize("substeps", [1, 3])
def test_an_odd_number_of_substeps_gives_the_exact_lag_too(substeps: int) -> None:
    # 21 cycles of lag at tau = 21 ms: an odd number of sub-steps in all
    drive = enabled_drive(tau_s=0.021, substeps=substeps)
    target = 0.02
    drive.command.target_velocity = int(target * INC_PER_M)
    _run(drive, 1 + 21)  # the delay cycle, then tau of lag
    assert drive.velocity_m_per_s / target == pytest.approx(1.0 - math.exp(-1.0), abs=1e-9)
    assert drive.position_m == pytest.approx(target * 0.021 * math.exp(-1.0), rel=1e-9)
