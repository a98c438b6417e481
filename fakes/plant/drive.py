"""A CiA 402 servo drive in cyclic synchronous velocity mode, one linear axis. No I/O.

What the PLC sees of it is its process data: the RxPDO (controlword, mode of operation, target
velocity) that the PLC writes and the TxPDO (statusword, mode display, actual position and
velocity, error code) that it reads, with the scaling of the PLC parameters (increments per metre).

Mechanics: the drive is a stiff velocity servo, modelled as a transport delay of ``delay_cycles``
PLC cycles followed by a lag from commanded to actual velocity, integrated with ``substeps``
sub-steps per cycle, and a current limit ``accel_limit_m_per_s2`` that caps the acceleration.
- ``model: first-order``: a first-order lag ``tau_s``. Each sub-step uses the exact solution of
  the lag for a constant input, so the integration is stable for any ``tau_s``.
- ``model: second-order``: a velocity loop closer to a real one,
  ``v'' + 2 zeta w v' + w^2 v = w^2 u`` with ``zeta = damping_ratio`` and ``w = 2 zeta / tau_s``,
  so ``tau_s`` stays the equivalent lag (a ramp input is followed ``tau_s`` late, as with the
  first-order lag); semi-implicit Euler per sub-step, the acceleration state clamped by the
  current limit.
The sub-steps exist so that the acceleration limit and the position limits act inside the cycle
rather than once per cycle.

State machine (CiA 402, device control): the power stage follows the controlword commands
(shutdown 0x06, switch on 0x07, enable operation 0x0F, disable voltage, quick stop 0x02, fault
reset on the rising edge of bit 7). Outside "operation enabled" the servo holds the axis by
commanding zero velocity (brake), so a disabled axis stops through the same lag.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

MODE_CSV = 9  # cyclic synchronous velocity, the only mode of operation this drive supports

# Error codes (CiA 402 / CiA 301 emergency codes) this model reports.
ERROR_NONE = 0x0000
ERROR_INJECTED = 0x2310  # continuous over-current: the default for an injected fault
ERROR_POSITION_LIMIT = 0x8612  # reference limit: software position limit exceeded
ERROR_POWER_REMOVED = 0x5441  # safe torque off while operation was enabled (E-stop chain)

# Statusword bits.
SW_READY_TO_SWITCH_ON = 1 << 0
SW_SWITCHED_ON = 1 << 1
SW_OPERATION_ENABLED = 1 << 2
SW_FAULT = 1 << 3
SW_VOLTAGE_ENABLED = 1 << 4
SW_QUICK_STOP = 1 << 5  # active low: set while NO quick stop is in progress
SW_SWITCH_ON_DISABLED = 1 << 6
SW_WARNING = 1 << 7
SW_REMOTE = 1 << 9  # the drive is controlled through the fieldbus
SW_FOLLOWS_COMMAND = 1 << 12  # CSV: the drive follows the target velocity

# Controlword bits.
CW_SWITCH_ON = 1 << 0
CW_ENABLE_VOLTAGE = 1 << 1
CW_QUICK_STOP = 1 << 2  # active low
CW_ENABLE_OPERATION = 1 << 3
CW_FAULT_RESET = 1 << 7

_INT32_MOD = 1 << 32
_INT32_MIN = -(1 << 31)
_INT32_MAX = (1 << 31) - 1
_VELOCITY_SNAP_M_PER_S = 1e-12  # far below one increment per second (1e-7 m/s)
_ACCEL_SNAP_M_PER_S2 = 1e-9  # second-order model: settled when the acceleration is below this
MODELS = ("first-order", "second-order")


class DriveState(enum.IntEnum):
    """CiA 402 power drive system states."""

    NOT_READY_TO_SWITCH_ON = 0
    SWITCH_ON_DISABLED = 1
    READY_TO_SWITCH_ON = 2
    SWITCHED_ON = 3
    OPERATION_ENABLED = 4
    QUICK_STOP_ACTIVE = 5
    FAULT_REACTION_ACTIVE = 6
    FAULT = 7


# Statusword state bits (0, 1, 2, 3, 5, 6) per state, as CiA 402 defines them.
_STATE_BITS = {
    DriveState.NOT_READY_TO_SWITCH_ON: 0x0000,
    DriveState.SWITCH_ON_DISABLED: SW_SWITCH_ON_DISABLED,
    DriveState.READY_TO_SWITCH_ON: SW_QUICK_STOP | SW_READY_TO_SWITCH_ON,
    DriveState.SWITCHED_ON: SW_QUICK_STOP | SW_SWITCHED_ON | SW_READY_TO_SWITCH_ON,
    DriveState.OPERATION_ENABLED: SW_QUICK_STOP
    | SW_OPERATION_ENABLED
    | SW_SWITCHED_ON
    | SW_READY_TO_SWITCH_ON,
    DriveState.QUICK_STOP_ACTIVE: SW_OPERATION_ENABLED | SW_SWITCHED_ON | SW_READY_TO_SWITCH_ON,
    DriveState.FAULT_REACTION_ACTIVE: SW_FAULT
    | SW_OPERATION_ENABLED
    | SW_SWITCHED_ON
    | SW_READY_TO_SWITCH_ON,
    DriveState.FAULT: SW_FAULT,
}
_TRANSIENT = (DriveState.NOT_READY_TO_SWITCH_ON, DriveState.FAULT_REACTION_ACTIVE)
_POWERED = (
    DriveState.READY_TO_SWITCH_ON,
    DriveState.SWITCHED_ON,
    DriveState.OPERATION_ENABLED,
    DriveState.QUICK_STOP_ACTIVE,
)


@dataclass(frozen=True, slots=True)
class DriveParams:
    """Parameters of one drive and its axis (SI units)."""

    tau_s: float = 0.060  # velocity lag time constant (second order: the equivalent lag)
    model: str = "first-order"  # lag structure: "first-order" or "second-order"
    damping_ratio: float = 0.7  # second-order model: damping zeta of the velocity loop
    delay_cycles: int = 1  # transport delay of the target velocity, in PLC cycles
    substeps: int = 10  # integration sub-steps per PLC cycle
    increments_per_m: float = 10_000_000.0  # position and velocity scaling of the PDOs
    velocity_limit_m_per_s: float | None = None  # targets beyond it are clamped (warning bit)
    accel_limit_m_per_s2: float | None = None  # current limit of the servo
    position_min_m: float | None = None  # software limits: leaving them faults the drive
    position_max_m: float | None = None
    quick_stop_decel_m_per_s2: float = 10.0  # deceleration ramp of a quick stop
    startup_cycles: int = 1  # cycles spent in "not ready to switch on" after power-up


@dataclass(slots=True)
class DriveCommand:
    """RxPDO: what the PLC writes to the drive each cycle (ST_Cia402Out)."""

    controlword: int = 0
    mode_of_operation: int = 0
    target_velocity: int = 0  # increments/s


@dataclass(slots=True)
class DriveFeedback:
    """TxPDO: what the drive reports each cycle (ST_Cia402In)."""

    statusword: int = 0
    mode_display: int = 0
    position: int = 0  # increments, wraps as a DINT
    velocity: int = 0  # increments/s
    error_code: int = 0


def _to_dint(value: float) -> int:
    """Round to nearest and wrap to a signed 32-bit integer, as the encoder counter does."""
    n = round(value) % _INT32_MOD
    return n - _INT32_MOD if n >= 1 << 31 else n


class Drive:
    """One CiA 402 drive with its axis. ``command`` is written by the I/O, ``feedback`` read."""

    def __init__(self, params: DriveParams, position_m: float = 0.0) -> None:
        if params.tau_s <= 0.0:
            raise ValueError(f"tau_s must be > 0, got {params.tau_s}")
        if params.substeps < 1 or params.delay_cycles < 0:
            raise ValueError("substeps must be >= 1 and delay_cycles >= 0")
        if params.model not in MODELS:
            raise ValueError(f"model must be one of {', '.join(MODELS)}, got {params.model!r}")
        if params.damping_ratio <= 0.0:
            raise ValueError(f"damping_ratio must be > 0, got {params.damping_ratio}")
        if params.accel_limit_m_per_s2 is not None and params.accel_limit_m_per_s2 <= 0.0:
            raise ValueError(
                f"accel_limit_m_per_s2 must be > 0 or None, got {params.accel_limit_m_per_s2}"
            )
        self.params = params
        self.command = DriveCommand()
        self.feedback = DriveFeedback()
        self.position_m = position_m
        self.velocity_m_per_s = 0.0
        self.acceleration_m_per_s2 = 0.0  # second-order model: the loop's acceleration state
        self._second_order = params.model == "second-order"
        self._omega_rad_per_s = 2.0 * params.damping_ratio / params.tau_s
        self.state = DriveState.NOT_READY_TO_SWITCH_ON
        self.error_code = ERROR_NONE
        self.power_ok = True  # main power / safe torque off chain closed
        self._startup_left = params.startup_cycles
        self._fault_pending: int | None = None  # injected fault, active until cleared
        self._fault_reset_prev = False
        self._mode_display = 0
        self._settled: tuple[int, int, DriveState, bool] | None = None
        self._status_key: tuple[DriveState, bool, bool, int] | None = None
        self._reported_position_m = math.nan  # position the feedback was last computed from
        self._warning = False
        # Targets waiting in the transport delay, oldest first (m/s).
        self._delay_line: list[float] = [0.0] * params.delay_cycles
        self._m_per_increment = 1.0 / params.increments_per_m
        self._cached_dt_s = -1.0
        self._decay = 0.0
        self._sub_dt_s = 0.0
        self._update_feedback()

    # ---- fault injection -------------------------------------------------------------------
    def inject_fault(self, error_code: int = ERROR_INJECTED) -> None:
        """Make the drive fault now; it stays faulted until ``clear_fault`` and a fault reset."""
        if not 0 < error_code <= 0xFFFF:
            raise ValueError(f"error_code must be a UINT error code 1..0xFFFF, got {error_code}")
        self._fault_pending = error_code
        self._enter_fault(error_code)
        self._update_feedback()

    def clear_fault(self) -> None:
        """Remove the cause of an injected fault (the PLC must still reset the drive)."""
        self._fault_pending = None

    # ---- one PLC cycle -----------------------------------------------------------------------
    def step(self, dt_s: float) -> None:
        """Advance one PLC cycle: state machine on this cycle's command, then the mechanics."""
        cmd = self.command
        key = (cmd.controlword, cmd.mode_of_operation, self.state, self.power_ok)
        if key != self._settled:  # the same inputs in a settled state change nothing
            self._state_machine()
            stable = self.state is key[2] and self.state not in _TRANSIENT
            self._settled = key if stable else None
        # the servo's target this cycle, before the transport delay [m/s]
        self._warning = False
        if self.state is not DriveState.OPERATION_ENABLED or self._mode_display != MODE_CSV:
            target = 0.0
        else:
            target = cmd.target_velocity * self._m_per_increment
            limit = self.params.velocity_limit_m_per_s
            if limit is not None and abs(target) > limit:
                self._warning = True
                target = math.copysign(limit, target)
        line = self._delay_line
        if len(line) == 1:
            target, line[0] = line[0], target
        elif line:
            line.append(target)
            target = line.pop(0)
        if (
            target == 0.0
            and self.velocity_m_per_s == 0.0
            and self.acceleration_m_per_s2 == 0.0
            and self.position_m == self._reported_position_m
            and self.state is not DriveState.QUICK_STOP_ACTIVE
            and (self.state, self.power_ok, self._warning, self._mode_display) == self._status_key
        ):
            return  # at rest and the feedback already shows this state: nothing changes
        self._integrate(target, dt_s)
        self._update_feedback()

    def _integrate(self, target_m_per_s: float, dt_s: float) -> None:
        p = self.params
        if dt_s != self._cached_dt_s:
            self._cached_dt_s = dt_s
            self._sub_dt_s = dt_s / p.substeps
            self._decay = math.exp(-self._sub_dt_s / p.tau_s)
        h = self._sub_dt_s
        decay = self._decay
        tau = p.tau_s
        x = self.position_m
        v = self.velocity_m_per_s
        if self.state is DriveState.QUICK_STOP_ACTIVE:
            self._integrate_quick_stop(dt_s)
            return
        if not self.power_ok:
            target_m_per_s = 0.0  # power stage off: the holding brake stops the axis
        if self._second_order:
            self._integrate_second_order(target_m_per_s)
            return
        if v == target_m_per_s:
            self.position_m = x + v * dt_s  # at steady state every sub-step is the same
            self._check_limits(target_m_per_s)
            return
        a_max = p.accel_limit_m_per_s2
        u = target_m_per_s
        uh = u * h  # the same product every sub-step: computed once, the same bits
        # Exact lag solution over a sub-step with constant input: v -> u + (v - u) e^(-h/tau).
        if a_max is None:
            for _ in range(p.substeps):
                v_next = u + (v - u) * decay
                x += uh + (v - v_next) * tau
                v = v_next
        else:
            dv_max = a_max * h
            for _ in range(p.substeps):
                v_next = u + (v - u) * decay
                if abs(v_next - v) > dv_max:
                    v_next = v + math.copysign(dv_max, v_next - v)
                    x += 0.5 * (v + v_next) * h
                else:
                    x += uh + (v - v_next) * tau
                v = v_next
        if abs(v - target_m_per_s) < _VELOCITY_SNAP_M_PER_S:
            v = target_m_per_s  # settled: later cycles take the steady-state path
        self.position_m = x
        self.velocity_m_per_s = v
        self._check_limits(target_m_per_s)

    def _integrate_second_order(self, target_m_per_s: float) -> None:
        """Second-order velocity loop, semi-implicit Euler per sub-step, |a| <= current limit."""
        p = self.params
        h = self._sub_dt_s
        w = self._omega_rad_per_s
        two_zeta_w = 2.0 * p.damping_ratio * w
        w2 = w * w
        a_max = p.accel_limit_m_per_s2
        x = self.position_m
        v = self.velocity_m_per_s
        a = self.acceleration_m_per_s2
        if v == target_m_per_s and a == 0.0:
            self.position_m = x + v * self._cached_dt_s
            self._check_limits(target_m_per_s)
            return
        for _ in range(p.substeps):
            a += h * (w2 * (target_m_per_s - v) - two_zeta_w * a)
            if a_max is not None and abs(a) > a_max:
                a = math.copysign(a_max, a)  # the current limit saturates the loop
            v_next = v + h * a
            x += 0.5 * (v + v_next) * h
            v = v_next
        if abs(v - target_m_per_s) < _VELOCITY_SNAP_M_PER_S and abs(a) < _ACCEL_SNAP_M_PER_S2:
            v, a = target_m_per_s, 0.0  # settled: later cycles take the steady-state path
        self.position_m = x
        self.velocity_m_per_s = v
        self.acceleration_m_per_s2 = a
        self._check_limits(target_m_per_s)

    def _integrate_quick_stop(self, dt_s: float) -> None:
        """Quick stop: ramp the velocity to zero at the quick-stop deceleration."""
        h = self._sub_dt_s
        dv = self.params.quick_stop_decel_m_per_s2 * h
        x = self.position_m
        v = self.velocity_m_per_s
        for _ in range(self.params.substeps):
            v_next = 0.0 if abs(v) <= dv else v - math.copysign(dv, v)
            x += 0.5 * (v + v_next) * h
            v = v_next
        self.position_m = x
        self.velocity_m_per_s = v
        self.acceleration_m_per_s2 = 0.0
        self._delay_line = [0.0] * len(self._delay_line)

    def _check_limits(self, target_m_per_s: float) -> None:
        """Software position limits: fault when outside a limit and still driven outwards.

        Driving back towards the allowed range is accepted, so an axis that stopped beyond a
        limit can be recovered after a fault reset, as with real drives.
        """
        if self.state is not DriveState.OPERATION_ENABLED:
            return
        p = self.params
        x = self.position_m
        if (p.position_min_m is not None and x < p.position_min_m and target_m_per_s < 0.0) or (
            p.position_max_m is not None and x > p.position_max_m and target_m_per_s > 0.0
        ):
            self._enter_fault(ERROR_POSITION_LIMIT)

    def _enter_fault(self, error_code: int) -> None:
        """Fault reaction: one cycle of braking (statusword 0x0F pattern), then FAULT."""
        if self.state not in (DriveState.FAULT, DriveState.FAULT_REACTION_ACTIVE):
            self.state = DriveState.FAULT_REACTION_ACTIVE
            self.error_code = error_code

    def _state_machine(self) -> None:
        cw = self.command.controlword
        reset_edge = bool(cw & CW_FAULT_RESET) and not self._fault_reset_prev
        self._fault_reset_prev = bool(cw & CW_FAULT_RESET)
        mode = self.command.mode_of_operation
        if mode == MODE_CSV:
            self._mode_display = mode  # unsupported modes are not taken over
        s = self.state
        if s is DriveState.NOT_READY_TO_SWITCH_ON:
            self._startup_left -= 1
            if self._startup_left <= 0:
                self.state = DriveState.SWITCH_ON_DISABLED
            return
        if s is DriveState.FAULT_REACTION_ACTIVE:
            self.state = DriveState.FAULT
            return
        if s is DriveState.FAULT:
            if reset_edge and self._fault_pending is None:
                self.state = DriveState.SWITCH_ON_DISABLED
                self.error_code = ERROR_NONE
            return
        if not self.power_ok:
            if s is DriveState.OPERATION_ENABLED:
                self._enter_fault(ERROR_POWER_REMOVED)
            elif s in _POWERED:
                self.state = DriveState.SWITCH_ON_DISABLED
            return
        self.state = _transition(s, cw)

    def _update_feedback(self) -> None:
        fb = self.feedback
        s = self.state
        status_key = (s, self.power_ok, self._warning, self._mode_display)
        if status_key != self._status_key:
            self._status_key = status_key
            sw = _STATE_BITS[s] | SW_REMOTE
            if s in _POWERED and self.power_ok:
                sw |= SW_VOLTAGE_ENABLED
            if self._warning:
                sw |= SW_WARNING
            if s is DriveState.OPERATION_ENABLED and self._mode_display == MODE_CSV:
                sw |= SW_FOLLOWS_COMMAND
            fb.statusword = sw
            fb.mode_display = self._mode_display
        scale = self.params.increments_per_m
        self._reported_position_m = self.position_m
        pos = round(self.position_m * scale)
        vel = round(self.velocity_m_per_s * scale)
        fb.position = pos if _INT32_MIN <= pos <= _INT32_MAX else _to_dint(pos)
        fb.velocity = vel if _INT32_MIN <= vel <= _INT32_MAX else _to_dint(vel)
        fb.error_code = self.error_code


