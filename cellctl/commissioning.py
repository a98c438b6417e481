"""Commissioning measurements as the supervisor runs them: servo lag and contact stiffness.

The PLC moves the tool (``FB_Commissioning``, state COMMISSION; plc/README.md, "Commissioning")
with its safety checks; the supervisor writes ``GVL_Commission.stSetup``, arms, sends the request,
keeps the heartbeat going, drains the sample ring (into a log, if given) and, once the PLC is
done, fits what was measured: the servo lag to the commanded and measured velocity of the samples
(``cellctl.servolag``), the stiffness to the PLC's dwell points (``cellctl.stiffness``, Table I).
Written against the contract client only, so it runs over ADS and on the in-process cell alike.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import structlog

from cellctl.contract import CellClient, ContractError
from cellctl.errors import CellError
from cellctl.logbook import LogSink
from cellctl.samples import SAMPLE_DTYPE
from cellctl.servolag import LagFit, fit_servo_lag
from cellctl.stiffness import StiffnessFit, fit
from cellctl.stream import SampleStream

log = structlog.get_logger(__name__)

SETUP = "GVL_Commission.stSetup"
RESULT = "GVL_Commission.stResult"
AXES = {"x": 1, "y": 2, "z": 3}
READY_TIMEOUT_S = 5.0
HEARTBEAT_PERIOD_S = 0.05  # far inside the PLC's fHeartbeatTimeout (0.5 s by default)
CHECK_EVERY = 10  # the state is read and the ring drained every 10th wait (about 20 ms)
CYCLE_S = 0.001
# why a measurement ended, in words (E_CommissionOutcome)
OUTCOMES = {
    "ABORTED": "ended by a request or a fault (see `cellctl status`)",
    "CONTACT": "a force above fContactThreshold in free space: the tool was retracted; "
    "move it into free space and measure again",
    "SURFACE_NOT_FOUND": "no touch within fSearchDepth below the expected surface: the tool was "
    "retracted; check the surface point of the parameter block",
}


class CommissionError(CellError):
    """A measurement was refused, did not finish, or gave nothing to fit."""


@dataclass
class Measurement:
    """What the PLC did: the samples of state COMMISSION and its result block."""

    rows: np.ndarray  # SAMPLE_DTYPE rows while in COMMISSION
    result: dict[str, Any]  # GVL_Commission.stResult, enums as names
    lost: int  # samples lost from the stream


@dataclass
class LagReport:
    axis: str
    fit: LagFit
    measurement: Measurement


@dataclass
class StiffnessReport:
    fit: StiffnessFit
    depth_m: np.ndarray  # the PLC's points: penetration past the touch [m]
    force_n: np.ndarray  # ... and force [N]
    measurement: Measurement

    @property
    def range_n_per_m(self) -> tuple[float, float]:
        """The stiffness range the workpiece shows: below a knee (if any) to above it."""
        k = self.fit.k_e_n_per_m
        low = self.fit.knee.stiffness_below_n_per_m if self.fit.knee is not None else k
        return min(low, k), max(low, k)


def _names(client: CellClient, block: dict[str, Any]) -> dict[str, Any]:
    out = dict(block)
    for key, enum in (("eKind", "E_Request"), ("eOutcome", "E_CommissionOutcome"),
                      ("ePhase", "E_CommissionPhase")):  # fmt: skip
        if key in out:
            out[key] = client.enum_name(enum, int(out[key]))
    return out


def write_setup(client: CellClient, changes: Mapping[str, Any]) -> dict[str, Any]:
    """``changes`` on top of the PLC's current ``stSetup``, written as one block."""
    setup = dict(client.io.read(SETUP))
    unknown = sorted(set(changes) - set(setup))
    if unknown:
        raise CommissionError(f"ST_CommissionSetup has no field {unknown[0]!r}")
    setup.update(changes)
    client.io.write(SETUP, setup)
    return setup


