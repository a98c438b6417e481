"""A full machining pass and every safety reaction, on the real PLC program (soft PLC + plant).

The pass: IDLE -> ARMED -> APPROACH -> CONTACT -> TRAVERSE (50 mm at 20 mm/s on fast-cell,
k_e 19163 N/m, mu 0.3, holding |F - 10 N| <= 1.5 N) -> RETRACT -> IDLE, with a clean lift-off.
The faults: each one injected while in contact (or where it matters), with the PLC's fault code,
its reaction (controlled retract that leaves the surface, or a stop), and FAULT left only by an
explicit RESET once the cause is gone. Everything goes through the PLC's ADS symbols.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from cellctl.metrics import max_deviation_n
from scripts.cell_driver import CellDriver, load_preset, new_cell, run_isolated

pytestmark = [pytest.mark.slow, pytest.mark.timeout(300)]

F_D_N = 10.0
TRAVERSE_BAND_N = 1.5  # issue 3: |F - 10 N| <= 1.5 N during the traverse
LIFTED_N = 0.5  # below this the tool is off the surface (the lift-off threshold of the metrics)
RETRACT_TIMEOUT_S = 3.0  # 50 mm at 50 mm/s plus the ramp, with margin


def _start(
    *,
    friction_mu: float | None = None,
    traverse_m: float = 0.0,
    overrides: dict[str, Any] | None = None,
    preset: str = "guarded-fast-cell",
) -> CellDriver:
    """Fast cell on a rigid surface, GUARDED preset, armed and ready, recording."""
    drv = CellDriver(new_cell("fast-cell", 0.0, 19163.0, friction_mu=friction_mu))
    params = {**load_preset(preset), "fTraverseLength": traverse_m}
    params.update(overrides or {})
    drv.commit_params(params)
    assert drv.state() == "IDLE"
    drv.request("ARM")
    drv.wait_for(lambda: bool(drv.read("GVL_Ads.stStatus.bReady")), 3.0, "ready")
    assert drv.state() == "ARMED"
    drv.start_recording()
    return drv


def _in_contact(drv: CellDriver, hold_s: float = 0.3) -> None:
    """Start a pass and wait until the force has settled in CONTACT."""
    drv.request("START_PASS")
    drv.wait_for(lambda: drv.state() == "CONTACT", 2.0, "CONTACT")
    drv.run_for(hold_s)
    assert abs(drv.read("GVL_Ads.stStatus.fForceNormal") - F_D_N) < 1.0


def _true_force_n(drv: CellDriver) -> float:
    return float(drv.cell.plant.normal_force_n)


def _lifted_off(drv: CellDriver) -> bool:
    """The tool is off the surface by the plant's truth (the sensor may be the faulty part)."""
    return _true_force_n(drv) < LIFTED_N and drv.cell.plant.surface_distance_m > 0.0


def _expect_fault_retract(drv: CellDriver, code: str, within_s: float = 0.5) -> None:
    """Controlled retract: the fault is latched, the tool leaves the surface, ends in FAULT."""
    drv.wait_for(lambda: drv.fault() == code, within_s, f"fault {code}")
    drv.wait_for(lambda: _lifted_off(drv), 1.0, "the tool off the surface")
    drv.wait_for(lambda: drv.state() == "FAULT", RETRACT_TIMEOUT_S, "FAULT after the retract")
    assert drv.fault() == code
    assert _lifted_off(drv)


def _expect_fault_stop(drv: CellDriver, code: str, within_s: float = 0.5) -> None:
    """Stop: the fault is latched, the axes come to rest in FAULT."""
    drv.wait_for(lambda: drv.state() == "FAULT", within_s, "FAULT")
    assert drv.fault() == code
    drv.run_for(0.3)
    speed = max(abs(v) for v in drv.cell.plant.velocity_m_per_s)
    assert speed < 1e-3


def _expect_reset_needed(drv: CellDriver) -> None:
    """FAULT stays until RESET; START_PASS is refused; RESET brings the cell to IDLE."""
    drv.run_for(0.5)
    assert drv.state() == "FAULT"
    drv.request("START_PASS", expect="WRONG_STATE")
    drv.request("RESET")
    drv.wait_for(lambda: drv.state() == "IDLE", 0.5, "IDLE after RESET")
    assert drv.fault() == "NONE"


