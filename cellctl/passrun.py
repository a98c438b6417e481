"""A machining pass as the supervisor runs it: arm, approach, contact, traverse, retract.

The PLC runs the pass (its state machine, control law and safety checks); the supervisor commits
the parameter block, sends the requests, keeps the heartbeat going, drains the sample ring into
the log and shows progress. Ctrl-C asks the PLC to RETRACT and waits for it (a second Ctrl-C asks
STOP). If the supervisor dies, the PLC's heartbeat check retracts by itself.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import structlog

from cellctl.contract import CellClient, ContractError
from cellctl.logbook import LogSink as Sink
from cellctl.metrics import ContactMetrics, pass_metrics
from cellctl.samples import SAMPLE_DTYPE
from cellctl.stream import Gap, SampleStream
from drivers.errors import DeviceError

log = structlog.get_logger(__name__)

# The ring is drained (and the heartbeat written) every POLL_PLC_S of PLC time: every 20 ms in
# real time, every 2 ms against a 10x simulated cell. The ring holds 2.048 s of PLC time and the
# heartbeat timeout is 0.5 s by default, so both have a wide margin at any speed.
POLL_PLC_S = 0.02
POLL_WALL_MIN_S = 0.0005
STATUS_PERIOD_S = 0.1  # progress display and state checks
DIAGNOSTICS_PERIOD_S = 1.0
READY_TIMEOUT_S = 5.0
END_STATES = ("IDLE", "FAULT")


class Progress(Protocol):
    def update(self, status: Mapping[str, Any], stream: SampleStream, elapsed_s: float) -> None: ...
    def done(self) -> None: ...


@dataclass
class PassReport:
    """What a pass did: its samples, how it ended, its metrics."""

    rows: np.ndarray
    final_state: str
    fault: str
    interrupted: bool
    lost: int
    received: int
    reconnects: int
    force_desired_n: float
    metrics: ContactMetrics | None
    gaps: list[Gap] = field(default_factory=list)
    events: list[str] = field(default_factory=list)
    error: str | None = None  # why supervision ended early (the link was lost)

    @property
    def ok(self) -> bool:
        return (
            self.fault == "NONE"
            and self.final_state == "IDLE"
            and not self.interrupted
            and self.error is None
        )


class Recorder:
    """Drains the ring into a sink, keeps the heartbeat, reports diagnostics once a second."""

    def __init__(
        self,
        client: CellClient,
        stream: SampleStream,
        sink: Sink | None,
        *,
        heartbeat_period_s: float | None,  # None: no heartbeat (a target without a pass)
        keep: bool = True,
        reconnects: Callable[[], int] = lambda: 0,
    ) -> None:
        self.client = client
        self.stream = stream
        self.sink = sink
        self.heartbeat_period_s = heartbeat_period_s
        self.keep = keep
        self.reconnects = reconnects
        self.batches: list[np.ndarray] = []
        self._last_diag = time.monotonic()
        self._diag_received = 0
        self._poll_s = 0.0
        self._last_t_s: float | None = None
        self._pace_from: tuple[float, float] | None = None  # (wall, PLC) time of a poll
        self.speed = 1.0  # PLC seconds per wall second, as observed
        stream.on_gap = self._on_gap

    def _on_gap(self, gap: Gap) -> None:
        log.warning("samples lost", lost=gap.lost, first_cycle=gap.first_cycle, reason=gap.reason)
        self.event(
            "warning", f"{gap.lost} samples lost from cycle {gap.first_cycle} ({gap.reason})"
        )

    def event(self, level: str, message: str) -> None:
        if self.sink is not None:
            self.sink.write_event(level, message, t_s=self._last_t_s)

    def poll(self) -> np.ndarray:
        """One drain of the ring (and a heartbeat if due)."""
        if self.heartbeat_period_s is not None:
            self.client.keep_alive(self.heartbeat_period_s)
        start = time.perf_counter()
        rows = self.stream.poll()
        self._poll_s = time.perf_counter() - start
        self._pace(start, rows)
        if len(rows):
            self._last_t_s = float(rows["t_s"][-1])
            if self.sink is not None:
                self.sink.write_samples(rows, time.time_ns())
            if self.keep:
                self.batches.append(rows)
        now = time.monotonic()
        if now - self._last_diag >= DIAGNOSTICS_PERIOD_S:
            self.diagnostics(now)
        return rows

    def _pace(self, wall_s: float, rows: np.ndarray) -> None:
        """Learn how fast the PLC's clock runs against the wall clock (1 in real time)."""
        if len(rows) and self._pace_from is not None:
            plc_s = float(rows["t_s"][-1]) - self._pace_from[1]
            wall = wall_s - self._pace_from[0]
            if wall > 0.05 and plc_s > 0:
                self.speed = max(plc_s / wall, 1.0)
                self._pace_from = (wall_s, float(rows["t_s"][-1]))
        elif len(rows):
            self._pace_from = (wall_s, float(rows["t_s"][-1]))

    def sleep(self) -> None:
        """Until the next poll is due: POLL_PLC_S of PLC time."""
        time.sleep(max(POLL_PLC_S / self.speed, POLL_WALL_MIN_S))

    def diagnostics(self, now: float) -> None:
        rate = (self.stream.received - self._diag_received) / max(now - self._last_diag, 1e-9)
        self._last_diag, self._diag_received = now, self.stream.received
        if self.sink is not None:
            self.sink.write_diagnostics(
                {
                    "samples_per_s": round(rate, 1),
                    "received": self.stream.received,
                    "lost": self.stream.lost,
                    "poll_latency_ms": round(self._poll_s * 1e3, 3),
                    "reconnects": self.reconnects(),
                },
                t_s=self._last_t_s,
            )

    def rows(self) -> np.ndarray:
        if not self.batches:
            return np.zeros(0, dtype=SAMPLE_DTYPE)
        return np.concatenate(self.batches)


