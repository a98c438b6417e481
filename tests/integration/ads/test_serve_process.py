"""``python -m fakes serve`` in a subprocess, pyads in the test process: real cross-process ADS."""

from __future__ import annotations

import ctypes
import itertools
import os
import re
import select
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pyads
import pytest

from tests.integration.ads.conftest import next_net_id

FIXTURE = Path(__file__).parent / "plc_fixture" / "AdsFixture.plcproj"
REPO = Path(__file__).resolve().parents[3]
START_TIMEOUT_S = 180.0  # a cold soft PLC parse cache costs ~40 s on CI
STREAM_S = 10.0
STREAM_LIMIT_S = 120.0  # against a hang only
CYCLE_100NS = 10_000  # 1 ms in FILETIME ticks
LISTENING = re.compile(r"^listening (127\.0\.0\.1):(\d+) net-id ([\d.]+)$")


@dataclass
class Served:
    proc: subprocess.Popen[str]
    host: str
    port: int
    net_id: str

    def connection(self) -> pyads.Connection:
        plc = pyads.Connection(self.net_id, 851, f"{self.host}:{self.port}")
        plc.open()
        return plc

    def inject(self, *command: str) -> str:
        out = subprocess.run(
            [sys.executable, "-m", "fakes", "inject", "--port", str(self.port),
             "--net-id", self.net_id, *command],
            capture_output=True, text=True, timeout=30, cwd=REPO, check=True,
        )  # fmt: skip
        return out.stdout.strip()


@pytest.fixture
def served() -> Iterator[Served]:
    yield from _serve(["--project", str(FIXTURE)])


@pytest.fixture
def served_cell() -> Iterator[Served]:
    yield from _serve(["--config", str(REPO / "config" / "sim.yaml")])