# ---- the pass ------------------------------------------------------------------------------
def _full_pass_holds_the_force_on_the_traverse_and_lifts_off_cleanly() -> None:
    drv = _start(friction_mu=0.3, traverse_m=0.05, preset="guarded-fast-cell-pass")
    x0 = drv.cell.plant.position_m[0]
    drv.request("START_PASS")
    drv.wait_for(lambda: drv.state() == "IDLE", 8.0, "the pass to end in IDLE")
    assert drv.fault() == "NONE"
    rec = drv.recording()
    visited = [s for i, s in enumerate(rec.state) if i == 0 or s != rec.state[i - 1]]
    # (IDLE -> ARMED is checked by _start; START_PASS acts in the cycle it is acknowledged.)
    assert visited == ["APPROACH", "CONTACT", "TRAVERSE", "RETRACT", "IDLE"]
    # The traverse: 50 mm along x, with the force in the band all the way.
    assert drv.cell.plant.position_m[0] - x0 == pytest.approx(0.05, abs=1e-3)
    trav = np.flatnonzero(np.array(rec.state) == "TRAVERSE")
    assert rec.t_s[trav[-1]] - rec.t_s[trav[0]] == pytest.approx(2.5, abs=0.3)  # 50 mm at 20 mm/s
    dev = max_deviation_n(rec.t_s, rec.fn_n, F_D_N, rec.t_s[trav[0]], rec.t_s[trav[-1]])
    assert dev is not None and dev <= TRAVERSE_BAND_N
    # The retract: once the force is gone it stays gone (no bounce back onto the surface).
    ret = np.flatnonzero(np.array(rec.state) == "RETRACT")
    after = rec.fn_n[ret[0] :]
    first_free = int(np.flatnonzero(after < LIFTED_N)[0])
    assert np.all(after[first_free:] < 1.0)
    assert drv.cell.plant.surface_distance_m > 0.04  # at the retract height (50 mm)


def _pass_on_a_tilted_surface() -> None:
    # Any planar surface: a workpiece tilted 10 degrees about y, known to the PLC through q1.
    tilt = math.radians(10.0)
    q1 = (math.sin(tilt), 0.0, math.cos(tilt))
    drv = CellDriver(new_cell("fast-cell", 0.0, 19163.0, friction_mu=0.3, surface_normal=q1))
    normal = {"fSurfaceNormalX": q1[0], "fSurfaceNormalY": q1[1], "fSurfaceNormalZ": q1[2]}
    drv.commit_params({**load_preset("guarded-fast-cell-pass"), **normal})
    drv.request("ARM")
    drv.wait_for(lambda: bool(drv.read("GVL_Ads.stStatus.bReady")), 3.0, "ready")
    drv.start_recording()
    start = np.array(drv.cell.plant.position_m)
    drv.request("START_PASS")
    drv.wait_for(lambda: drv.state() == "IDLE", 8.0, "the pass to end in IDLE")
    assert drv.fault() == "NONE"
    rec = drv.recording()
    state = np.array(rec.state)
    trav = np.flatnonzero(state == "TRAVERSE")
    assert trav.size > 0
    dev = max_deviation_n(rec.t_s, rec.fn_n, F_D_N, rec.t_s[trav[0]], rec.t_s[trav[-1]])
    assert dev is not None and dev <= TRAVERSE_BAND_N
    # Approach and retract ran along q1, the traverse 50 mm along +x projected into the plane:
    # the tool ends 50 mm further along the plane, at the retract height above it.
    along = np.array([math.cos(tilt), 0.0, -math.sin(tilt)])
    moved = np.array(drv.cell.plant.position_m) - start
    assert float(along @ moved) == pytest.approx(0.05, abs=1e-3)
    assert abs(moved[1]) < 1e-6
    assert drv.cell.plant.surface_distance_m == pytest.approx(0.05, abs=1e-3)


def _pass_on_a_surface_tilted_unexpectedly() -> None:
    # The PLC expects a level part; the true one rises 10 degrees along the 50 mm traverse
    # (3.5 mm/s at 20 mm/s): the slope tracker keeps the TRUE normal force in the band.
    tilt = math.radians(10.0)
    q1 = (-math.sin(tilt), 0.0, math.cos(tilt))
    drv = CellDriver(new_cell("fast-cell", 0.0, 19163.0, friction_mu=0.3, surface_normal=q1))
    drv.commit_params(load_preset("guarded-fast-cell-pass"))
    drv.request("ARM")
    drv.wait_for(lambda: bool(drv.read("GVL_Ads.stStatus.bReady")), 3.0, "ready")
    true_n: list[float] = []

    def on_traverse(cell: Any) -> None:
        if drv.state() == "TRAVERSE":
            true_n.append(float(cell.plant.normal_force_n))

    drv.cell.add_hook(on_traverse)
    drv.request("START_PASS")
    drv.wait_for(lambda: drv.state() == "IDLE", 8.0, "the pass to end in IDLE")
    assert drv.fault() == "NONE"
    assert len(true_n) > 2000  # 50 mm at 20 mm/s
    assert max(abs(f - F_D_N) for f in true_n) <= TRAVERSE_BAND_N


