"""Tc2_MC2's simple motion blocks (MC_MoveAbsolute, MC_MoveRelative, MC_MoveVelocity, MC_Halt,
MC_Stop) on the soft PLC's simulated axis: the PLCopen state machines Beckhoff documents
(Busy/Active/Done/CommandAborted/Error), the NC-PLC error codes, and a set point that keeps to
the commanded velocity and ramps. 1 ms task: one set point step per cycle."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import pytest

from fakes.softplc import load_project
from tests.unit.softplc.stproj import Pou, write_project

MAIN = Pou(
    """PROGRAM MAIN
VAR
    axis : AXIS_REF;
    power : MC_Power;
    absolute : MC_MoveAbsolute;
    relative : MC_MoveRelative;
    velocity : MC_MoveVelocity;
    halt : MC_Halt;
    stop : MC_Stop;
    reset : MC_Reset;
END_VAR""",
    """power(Enable := TRUE, Enable_Positive := TRUE, Enable_Negative := TRUE, Axis := axis);
absolute(Axis := axis);
relative(Axis := axis);
velocity(Axis := axis);
halt(Axis := axis);
stop(Axis := axis);
reset(Axis := axis);""",
)


@pytest.fixture()
def rt(tmp_path: Path) -> Any:
    rt = load_project(write_project(tmp_path, MAIN, libraries=["Tc2_Standard", "Tc2_MC2"]))
    rt.write("MAIN.axis.NcToPlc.StateDWord", 1)  # the drive reports itself enabled
    return rt


def _set(rt: Any, fb: str, **inputs: Any) -> None:
    for k, v in inputs.items():
        rt.write(f"MAIN.{fb}.{k}", v)


def _flags(rt: Any, fb: str, *names: str) -> tuple[Any, ...]:
    return tuple(rt.read(f"MAIN.{fb}.{n}") for n in names)


def _run_until(rt: Any, done: str, limit: int) -> list[tuple[float, float]]:
    """(position, velocity) after each cycle until ``done`` reads TRUE."""
    trace = []
    for _ in range(limit):
        rt.run(1)
        trace.append((rt.read("MAIN.axis.NcToPlc.ActPos"), rt.read("MAIN.axis.NcToPlc.ActVelo")))
        if rt.read(done):
            return trace
    raise AssertionError(f"{done} not set within {limit} cycles")


def test_move_absolute_ramps_cruises_and_stops_at_the_target(rt: Any) -> None:
    _set(rt, "absolute", Position=10.0, Velocity=100.0, Acceleration=1000.0,
         Deceleration=1000.0, Execute=True)  # fmt: skip
    trace = _run_until(rt, "MAIN.absolute.Done", 400)
    # 0.1 s up to 100/s, 0.1 s down: 0.2 s in all (a few cycles less with the discrete ramps)
    assert 190 <= len(trace) <= 202
    assert trace[-1] == (10.0, 0.0)
    v = [tv for _, tv in trace]
    assert max(v) == pytest.approx(100.0) and min(v) >= 0.0
    steps = [b - a for a, b in itertools.pairwise(v[:-1])]  # the last one stops at the target
    assert max(abs(dv) for dv in steps) <= 1000.0 * 0.001 + 1e-9
    assert _flags(rt, "absolute", "Busy", "Active", "Error") == (False, False, False)
    rt.run(3)
    assert rt.read("MAIN.absolute.Done")  # while Execute stays TRUE
    _set(rt, "absolute", Execute=False)
    rt.run(1)
    assert not rt.read("MAIN.absolute.Done")


def test_move_relative_goes_by_the_distance_from_where_it_starts(rt: Any) -> None:
    rt.write("MAIN.axis.NcToPlc.SetPos", 4.0)
    _set(rt, "relative", Distance=-1.5, Velocity=50.0, Execute=True)  # no ramps
    trace = _run_until(rt, "MAIN.relative.Done", 100)
    # the cycle the command starts in, then 1.5 at 50/s: 30 cycles (+1 for rounding)
    assert trace[-1] == (2.5, 0.0) and 31 <= len(trace) <= 32
    assert rt.read("MAIN.axis.NcToPlc.TargetPos") == 2.5


def test_a_new_command_aborts_the_running_one(rt: Any) -> None:
    _set(rt, "velocity", Velocity=20.0, Acceleration=2000.0, Direction="MC_Negative_Direction",
         Execute=True)  # fmt: skip
    _run_until(rt, "MAIN.velocity.InVelocity", 50)
    assert rt.read("MAIN.axis.NcToPlc.ActVelo") == -20.0
    assert _flags(rt, "velocity", "Busy", "Active") == (True, True)  # holds the velocity
    _set(rt, "halt", Deceleration=400.0, Execute=True)
    trace = _run_until(rt, "MAIN.halt.Done", 100)
    assert _flags(rt, "velocity", "CommandAborted", "Busy", "InVelocity") == (True, False, False)
    # 20/s at 400/s^2: 50 ms, after the cycle the command starts in (+1 for rounding)
    assert 51 <= len(trace) <= 52 and trace[-1][1] == 0.0
    assert all(abs(b[1] - a[1]) <= 0.4 + 1e-9 for a, b in itertools.pairwise(trace))


def test_stop_locks_the_axis_until_execute_falls(rt: Any) -> None:
    _set(rt, "velocity", Velocity=10.0, Execute=True)
    rt.run(5)
    _set(rt, "stop", Deceleration=1000.0, Execute=True)
    _run_until(rt, "MAIN.stop.Done", 50)
    _set(rt, "absolute", Position=1.0, Velocity=1.0, Execute=True)
    rt.run(1)
    assert _flags(rt, "absolute", "Error", "ErrorID", "Busy") == (True, 0x4B01, False)
    assert _flags(rt, "stop", "Busy", "Done") == (True, True)  # Busy while Execute is TRUE
    _set(rt, "absolute", Execute=False)
    _set(rt, "stop", Execute=False)
    rt.run(1)
    assert _flags(rt, "stop", "Busy") == (False,)
    _set(rt, "absolute", Execute=True)
    rt.run(1)
    assert _flags(rt, "absolute", "Busy", "Error") == (True, False)


@pytest.mark.parametrize(
    ("setup", "inputs", "error_id"),
    [
        ({"MAIN.axis.NcToPlc.StateDWord": 0}, {}, 0x4B01),  # not enabled
        ({"MAIN.axis.NcToPlc.ErrorCode": 0x4550}, {}, 0x4B01),  # in error
        ({}, {"Velocity": 0.0}, 0x4B06),
        ({}, {"Acceleration": -1.0}, 0x4B06),
        ({}, {"BufferMode": "MC_Buffered"}, 0x4B05),
    ],
)
def test_commands_the_axis_cannot_take_end_in_an_error(
    rt: Any, setup: dict[str, Any], inputs: dict[str, Any], error_id: int
) -> None:
    for k, v in setup.items():
        rt.write(k, v)
    _set(rt, "absolute", **{"Position": 1.0, "Velocity": 1.0, **inputs, "Execute": True})
    rt.run(1)
    assert _flags(rt, "absolute", "Error", "ErrorID", "Busy", "Active") == (
        True, error_id, False, False)  # fmt: skip
    assert rt.read("MAIN.axis.NcToPlc.ActPos") == 0.0


def test_an_axis_error_ends_the_move_and_reset_clears_it(rt: Any) -> None:
    _set(rt, "absolute", Position=5.0, Velocity=10.0, Execute=True)
    rt.run(10)
    rt.write("MAIN.axis.NcToPlc.ErrorCode", 0x4550)
    rt.run(1)
    assert _flags(rt, "absolute", "Error", "ErrorID", "Busy") == (True, 0x4550, False)
    _set(rt, "reset", Execute=True)
    rt.run(1)
    _set(rt, "absolute", Execute=False)
    rt.run(1)
    _set(rt, "absolute", Execute=True)
    trace = _run_until(rt, "MAIN.absolute.Done", 1000)
    assert trace[-1] == (5.0, 0.0)