def _serve(target: list[str]) -> Iterator[Served]:
    net_id = next_net_id()
    proc = subprocess.Popen(
        [sys.executable, "-m", "fakes", "serve", *target, "--port", "0",
         "--net-id", net_id, "--speed", "realtime"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=REPO,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )  # fmt: skip
    try:
        assert proc.stdout is not None
        ready, _, _ = select.select([proc.stdout], [], [], START_TIMEOUT_S)
        assert ready, "the served cell printed no listening line"
        line = proc.stdout.readline().strip()
        match = LISTENING.match(line)
        assert match, f"unexpected first line {line!r}"
        assert match.group(3) == net_id
        yield Served(proc, match.group(1), int(match.group(2)), net_id)
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_listening_line_and_device_info(served: Served) -> None:
    plc = served.connection()
    try:
        assert plc.read_device_info()[0] == "Plc30 App"
        first = plc.read_by_name("GVL_Fx.nCounter", pyads.PLCTYPE_UDINT)
        time.sleep(0.2)
        assert plc.read_by_name("GVL_Fx.nCounter", pyads.PLCTYPE_UDINT) > first + 100
    finally:
        plc.close()


def test_reconnect_after_injected_drop(served: Served) -> None:
    plc = served.connection()
    plc.set_timeout(500)  # ms; AdsLib only notices the drop when a request times out
    try:
        assert plc.read_state()[0] == 5
        assert int(served.inject("drop")) >= 1
        time.sleep(0.3)
        with pytest.raises(pyads.ADSError):
            plc.read_state()
        plc.close()
        plc.open()
        assert plc.read_state()[0] == 5
        assert plc.read_by_name("GVL_Fx.nCounter", pyads.PLCTYPE_UDINT) > 0
        assert '"dropped_injected": 1' in served.inject("stats")
    finally:
        plc.close()


def _count(samples: list[tuple[int, int]], lock: threading.Lock) -> int:
    with lock:
        return len(samples)


@pytest.mark.slow
def test_notifications_for_10_s_at_1_khz_lose_nothing(served_cell: Served) -> None:
    """The composed cell (soft PLC + plant + I/O map) in real time, its cycle counter streamed."""
    served = served_cell
    plc = served.connection()
    lock = threading.Lock()
    samples: list[tuple[int, int]] = []  # (FILETIME, counter)

    def on_sample(notification: object, _name: str) -> None:
        # pyads hands the raw notification; keep the AdsLib thread's work minimal.
        _handle, filetime, value = plc.parse_notification(notification, pyads.PLCTYPE_UDINT, True)
        with lock:
            samples.append((filetime, value))

    attr = pyads.NotificationAttrib(
        ctypes.sizeof(pyads.PLCTYPE_UDINT), pyads.ADSTRANS_SERVERCYCLE, max_delay=10, cycle_time=1
    )
    try:
        handles = plc.add_device_notification("GVL_Ads.stStatus.nCycleCount", attr, on_sample)
        assert handles is not None
        start_s = time.monotonic()
        # 10 s of streaming, and on a loaded machine (the real-time clock falls behind) as long
        # as it takes for 1 s of PLC time: the count of samples, not the wall time, is checked
        while time.monotonic() - start_s < STREAM_S or _count(samples, lock) < 1000:
            if time.monotonic() - start_s > STREAM_LIMIT_S:
                break
            time.sleep(0.1)
        plc.del_device_notification(*handles)
        wall_s = time.monotonic() - start_s
        time.sleep(0.1)
        stats = served.inject("stats")
    finally:
        plc.close()
    with lock:
        got = list(samples)
    counters = [value for _, value in got]
    gaps = [b - a for a, b in itertools.pairwise(counters) if b - a != 1]
    assert gaps == [], f"lost samples: {gaps[:10]}"
    # The target's own time stamps: one per cycle, exactly 1 ms of PLC time apart; PLC time
    # never runs ahead of the wall clock (a loaded machine may make it fall behind: the clock
    # gives up cycles it is far late for, which are never lost samples, just not run).
    stamps = [t for t, _ in got]
    assert all(b - a == CYCLE_100NS for a, b in itertools.pairwise(stamps))
    assert len(counters) >= 1000, stats  # 1 s of PLC time
    plc_span_s = (stamps[-1] - stamps[0]) * 100e-9
    assert plc_span_s <= wall_s + 0.5, stats


def test_stdout_carries_only_the_listening_line(served: Served) -> None:
    system = pyads.Connection(served.net_id, 10000, f"{served.host}:{served.port}")
    system.open()
    try:
        # State changes are logged: the log must go to stderr, never to stdout.
        system.write_control(16, 0, 0, pyads.PLCTYPE_INT)
        system.write_control(2, 0, 0, pyads.PLCTYPE_INT)
        # The restart reloads the project: INIT (3) until it is loaded, then RUN (5).
        deadline = time.monotonic() + START_TIMEOUT_S
        while system.read_state()[0] != 5 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert system.read_state()[0] == 5
        assert '"reloads": 1' in served.inject("stats")
    finally:
        system.close()
    served.proc.terminate()
    rest, _ = served.proc.communicate(timeout=10)
    assert rest == ""


def test_the_composed_cell_with_plant_faults(served_cell: Served) -> None:
    plc = served_cell.connection()
    try:
        names = {s.name for s in plc.get_all_symbols()}
        assert {"GVL_Ads.stStatus", "GVL_Ads.stCommand", "GVL_IO.stFtIn"} <= names
        cycles = plc.read_by_name("GVL_Ads.stStatus.nCycleCount", pyads.PLCTYPE_UDINT)
        time.sleep(0.2)
        assert plc.read_by_name("GVL_Ads.stStatus.nCycleCount", pyads.PLCTYPE_UDINT) > cycles
        assert plc.read_by_name("GVL_IO.bEStopOk", pyads.PLCTYPE_BOOL) is True
        served_cell.inject("estop")
        time.sleep(0.05)
        assert plc.read_by_name("GVL_IO.bEStopOk", pyads.PLCTYPE_BOOL) is False
        served_cell.inject("clear-faults")
        time.sleep(0.05)
        assert plc.read_by_name("GVL_IO.bEStopOk", pyads.PLCTYPE_BOOL) is True
        served_cell.inject("shift-surface", "1.5")
        sample_counter = "GVL_IO.stFtIn.nSampleCounter"
        counter = plc.read_by_name(sample_counter, pyads.PLCTYPE_UDINT)
        time.sleep(0.05)
        assert plc.read_by_name(sample_counter, pyads.PLCTYPE_UDINT) != counter
        served_cell.inject("freeze-sensor")
        counter = plc.read_by_name("GVL_IO.stFtIn.nSampleCounter", pyads.PLCTYPE_UDINT)
        time.sleep(0.05)
        assert plc.read_by_name("GVL_IO.stFtIn.nSampleCounter", pyads.PLCTYPE_UDINT) == counter
    finally:
        plc.close()


def test_restart_reloads_the_program_but_keeps_the_machine(served_cell: Served) -> None:
    plc = served_cell.connection()
    system = pyads.Connection(served_cell.net_id, 10000, f"{served_cell.host}:{served_cell.port}")
    system.open()
    try:
        time.sleep(0.5)
        cycles = plc.read_by_name("GVL_Ads.stStatus.nCycleCount", pyads.PLCTYPE_UDINT)
        sensor = plc.read_by_name("GVL_IO.stFtIn.nSampleCounter", pyads.PLCTYPE_UDINT)
        assert cycles > 200
        system.write_control(16, 0, 0, pyads.PLCTYPE_INT)
        system.write_control(2, 0, 0, pyads.PLCTYPE_INT)
        deadline = time.monotonic() + START_TIMEOUT_S
        while system.read_state()[0] != 5 and time.monotonic() < deadline:
            time.sleep(0.05)
        # A fresh PLC (its cycle count starts again) on the same plant (the sensor kept counting).
        assert plc.read_by_name("GVL_Ads.stStatus.nCycleCount", pyads.PLCTYPE_UDINT) < cycles
        assert plc.read_by_name("GVL_IO.stFtIn.nSampleCounter", pyads.PLCTYPE_UDINT) > sensor
    finally:
        system.close()
        plc.close()