def run_pass(
    client: CellClient,
    stream: SampleStream,
    sink: Sink | None,
    progress: Progress | None,
    *,
    changes: Mapping[str, Any],  # ST_Params fields to use (enum fields as names or numbers)
    dwell_s: float = 2.0,
    timeout_s: float = 120.0,
    reconnects: Callable[[], int] = lambda: 0,
) -> PassReport:
    """Commit ``changes``, arm, run one pass to its end, and report it."""
    status = client.status()
    if status["eState"] == "FAULT":
        raise ContractError(
            f"the cell is in FAULT ({status['eFault']}): clear the cause, then `cellctl reset`"
        )
    if status["eState"] not in ("IDLE", "ARMED"):
        raise ContractError(f"a pass needs IDLE or ARMED; the cell is {status['eState']}")
    in_use = client.io.read("GVL_Ads.stParamsActive")  # enum fields as numbers, like changes
    params_changed = {k: v for k, v in changes.items() if in_use.get(k) != v}
    if params_changed:
        client.commit_params(changes)
    active = client.params(active=True)
    heartbeat_s = 0.0  # every poll: POLL_PLC_S of PLC time, far inside fHeartbeatTimeout
    recorder = Recorder(client, stream, sink, heartbeat_period_s=heartbeat_s, reconnects=reconnects)
    events: list[str] = []

    def event(level: str, message: str) -> None:
        events.append(message)
        recorder.event(level, message)
        log.info(message)

    if params_changed:
        event("info", "parameter block committed: " + ", ".join(sorted(params_changed)))
    if status["eState"] == "IDLE":
        client.request("ARM")
        event("info", "ARM accepted")
    client.wait_until(
        lambda: bool(client.io.read("GVL_Ads.stStatus.bReady")),
        READY_TIMEOUT_S,
        "the drives enabled and the sensor tared",
    )
    stream.start()
    client.request("START_PASS")
    event("info", "pass started")
    interrupted = False
    started = time.monotonic()
    plc_start = float(status["fTime"])
    contact_since: float | None = None  # PLC time: dwell and timeout follow the PLC's clock
    retract_sent = False
    last_status = 0.0
    state = "APPROACH"
    fault = "NONE"
    error: str | None = None

    def retract(level: str, message: str) -> None:
        nonlocal retract_sent
        if not retract_sent:
            retract_sent = True
            _request_quietly(client, "RETRACT")
            event(level, message)

    while True:
        try:
            recorder.poll()
            now = time.monotonic()
            if now - last_status >= STATUS_PERIOD_S:
                last_status = now
                status = client.status()
                plc_now = float(status["fTime"])
                if status["eState"] != state:
                    event("info", f"state {state} -> {status['eState']}")
                    state = status["eState"]
                if status["eFault"] != "NONE" and status["eFault"] != fault:
                    fault = status["eFault"]
                    event("error", f"fault {fault}")
                if progress is not None:
                    progress.update(status, stream, now - started)
                if state in END_STATES:
                    break
                # A pass without a traverse holds the force until asked to retract.
                if state == "CONTACT" and float(active["fTraverseLength"]) == 0.0:
                    contact_since = plc_now if contact_since is None else contact_since
                    if plc_now - contact_since >= dwell_s:
                        retract("info", f"RETRACT after {dwell_s:g} s in contact")
                if plc_now - plc_start > timeout_s:
                    retract("warning", f"pass took longer than {timeout_s:g} s: RETRACT")
            recorder.sleep()
        except (DeviceError, ContractError) as exc:
            # The link is gone for good (the session already tried to reopen it): the PLC's
            # heartbeat check retracts by itself. Keep what was logged; report what is known.
            error = str(exc)
            event("error", f"supervision lost: {exc}; the PLC retracts on its heartbeat timeout")
            state = "UNKNOWN"
            break
        except KeyboardInterrupt:
            if interrupted:  # a second Ctrl-C: stop at once
                _request_quietly(client, "STOP")
                event("warning", "interrupted again: STOP requested")
                continue
            interrupted = True
            retract("warning", "interrupted: RETRACT requested")
    if error is None:
        recorder.poll()
        recorder.diagnostics(time.monotonic())
    if progress is not None:
        progress.done()
    rows = recorder.rows()
    force_desired = float(active["fForceDesired"])
    states = client.types.enum("E_CellState").values
    approach = np.flatnonzero(rows["state"] == states["APPROACH"])
    pass_rows = rows[approach[0] :] if approach.size else rows[:0]
    metrics = None
    if len(pass_rows) > 1 and bool(np.all(np.diff(pass_rows["t_s"]) > 0)):
        metrics = pass_metrics(
            pass_rows["t_s"], pass_rows["fn"], pass_rows["state"], states["RETRACT"], force_desired
        )
    event("info" if fault == "NONE" else "error", f"pass ended in {state}, fault {fault}")
    return PassReport(
        rows=rows,
        final_state=state,
        fault=fault,
        interrupted=interrupted,
        lost=stream.lost,
        received=stream.received,
        reconnects=reconnects(),
        force_desired_n=force_desired,
        metrics=metrics,
        gaps=list(stream.gaps),
        events=events,
        error=error,
    )


def _request_quietly(client: CellClient, name: str) -> None:
    """A request during shutdown: a reject (already retracting, say) is logged, not raised."""
    try:
        client.request(name)
    except ContractError as exc:
        log.warning("request not accepted", request=name, reason=str(exc))