def _transition(s: DriveState, cw: int) -> DriveState:
    """CiA 402 device control: the next state for a controlword (fault states excluded)."""
    if not cw & CW_ENABLE_VOLTAGE:  # disable voltage: transitions 7, 9, 10, 12
        return DriveState.SWITCH_ON_DISABLED
    if not cw & CW_QUICK_STOP:  # quick stop: transitions 7, 10, 11
        if s is DriveState.OPERATION_ENABLED or s is DriveState.QUICK_STOP_ACTIVE:
            return DriveState.QUICK_STOP_ACTIVE
        return DriveState.SWITCH_ON_DISABLED
    if cw & CW_FAULT_RESET:
        return s  # a fault reset command outside FAULT is ignored (bit 7 has priority)
    switch_on = bool(cw & CW_SWITCH_ON)
    enable = bool(cw & CW_ENABLE_OPERATION)
    if s is DriveState.SWITCH_ON_DISABLED:
        return DriveState.SWITCH_ON_DISABLED if switch_on else DriveState.READY_TO_SWITCH_ON
    if s is DriveState.READY_TO_SWITCH_ON:
        return DriveState.SWITCHED_ON if switch_on else s  # transition 3
    if s is DriveState.SWITCHED_ON:
        if not switch_on:
            return DriveState.READY_TO_SWITCH_ON  # transition 6
        return DriveState.OPERATION_ENABLED if enable else s  # transition 4
    if s is DriveState.OPERATION_ENABLED:
        if not switch_on:
            return DriveState.READY_TO_SWITCH_ON  # transition 8
        return s if enable else DriveState.SWITCHED_ON  # transition 5
    if s is DriveState.QUICK_STOP_ACTIVE:
        # Transition 16 (quick stop option code 5/6: stay until told otherwise).
        return DriveState.OPERATION_ENABLED if switch_on and enable else s
    return s