def _hold_freezes_the_traverse_and_keeps_the_force() -> None:
    drv = _start(friction_mu=0.3, traverse_m=0.05)
    drv.request("START_PASS")
    drv.wait_for(lambda: drv.state() == "TRAVERSE", 2.0, "TRAVERSE")
    drv.run_for(0.5)
    drv.request("HOLD")
    assert drv.state() == "HOLD"
    x_hold = drv.cell.plant.position_m[0]
    t_hold = drv.cell.time_s
    drv.run_for(1.0)
    # The path stands (only the servo's tracking lag of a fraction of a mm is made up) ...
    assert abs(drv.cell.plant.position_m[0] - x_hold) < 1e-3
    # ... and the force is held on the surface all the while.
    rec = drv.recording()
    t_abs = rec.t_s + (drv.cell.time_s - rec.t_s[-1])
    held = t_abs >= t_hold
    dev = max_deviation_n(t_abs[held], rec.fn_n[held], F_D_N, t_hold, drv.cell.time_s)
    assert dev is not None and dev <= TRAVERSE_BAND_N
    drv.request("RESUME")
    assert drv.state() == "TRAVERSE"
    drv.wait_for(lambda: drv.state() == "IDLE", 6.0, "the pass to end in IDLE")
    assert drv.fault() == "NONE"
    assert drv.cell.plant.position_m[0] == pytest.approx(0.05, abs=1e-3)


# ---- retract faults ------------------------------------------------------------------------
def _force_limit_retracts() -> None:
    drv = _start(overrides={"fForceLimit": 25.0})
    _in_contact(drv)
    drv.cell.shift_surface(2.0)  # the workpiece moves 2 mm into the tool: +38 N at once
    _expect_fault_retract(drv, "FORCE_LIMIT")
    _expect_reset_needed(drv)


def _sensor_status_error_retracts() -> None:
    drv = _start()
    _in_contact(drv)
    drv.cell.corrupt_sensor()
    _expect_fault_retract(drv, "SENSOR_ERROR")
    drv.cell.clear_faults()
    _expect_reset_needed(drv)


def _sensor_saturation_retracts() -> None:
    drv = _start()
    _in_contact(drv)
    drv.cell.corrupt_sensor(status_word=(1 << 31) | (1 << 17))
    _expect_fault_retract(drv, "SENSOR_SATURATION")
    drv.cell.clear_faults()
    _expect_reset_needed(drv)


def _frozen_sample_counter_retracts() -> None:
    drv = _start()
    _in_contact(drv)
    drv.cell.freeze_sensor()
    _expect_fault_retract(drv, "SENSOR_STALE")
    drv.cell.clear_faults()
    _expect_reset_needed(drv)


def _heartbeat_lost_during_a_pass_retracts() -> None:
    drv = _start()
    _in_contact(drv)
    drv.heartbeat = False  # the supervisor hangs
    timeout_s = float(drv.read("GVL_Ads.stParamsActive.fHeartbeatTimeout"))
    drv.run_for(0.8 * timeout_s)
    assert drv.state() == "CONTACT"  # not before the timeout
    _expect_fault_retract(drv, "HEARTBEAT_LOST")
    drv.heartbeat = True
    _expect_reset_needed(drv)


def _heartbeat_is_not_needed_outside_a_pass() -> None:
    drv = _start()
    drv.heartbeat = False
    drv.run_for(2.0)
    assert drv.state() == "ARMED" and drv.fault() == "NONE"