def run_measurement(
    client: CellClient,
    stream: SampleStream,
    request: str,
    setup: Mapping[str, Any],
    *,
    sink: LogSink | None = None,
    timeout_s: float = 120.0,
) -> Measurement:
    """Arm if needed, run one measurement to its end, and return its samples and result."""
    state = client.state()
    if state == "FAULT":
        raise CommissionError(
            f"the cell is in FAULT ({client.fault()}): clear the cause, then `cellctl reset`"
        )
    if state not in ("IDLE", "ARMED"):
        raise CommissionError(f"a measurement starts from IDLE or ARMED; the cell is {state}")
    write_setup(client, setup)
    if state == "IDLE":
        client.request("ARM")
    client.wait_until(
        lambda: bool(client.io.read("GVL_Ads.stStatus.bReady")),
        READY_TIMEOUT_S,
        "the drives enabled and the sensor tared",
    )
    stream.start()
    batches: list[np.ndarray] = []
    try:
        client.request(request)
    except ContractError as exc:
        raise CommissionError(f"the PLC refused the measurement: {exc}") from None
    run = int(client.io.read(f"{RESULT}.nRun"))
    if sink is not None:
        sink.write_event("info", f"{request} accepted (run {run})")
    calls = 0
    final = "COMMISSION"

    def finished() -> bool:
        nonlocal calls, final
        client.keep_alive(HEARTBEAT_PERIOD_S)
        calls += 1
        if calls % CHECK_EVERY:
            return False
        _drain(stream, sink, batches)
        final = client.state()
        # the stiffness run ends with a retract: wait until the tool is away
        return final not in ("COMMISSION", "RETRACT")

    try:
        client.wait_until(finished, timeout_s, f"the end of {request}")
    except ContractError as exc:  # too long: away from the surface if still measuring
        name = "RETRACT" if client.state() == "COMMISSION" else "STOP"
        _stop_quietly(client, name)
        raise CommissionError(f"{exc}; {name} requested") from None
    except KeyboardInterrupt:
        _stop_quietly(client, "RETRACT" if client.state() == "COMMISSION" else "STOP")
        raise
    _drain(stream, sink, batches)
    rows = np.concatenate(batches) if batches else np.zeros(0, SAMPLE_DTYPE)
    commission = client.enum_value("E_CellState", "COMMISSION")
    rows = rows[rows["state"] == commission]
    result = _names(client, dict(client.io.read(RESULT)))
    if sink is not None:
        sink.write_event("info", f"{request} ended: {result['eOutcome']}, state {final}")
    if result["eOutcome"] != "DONE":
        why = OUTCOMES.get(result["eOutcome"], result["eOutcome"])
        raise CommissionError(
            f"{request} did not finish: {result['eOutcome']} ({why}); "
            f"state {final}, fault {client.fault()}"
        )
    return Measurement(rows, result, stream.lost)


def _drain(stream: SampleStream, sink: LogSink | None, batches: list[np.ndarray]) -> None:
    rows = stream.poll()
    if len(rows):
        batches.append(rows)
        if sink is not None:
            sink.write_samples(rows, time.time_ns())


def _stop_quietly(client: CellClient, name: str) -> None:
    try:
        client.request(name)
    except ContractError as exc:
        log.warning("request not accepted", request=name, reason=str(exc))


def servo_lag(
    client: CellClient,
    stream: SampleStream,
    *,
    axis: str = "z",
    setup: Mapping[str, Any] | None = None,
    sink: LogSink | None = None,
) -> LagReport:
    """Velocity steps along ``axis`` in free space; the fitted delay, lag and model."""
    if axis not in AXES:
        raise CommissionError(f"--axis {axis!r}: one of x, y, z")
    m = run_measurement(
        client, stream, "COMMISSION_SERVO_LAG", {**(setup or {}), "nAxis": AXES[axis]}, sink=sink
    )
    if m.lost:
        raise CommissionError(f"{m.lost} samples were lost during the steps: measure again")
    if len(m.rows) < 2 or not bool(np.all(np.diff(m.rows["cycle"].astype(np.int64)) == 1)):
        raise CommissionError("the samples of the steps are not one per cycle: measure again")
    u = m.rows[f"vcmd_{axis}"].astype(np.float64)
    v = m.rows[f"v{axis}"].astype(np.float64)
    return LagReport(axis, fit_servo_lag(u, v, CYCLE_S), m)


def stiffness(
    client: CellClient,
    stream: SampleStream,
    *,
    setup: Mapping[str, Any] | None = None,
    sink: LogSink | None = None,
) -> StiffnessReport:
    """Guarded touch and stepwise penetration (Table I); the fitted k_e and knee."""
    m = run_measurement(client, stream, "COMMISSION_STIFFNESS", dict(setup or {}), sink=sink)
    n = int(m.result["nPoints"])
    depth = np.asarray(list(m.result["aDepth"])[:n], dtype=np.float64)
    force = np.asarray(list(m.result["aForce"])[:n], dtype=np.float64)
    if sink is not None:
        for i, (x, f) in enumerate(zip(depth, force, strict=True), start=1):
            sink.write_event("info", f"point {i}: penetration {x * 1e3:.4f} mm, force {f:.3f} N")
    result = fit(depth, force, f"{n} points of the PLC's stepwise penetration")
    return StiffnessReport(result, depth, force, m)
