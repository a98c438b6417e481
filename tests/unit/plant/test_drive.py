"""CiA 402 drive model: state machine, PDO scaling, delay, lag and sub-stepping."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fakes.plant.drive import (
    ERROR_INJECTED,
    ERROR_POSITION_LIMIT,
    ERROR_POWER_REMOVED,
    MODE_CSV,
    Drive,
    DriveParams,
    DriveState,
    _to_dint,
)

CYCLE_S = 0.001
INC_PER_M = 10_000_000


def state_bits(drive: Drive) -> int:
    """Statusword bits 0-3, 5, 6: the CiA 402 state pattern."""
    return drive.feedback.statusword & 0x6F


def enabled_drive(**params: object) -> Drive:
    drive = Drive(DriveParams(**params))  # type: ignore[arg-type]
    drive.command.mode_of_operation = MODE_CSV
    for cw in (0x06, 0x06, 0x07, 0x0F):
        drive.command.controlword = cw
        drive.step(CYCLE_S)
    assert drive.state is DriveState.OPERATION_ENABLED
    return drive


def test_enable_sequence_walks_the_cia402_states() -> None:
    drive = Drive(DriveParams())
    assert drive.state is DriveState.NOT_READY_TO_SWITCH_ON
    assert state_bits(drive) == 0x00
    drive.step(CYCLE_S)
    assert drive.state is DriveState.SWITCH_ON_DISABLED
    assert drive.feedback.statusword & 0x4F == 0x40
    expected = [
        (0x06, DriveState.READY_TO_SWITCH_ON, 0x21),
        (0x07, DriveState.SWITCHED_ON, 0x23),
        (0x0F, DriveState.OPERATION_ENABLED, 0x27),
    ]
    for cw, state, bits in expected:
        drive.command.controlword = cw
        drive.step(CYCLE_S)
        assert drive.state is state
        assert state_bits(drive) == bits
        assert drive.feedback.statusword & 0x10  # voltage enabled


def test_switch_on_disabled_needs_shutdown_first() -> None:
    drive = Drive(DriveParams())
    drive.step(CYCLE_S)
    drive.command.controlword = 0x0F
    for _ in range(3):
        drive.step(CYCLE_S)
    assert drive.state is DriveState.SWITCH_ON_DISABLED


def test_enable_operation_from_ready_passes_switched_on() -> None:
    drive = Drive(DriveParams())
    drive.command.controlword = 0x06
    drive.step(CYCLE_S)
    drive.step(CYCLE_S)
    assert drive.state is DriveState.READY_TO_SWITCH_ON
    drive.command.controlword = 0x0F
    drive.step(CYCLE_S)
    assert drive.state is DriveState.SWITCHED_ON
    drive.step(CYCLE_S)
    assert drive.state is DriveState.OPERATION_ENABLED


@pytest.mark.parametrize(
    ("cw", "state"),
    [
        (0x00, DriveState.SWITCH_ON_DISABLED),  # disable voltage
        (0x06, DriveState.READY_TO_SWITCH_ON),  # shutdown
        (0x07, DriveState.SWITCHED_ON),  # disable operation
        (0x02, DriveState.QUICK_STOP_ACTIVE),  # quick stop
    ],
)
def test_leaving_operation_enabled(cw: int, state: DriveState) -> None:
    drive = enabled_drive()
    drive.command.controlword = cw
    drive.step(CYCLE_S)
    assert drive.state is state


def test_quick_stop_ramps_to_zero_and_can_be_reenabled() -> None:
    drive = enabled_drive(quick_stop_decel_m_per_s2=10.0)
    drive.command.target_velocity = int(0.1 * INC_PER_M)
    for _ in range(500):
        drive.step(CYCLE_S)
    assert drive.velocity_m_per_s == pytest.approx(0.1, rel=1e-3)
    v_before = drive.velocity_m_per_s
    drive.command.controlword = 0x02
    drive.step(CYCLE_S)
    assert state_bits(drive) == 0x07
    assert drive.velocity_m_per_s == pytest.approx(v_before - 10.0 * CYCLE_S, abs=1e-12)
    for _ in range(9):
        drive.step(CYCLE_S)
    assert drive.velocity_m_per_s == 0.0
    drive.command.controlword = 0x0F
    drive.step(CYCLE_S)
    assert drive.state is DriveState.OPERATION_ENABLED


def test_fault_needs_cleared_cause_and_a_rising_edge_of_bit7() -> None:
    drive = enabled_drive()
    drive.inject_fault()
    assert drive.state is DriveState.FAULT_REACTION_ACTIVE
    assert drive.feedback.statusword & 0x4F == 0x0F
    drive.step(CYCLE_S)
    assert drive.state is DriveState.FAULT
    assert drive.feedback.statusword & 0x4F == 0x08
    assert drive.feedback.error_code == ERROR_INJECTED
    drive.command.controlword = 0x80  # cause still present: the reset is refused
    drive.step(CYCLE_S)
    assert drive.state is DriveState.FAULT
    drive.clear_fault()
    drive.step(CYCLE_S)  # bit 7 still high: no new edge
    assert drive.state is DriveState.FAULT
    drive.command.controlword = 0x00
    drive.step(CYCLE_S)
    drive.command.controlword = 0x80
    drive.step(CYCLE_S)
    assert drive.state is DriveState.SWITCH_ON_DISABLED
    assert drive.feedback.error_code == 0


def test_fault_stops_the_axis() -> None:
    drive = enabled_drive(tau_s=0.02)
    drive.command.target_velocity = int(0.05 * INC_PER_M)
    for _ in range(200):
        drive.step(CYCLE_S)
    drive.inject_fault()
    for _ in range(300):
        drive.step(CYCLE_S)
    assert abs(drive.velocity_m_per_s) < 1e-6


def test_only_csv_mode_moves() -> None:
    drive = Drive(DriveParams())
    drive.command.mode_of_operation = 8  # cyclic synchronous position: not supported
    for cw in (0x06, 0x06, 0x07, 0x0F):
        drive.command.controlword = cw
        drive.step(CYCLE_S)
    drive.command.target_velocity = 100_000
    for _ in range(10):
        drive.step(CYCLE_S)
    assert drive.feedback.mode_display == 0
    assert drive.velocity_m_per_s == 0.0
    assert not drive.feedback.statusword & (1 << 12)
    drive.command.mode_of_operation = MODE_CSV
    for _ in range(10):
        drive.step(CYCLE_S)
    assert drive.feedback.mode_display == MODE_CSV
    assert drive.velocity_m_per_s > 0.0
    assert drive.feedback.statusword & (1 << 12)


def test_one_cycle_transport_delay() -> None:
    drive = enabled_drive()
    drive.command.target_velocity = 100_000
    drive.step(CYCLE_S)
    assert drive.velocity_m_per_s == 0.0
    drive.step(CYCLE_S)
    assert drive.velocity_m_per_s > 0.0


def test_no_delay_when_configured_off() -> None:
    drive = enabled_drive(delay_cycles=0)
    drive.command.target_velocity = 100_000
    drive.step(CYCLE_S)
    assert drive.velocity_m_per_s > 0.0


@pytest.mark.parametrize("tau_s", [0.020, 0.060])
def test_lag_reaches_63_percent_at_tau(tau_s: float) -> None:
    drive = enabled_drive(tau_s=tau_s)
    target = 0.02
    drive.command.target_velocity = int(target * INC_PER_M)
    n_tau = round(tau_s / CYCLE_S)
    for _ in range(1 + n_tau):  # one cycle of transport delay, then tau of lag
        drive.step(CYCLE_S)
    assert drive.velocity_m_per_s / target == pytest.approx(1.0 - math.exp(-1.0), abs=1e-9)
    # The travelled distance is the integral of the exact lag response.
    expected_x = target * (tau_s - tau_s * (1.0 - math.exp(-1.0)))
    assert drive.position_m == pytest.approx(expected_x, rel=1e-9)


def test_substeps_do_not_change_the_exact_lag() -> None:
    results = []
    for substeps in (10, 100):
        drive = enabled_drive(tau_s=0.03, substeps=substeps)
        drive.command.target_velocity = -150_000
        for _ in range(100):
            drive.step(CYCLE_S)
        results.append((drive.position_m, drive.velocity_m_per_s))
    assert results[0][0] == pytest.approx(results[1][0], rel=1e-12)
    assert results[0][1] == pytest.approx(results[1][1], rel=1e-12)


def test_acceleration_limit_acts_inside_the_cycle() -> None:
    a_max = 2.0
    drive = enabled_drive(tau_s=0.005, accel_limit_m_per_s2=a_max, substeps=10)
    drive.command.target_velocity = int(0.1 * INC_PER_M)
    drive.step(CYCLE_S)  # delay cycle
    x0 = drive.position_m
    drive.step(CYCLE_S)
    # The lag alone would reach 18 % of 0.1 m/s in 1 ms; the limit allows a_max * 1 ms.
    assert drive.velocity_m_per_s == pytest.approx(a_max * CYCLE_S, rel=1e-9)
    assert drive.position_m - x0 == pytest.approx(0.5 * a_max * CYCLE_S**2, rel=1e-9)


def test_feedback_in_increments() -> None:
    drive = Drive(DriveParams(), position_m=0.1234567891)
    assert drive.feedback.position == 1_234_568
    drive = enabled_drive()
    drive.command.target_velocity = 123_456
    for _ in range(1000):
        drive.step(CYCLE_S)
    assert drive.feedback.velocity == 123_456


def test_dint_wrap() -> None:
    assert _to_dint(2**31) == -(2**31)
    assert _to_dint(2**31 - 1) == 2**31 - 1
    assert _to_dint(-(2**31) - 1) == 2**31 - 1
    assert _to_dint(-2.6) == -3


def test_velocity_limit_clamps_and_warns() -> None:
    drive = enabled_drive(velocity_limit_m_per_s=0.05, tau_s=0.01)
    drive.command.target_velocity = int(-0.2 * INC_PER_M)
    for _ in range(300):
        drive.step(CYCLE_S)
    assert drive.velocity_m_per_s == pytest.approx(-0.05, rel=1e-6)
    assert drive.feedback.statusword & 0x80
    drive.command.target_velocity = int(-0.01 * INC_PER_M)
    drive.step(CYCLE_S)
    assert not drive.feedback.statusword & 0x80


def test_position_limit_faults_and_allows_recovery_inwards() -> None:
    drive = enabled_drive(tau_s=0.01, position_min_m=-0.01)
    drive.command.target_velocity = int(-0.1 * INC_PER_M)
    for _ in range(500):
        drive.step(CYCLE_S)
        if drive.state is not DriveState.OPERATION_ENABLED:
            break
    assert drive.state is DriveState.FAULT_REACTION_ACTIVE
    assert drive.error_code == ERROR_POSITION_LIMIT
    assert drive.position_m < -0.01
    for cw in (0x00, 0x80, 0x06, 0x07):
        drive.command.controlword = cw
        drive.step(CYCLE_S)
    drive.command.target_velocity = int(0.01 * INC_PER_M)
    drive.command.controlword = 0x0F
    for _ in range(300):
        drive.step(CYCLE_S)
    assert drive.state is DriveState.OPERATION_ENABLED
    assert drive.position_m > -0.01


def test_power_removed_while_enabled_is_a_fault() -> None:
    drive = enabled_drive()
    drive.power_ok = False
    drive.step(CYCLE_S)
    assert drive.state is DriveState.FAULT_REACTION_ACTIVE
    drive.step(CYCLE_S)
    assert drive.error_code == ERROR_POWER_REMOVED
    assert not drive.feedback.statusword & 0x10
    drive.command.controlword = 0x00
    drive.step(CYCLE_S)
    drive.command.controlword = 0x80
    drive.step(CYCLE_S)
    drive.command.controlword = 0x06
    for _ in range(3):
        drive.step(CYCLE_S)
    assert drive.state is DriveState.SWITCH_ON_DISABLED  # no power: cannot be readied
    drive.power_ok = True
    drive.step(CYCLE_S)
    assert drive.state is DriveState.READY_TO_SWITCH_ON


def test_injected_error_code_must_be_a_uint() -> None:
    drive = enabled_drive()
    with pytest.raises(ValueError, match="error_code"):
        drive.inject_fault(0x1_0000)
    drive.inject_fault(0xFF01)
    drive.step(CYCLE_S)
    assert drive.feedback.error_code == 0xFF01


def test_invalid_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="tau_s"):
        Drive(DriveParams(tau_s=0.0))
    with pytest.raises(ValueError, match="substeps"):
        Drive(DriveParams(substeps=0))


@pytest.mark.parametrize("tau_s", [0.020, 0.060])
def test_stop_distance_is_speed_times_lag_plus_delay(tau_s: float) -> None:
    """docs/control.md: extra travel after a stop command ≈ v · (τ + delay); here exactly."""
    drive = enabled_drive(tau_s=tau_s)
    v = 0.02
    drive.command.target_velocity = int(v * INC_PER_M)
    for _ in range(3000):
        drive.step(CYCLE_S)
    x_stop = drive.position_m
    drive.command.target_velocity = 0
    for _ in range(3000):
        drive.step(CYCLE_S)
    assert drive.position_m - x_stop == pytest.approx(v * (tau_s + CYCLE_S), rel=1e-6)


_STATE_PATTERNS = {
    DriveState.NOT_READY_TO_SWITCH_ON: (0x4F, 0x00),
    DriveState.SWITCH_ON_DISABLED: (0x4F, 0x40),
    DriveState.READY_TO_SWITCH_ON: (0x6F, 0x21),
    DriveState.SWITCHED_ON: (0x6F, 0x23),
    DriveState.OPERATION_ENABLED: (0x6F, 0x27),
    DriveState.QUICK_STOP_ACTIVE: (0x6F, 0x07),
    DriveState.FAULT_REACTION_ACTIVE: (0x4F, 0x0F),
    DriveState.FAULT: (0x4F, 0x08),
}


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from([0x00, 0x02, 0x06, 0x07, 0x0F, 0x80, 0x8F, 0x0B, 0x03]),
            st.sampled_from(["none", "fault", "clear", "power_off", "power_on"]),
        ),
        max_size=60,
    )
)
def test_statusword_always_decodes_to_the_state_and_enable_passes_switched_on(
    steps: list[tuple[int, str]],
) -> None:
    drive = Drive(DriveParams())
    drive.command.mode_of_operation = MODE_CSV
    drive.command.target_velocity = 100_000
    for cw, event in steps:
        if event == "fault":
            drive.inject_fault()
        elif event == "clear":
            drive.clear_fault()
        elif event == "power_off":
            drive.power_ok = False
        elif event == "power_on":
            drive.power_ok = True
        drive.command.controlword = cw
        before = drive.state
        drive.step(CYCLE_S)
        matches = [
            s
            for s, (mask, bits) in _STATE_PATTERNS.items()
            if drive.feedback.statusword & mask == bits
        ]
        assert matches == [drive.state]
        if drive.state is DriveState.OPERATION_ENABLED and before is not drive.state:
            assert before in (DriveState.SWITCHED_ON, DriveState.QUICK_STOP_ACTIVE)
        if drive.state not in (DriveState.OPERATION_ENABLED, DriveState.QUICK_STOP_ACTIVE):
            assert not drive.feedback.statusword & (1 << 12)


def _ramp_lag_s(drive: Drive, ramp_m_per_s2: float, cycles: int) -> float:
    """Command a velocity ramp; the lag of the actual velocity behind it at the end [s]."""
    target = 0.0
    for _ in range(cycles):
        target += ramp_m_per_s2 * CYCLE_S
        drive.command.target_velocity = round(target * INC_PER_M)
        drive.step(CYCLE_S)
    # the drive follows the target of one cycle ago (transport delay) by the lag
    return (target - ramp_m_per_s2 * CYCLE_S - drive.velocity_m_per_s) / ramp_m_per_s2


@pytest.mark.parametrize("model", ["first-order", "second-order"])
def test_tau_is_the_equivalent_lag_of_both_models(model: str) -> None:
    drive = enabled_drive(tau_s=0.02, model=model, damping_ratio=0.7)
    # a target held over each cycle (zero-order hold) reaches the servo half a cycle early
    assert _ramp_lag_s(drive, 1.0, 300) == pytest.approx(0.02 - 0.5 * CYCLE_S, abs=1e-4)


def test_second_order_overshoots_a_step_as_its_damping_says() -> None:
    zeta = 0.5
    drive = enabled_drive(tau_s=0.02, model="second-order", damping_ratio=zeta)
    drive.command.target_velocity = int(0.1 * INC_PER_M)
    peak = 0.0
    for _ in range(300):
        drive.step(CYCLE_S)
        peak = max(peak, drive.velocity_m_per_s)
    overshoot = math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta * zeta))  # 16.3 %
    assert peak / 0.1 - 1.0 == pytest.approx(overshoot, abs=0.005)
    assert drive.velocity_m_per_s == pytest.approx(0.1, rel=1e-3)


def test_second_order_respects_the_current_limit() -> None:
    a_max = 2.0
    drive = enabled_drive(tau_s=0.01, model="second-order", accel_limit_m_per_s2=a_max)
    drive.command.target_velocity = int(0.2 * INC_PER_M)
    v_prev = drive.velocity_m_per_s
    for _ in range(200):
        drive.step(CYCLE_S)
        assert drive.velocity_m_per_s - v_prev <= a_max * CYCLE_S * (1 + 1e-9)
        v_prev = drive.velocity_m_per_s
    assert drive.velocity_m_per_s == pytest.approx(0.2, rel=1e-3)


def test_unknown_model_or_damping_is_refused() -> None:
    with pytest.raises(ValueError, match="model must be one of first-order, second-order"):
        Drive(DriveParams(model="third-order"))
    with pytest.raises(ValueError, match="damping_ratio must be > 0"):
        Drive(DriveParams(model="second-order", damping_ratio=0.0))