# ---- stop faults ---------------------------------------------------------------------------
def _drive_fault_stops_all_axes() -> None:
    drv = _start()
    _in_contact(drv)
    drv.cell.drive_fault(1)
    _expect_fault_stop(drv, "DRIVE_FAULT")
    assert not drv.read("GVL_Ads.stStatus.bDrivesEnabled")
    # While the drive keeps its fault, a RESET cannot clear it: the cell stays in FAULT.
    drv.request("RESET")
    drv.run_for(0.3)
    assert drv.state() == "FAULT" and drv.fault() == "DRIVE_FAULT"
    drv.cell.clear_faults()
    _expect_reset_needed(drv)


def _estop_stops_and_reset_waits_for_the_chain() -> None:
    drv = _start()
    _in_contact(drv)
    drv.cell.estop()
    _expect_fault_stop(drv, "ESTOP")
    drv.request("RESET", expect="CONDITION_ACTIVE")
    drv.cell.estop(False)
    _expect_reset_needed(drv)


def _velocity_limit_stops() -> None:
    # The command limiter keeps every command under the limit, so only an axis that runs away
    # from its command (a drive or encoder failure) can exceed it: make the z axis do that
    # mid-flight, as a physical disturbance of the plant.
    drv = _start()
    drv.request("START_PASS")
    drv.run_for(0.1)
    assert drv.state() == "APPROACH"
    drv.cell.plant.drives[2].velocity_m_per_s = -0.6
    _expect_fault_stop(drv, "VELOCITY_LIMIT")
    assert drv.cell.plant.surface_distance_m > 0.0  # it stopped in free space
    _expect_reset_needed(drv)


def _surface_not_found_retracts() -> None:
    drv = _start()
    drv.cell.shift_surface(-40.0)  # the workpiece is missing where it should be
    drv.request("START_PASS")
    _expect_fault_retract(drv, "SURFACE_NOT_FOUND", within_s=2.0)
    depth_m = float(drv.read("GVL_Ads.stParamsActive.fSearchDepth"))
    assert min(drv.recording().z_m) > -depth_m - 0.005  # it went no deeper than the search depth
    _expect_reset_needed(drv)


def _workspace_limit_stops() -> None:
    # The traverse runs towards a box edge 20 mm away: the tool must not pass it.
    drv = _start(traverse_m=0.05, overrides={"fWorkspaceMaxX": 0.02})
    drv.request("START_PASS")
    drv.wait_for(lambda: drv.state() in ("TRAVERSE", "FAULT"), 3.0, "TRAVERSE")
    _expect_fault_stop(drv, "WORKSPACE_LIMIT", within_s=1.5)  # 20 mm at 20 mm/s
    assert drv.cell.plant.position_m[0] < 0.025
    _expect_reset_needed(drv)


# ---- the tests: each scenario on its own cold-start PLC, in a forked child -----------------


def test_full_pass_holds_the_force_on_the_traverse_and_lifts_off_cleanly() -> None:
    run_isolated(_full_pass_holds_the_force_on_the_traverse_and_lifts_off_cleanly)


def test_pass_on_a_tilted_surface() -> None:
    run_isolated(_pass_on_a_tilted_surface)


def test_pass_on_a_surface_tilted_unexpectedly() -> None:
    run_isolated(_pass_on_a_surface_tilted_unexpectedly)


def test_hold_freezes_the_traverse_and_keeps_the_force() -> None:
    run_isolated(_hold_freezes_the_traverse_and_keeps_the_force)


def test_force_limit_retracts() -> None:
    run_isolated(_force_limit_retracts)


def test_sensor_status_error_retracts() -> None:
    run_isolated(_sensor_status_error_retracts)


def test_sensor_saturation_retracts() -> None:
    run_isolated(_sensor_saturation_retracts)


def test_frozen_sample_counter_retracts() -> None:
    run_isolated(_frozen_sample_counter_retracts)


def test_heartbeat_lost_during_a_pass_retracts() -> None:
    run_isolated(_heartbeat_lost_during_a_pass_retracts)


def test_heartbeat_is_not_needed_outside_a_pass() -> None:
    run_isolated(_heartbeat_is_not_needed_outside_a_pass)


def test_drive_fault_stops_all_axes() -> None:
    run_isolated(_drive_fault_stops_all_axes)


def test_estop_stops_and_reset_waits_for_the_chain() -> None:
    run_isolated(_estop_stops_and_reset_waits_for_the_chain)


def test_velocity_limit_stops() -> None:
    run_isolated(_velocity_limit_stops)


def test_surface_not_found_retracts() -> None:
    run_isolated(_surface_not_found_retracts)


def test_workspace_limit_stops() -> None:
    run_isolated(_workspace_limit_stops)
