"""The PLC clock: speed parsing, stepped advance, pacing, overruns and resynchronisation, and the
gate where ADS threads wait for an overdue cycle."""

from __future__ import annotations

import itertools
import math
import os
import threading
from collections.abc import Callable
from typing import Any

import pytest

from fakes.ads.clock import (
    GATE_SLACK_PERIODS,
    MAX_MODE_YIELD_NS,
    NEVER_NS,
    OVERRUN_LOG,
    CycleClock,
    CycleGate,
    parse_speed,
)


def test_parse_speed() -> None:
    assert parse_speed("realtime") == 1.0
    assert parse_speed("max") == math.inf
    assert parse_speed("stepped") is None
    assert parse_speed("10") == 10.0
    assert parse_speed("2.5x") == 2.5
    for bad in ("0", "-3", "fast"):
        with pytest.raises(ValueError):
            parse_speed(bad)


def test_stepped_clock_runs_only_when_advanced() -> None:
    calls: list[int] = []
    clock = CycleClock(lambda: calls.append(1), threading.RLock(), speed=None)
    clock.start()
    assert clock._thread is None  # no thread in stepped mode: nothing runs by itself
    assert calls == []
    clock.advance(7)
    assert len(calls) == 7 and clock.stats.cycles == 7
    clock.stop()


def test_accelerated_clock_keeps_its_rate() -> None:
    # x4: cycle k starts at k * 0.25 ms of (simulated) time, so cycle 200 starts at 49.75 ms.
    clock, sim = _run_simulated({}, cycles=200, speed=4.0)
    assert clock.stats.cycles == 200
    assert clock.stats.overruns == 0
    assert 49_750_000 <= sim.now_ns <= 50_000_000


class SimulatedTime:
    """A monotonic clock that only moves when the clock sleeps or a cycle takes time."""

    def __init__(self) -> None:
        self.now_ns = 0
        self.sleeps_at_ns: list[int] = []

    def monotonic_ns(self) -> int:
        return self.now_ns

    def sleep(self, seconds: float) -> None:
        self.sleeps_at_ns.append(self.now_ns)
        self.now_ns += max(int(seconds * 1e9), 10_000)  # a sleep(0) still takes a moment


def _run_simulated(
    durations_ms: dict[int, float], cycles: int, speed: float = 1.0, **kwargs: int
) -> tuple[CycleClock, SimulatedTime]:
    sim = SimulatedTime()

    def step(n: int) -> None:
        sim.now_ns += int(durations_ms.get(n, 0.0) * 1e6)

    return run_cycles(step, cycles, sim, speed, **kwargs), sim


def run_cycles(
    step: Callable[[int], None], cycles: int, sim: Any, speed: float = 1.0, **kwargs: Any
) -> CycleClock:
    """A clock thread on ``sim``'s time whose cycle ``n`` calls ``step(n)``, stopped after
    ``cycles`` cycles."""
    count = 0

    def cycle() -> None:
        nonlocal count
        step(count)
        count += 1
        if count == cycles:
            clock.stop()

    clock = CycleClock(
        cycle, threading.RLock(), speed=speed, monotonic_ns=sim.monotonic_ns, sleep=sim.sleep,
        **kwargs,
    )  # fmt: skip
    clock.start()
    assert clock._thread is not None
    clock._thread.join(10.0)
    return clock


def test_slow_cycles_count_overruns_and_catch_up() -> None:
    # Cycles 10..14 take 4 ms each in a 1 ms task: 15 ms behind after them.
    clock, sim = _run_simulated({k: 4.0 for k in range(10, 15)}, cycles=100)
    assert clock.stats.cycles == 100
    assert clock.stats.overruns >= 5
    assert clock.stats.skipped_resyncs == 0
    assert clock.stats.max_lateness_ns >= 12_000_000
    # Caught up: cycle 100 ends on schedule (about 100 ms), not 15 ms late.
    assert 99_000_000 <= sim.now_ns <= 100_500_000


def test_falling_far_behind_resynchronises() -> None:
    # One 50 ms cycle, beyond max_catch_up_cycles=10: the late cycles are given up, not replayed.
    clock, sim = _run_simulated({5: 50.0}, cycles=100, max_catch_up_cycles=10)
    assert clock.stats.skipped_resyncs == 1
    assert sim.now_ns >= 140_000_000  # 6 ms + 50 ms + the remaining 94 cycles from a new start


def test_max_speed_yields_the_lock() -> None:
    # Cycles of 0.1 ms back to back: the clock hands the interpreter (and the lock) to waiting
    # ADS threads at least every MAX_MODE_YIELD_NS of its time.
    clock, sim = _run_simulated({k: 0.1 for k in range(2000)}, cycles=2000, speed=math.inf)
    assert clock.stats.cycles == 2000
    gaps = [b - a for a, b in itertools.pairwise(sim.sleeps_at_ns)]
    assert len(sim.sleeps_at_ns) > 100
    assert max(gaps) <= MAX_MODE_YIELD_NS + 100_000 + 10_000


def _os_grants_realtime() -> bool:
    """Whether this process may give a thread SCHED_FIFO (probed on a throwaway thread)."""
    granted: list[bool] = []

    def probe() -> None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        except (OSError, AttributeError):
            granted.append(False)
        else:
            granted.append(True)

    thread = threading.Thread(target=probe)
    thread.start()
    thread.join()
    return granted[0]


def test_a_paced_real_time_clock_asks_for_the_realtime_policy() -> None:
    seen: list[int] = []
    sim = SimulatedTime()

    def cycle() -> None:
        seen.append(os.sched_getscheduler(0))
        clock.stop()

    clock = CycleClock(cycle, threading.RLock(), monotonic_ns=sim.monotonic_ns, sleep=sim.sleep)
    clock.start()
    assert clock._thread is not None
    clock._thread.join(10.0)
    granted = _os_grants_realtime()
    assert clock.realtime is granted
    assert seen == [os.SCHED_FIFO if granted else os.SCHED_OTHER]


@pytest.mark.parametrize("speed", [math.inf, 60.0])
def test_back_to_back_cycles_never_run_with_the_realtime_policy(speed: float) -> None:
    clock, _ = _run_simulated({}, cycles=50, speed=speed)
    assert clock.realtime is False


def test_a_clock_that_resynchronises_gives_up_the_realtime_policy() -> None:
    policies: list[int] = []
    sim = SimulatedTime()
    count = {"n": 0}

    def cycle() -> None:
        policies.append(os.sched_getscheduler(0))
        sim.now_ns += 50_000_000 if count["n"] == 5 else 0  # one 50 ms cycle: a resync
        count["n"] += 1
        if count["n"] == 20:
            clock.stop()

    clock = CycleClock(
        cycle, threading.RLock(), max_catch_up_cycles=10, monotonic_ns=sim.monotonic_ns,
        sleep=sim.sleep,
    )  # fmt: skip
    clock.start()
    assert clock._thread is not None
    clock._thread.join(10.0)
    assert clock.stats.skipped_resyncs == 1
    assert clock.realtime is False
    assert policies[-1] == os.SCHED_OTHER
    assert policies[0] == (os.SCHED_FIFO if _os_grants_realtime() else os.SCHED_OTHER)


def test_a_paced_clock_publishes_when_each_cycle_is_overdue() -> None:
    # x2: cycle k starts at k * 0.5 ms; it is overdue a quarter period (0.125 ms) later.
    sim = SimulatedTime()
    seen: list[int] = []

    def cycle() -> None:
        seen.append(clock.gate.due_ns)
        if len(seen) == 5:
            clock.stop()

    clock = CycleClock(
        cycle, threading.RLock(), speed=2.0, monotonic_ns=sim.monotonic_ns, sleep=sim.sleep
    )
    assert clock.gate.due_ns == NEVER_NS
    clock.start()
    assert clock._thread is not None
    clock._thread.join(10.0)
    slack_ns = int(GATE_SLACK_PERIODS * 500_000)
    assert seen == [k * 500_000 + slack_ns for k in range(5)]
    assert clock.gate.cycles == 5
    assert clock.gate.due_ns == NEVER_NS  # a stopped clock lets every request through


@pytest.mark.parametrize("speed", [None, math.inf])
def test_clocks_that_do_not_pace_never_hold_requests(speed: float | None) -> None:
    if speed is None:
        clock = CycleClock(lambda: None, threading.RLock(), speed=None)
        clock.advance(3)
    else:
        clock, _ = _run_simulated({}, cycles=20, speed=speed)
    assert clock.gate.due_ns == NEVER_NS
    clock.gate.wait()
    assert clock.gate.waits == 0


def _waiting(gate: CycleGate) -> threading.Thread:
    """A thread blocked in ``gate.wait`` (returned once it is inside the wait)."""
    thread = threading.Thread(target=gate.wait, kwargs={"timeout_s": 30.0}, daemon=True)
    thread.start()
    for _ in range(10_000):
        with gate._cond:
            if gate._cond._waiters:  # type: ignore[attr-defined]
                return thread
        thread.join(0.001)
    pytest.fail("the request did not wait for the overdue cycle")


def test_an_overdue_cycle_holds_requests_until_it_ran() -> None:
    sim = SimulatedTime()
    gate = CycleGate(sim.monotonic_ns)
    gate.ran(1_000)  # the next cycle is overdue at t = 1 us
    gate.wait()  # t = 0: not yet
    assert gate.waits == 0
    sim.now_ns = 1_000
    thread = _waiting(gate)
    assert thread.is_alive() and gate.waits == 1
    gate.ran(2_000)  # the cycle ran (the next is overdue too: still one cycle per request)
    thread.join(10.0)
    assert not thread.is_alive()
    sim.now_ns = 5_000  # the clock is behind: each request waits for one cycle, not for all
    thread = _waiting(gate)
    gate.ran(3_000)
    thread.join(10.0)
    assert not thread.is_alive() and gate.waits == 2


def test_a_request_waits_at_most_its_timeout_whatever_the_clock_does() -> None:
    gate = CycleGate(lambda: 10)
    gate.due_ns = 0  # overdue, and no clock will ever run the cycle
    thread = threading.Thread(target=gate.wait, kwargs={"timeout_s": 0.01})
    thread.start()
    thread.join(30.0)
    assert not thread.is_alive() and gate.waits == 1
    gate.open()
    gate.wait()
    assert gate.waits == 1


def test_advance_runs_one_cycle_by_default() -> None:
    calls: list[int] = []
    clock = CycleClock(lambda: calls.append(1), threading.RLock(), speed=None)
    clock.advance()
    assert calls == [1] and clock.stats.cycles == 1


class ExactTime:
    """Simulated time in which a sleep lasts exactly what was asked (no floor)."""

    def __init__(self) -> None:
        self.now_ns = 0
        self.sleeps = 0

    def monotonic_ns(self) -> int:
        return self.now_ns

    def sleep(self, seconds: float) -> None:
        self.sleeps += 1
        self.now_ns += round(seconds * 1e9)


def _run_exact(
    cycle_ns: int,
    cycles: int,
    speed: float = 1.0,
    slow_ns: dict[int, int] | None = None,
    **kwargs: int,
) -> tuple[CycleClock, ExactTime, list[int]]:
    """Cycles of ``cycle_ns`` (cycle k of ``slow_ns[k]``) on exact simulated time."""
    sim, starts, slow = ExactTime(), [], slow_ns or {}

    def step(n: int) -> None:
        starts.append(sim.now_ns)
        sim.now_ns += slow.get(n, cycle_ns)

    return run_cycles(step, cycles, sim, speed, **kwargs), sim, starts


def test_a_cycle_that_takes_its_whole_period_is_on_time() -> None:
    # 1 ms cycles in a 1 ms task: each next cycle is due the moment the last one ends.
    clock, sim, starts = _run_exact(1_000_000, cycles=50, speed=1.0)
    assert starts == [k * 1_000_000 for k in range(50)]
    assert sim.sleeps == 0  # never early, so never asleep
    assert (clock.stats.overruns, clock.stats.max_lateness_ns, clock.stats.skipped_resyncs) == (
        0, 0, 0,
    )  # fmt: skip


def test_a_period_under_a_nanosecond_is_one_nanosecond() -> None:
    # x10^7: 0.1 ns of wall time per 1 ms cycle, which rounds to 0; the schedule still advances.
    _, _, starts = _run_exact(0, cycles=20, speed=1e7)
    assert starts == list(range(20))


def test_max_speed_yields_only_after_half_a_millisecond() -> None:
    # Cycles of 0.125 ms back to back: 0.5 ms after the last yield is not yet "more than" it, so
    # the first yield comes after the fifth cycle, and a yield every five cycles after that.
    _, sim = _run_simulated({k: 0.125 for k in range(2000)}, cycles=2000, speed=math.inf)
    assert sim.sleeps_at_ns[:3] == [625_000, 1_260_000, 1_895_000]  # a sleep(0) takes 10 us
    assert len(sim.sleeps_at_ns) == 2000 // 5


def test_overruns_and_lateness_counted_exactly() -> None:
    # Cycle 0 takes 2.5 ms of a 1 ms task: it ends after cycle 1's start (an overrun), cycle 1
    # runs at once, 1.5 ms late, and ends after cycle 2's start (a second overrun); cycle 2
    # runs 0.5 ms late and ends before cycle 3's start, which is on schedule again.
    clock, _, starts = _run_exact(0, cycles=6, slow_ns={0: 2_500_000})
    assert starts == [0, 2_500_000, 2_500_000, 3_000_000, 4_000_000, 5_000_000]
    assert (clock.stats.overruns, clock.stats.max_lateness_ns) == (2, 1_500_000)
    assert clock.stats.skipped_resyncs == 0
    # (due, began, ended) of each, as ``inject overruns`` shows them.
    assert list(clock.overrun_log) == [(0, 0, 2_500_000), (1_000_000, 2_500_000, 2_500_000)]


def test_the_overrun_log_keeps_the_latest() -> None:
    # Every cycle of 1.5 ms in a 1 ms task is late; the log holds the last OVERRUN_LOG of them.
    clock, _, _ = _run_exact(1_500_000, cycles=OVERRUN_LOG + 40, max_catch_up_cycles=10**6)
    assert clock.stats.overruns == OVERRUN_LOG + 40
    log = list(clock.overrun_log)
    assert len(log) == OVERRUN_LOG
    last = OVERRUN_LOG + 39
    assert log[-1] == (last * 1_000_000, last * 1_500_000, (last + 1) * 1_500_000)
    assert log[0][0] == 40 * 1_000_000


def test_resynchronisation_starts_at_its_bound_exactly() -> None:
    # max_catch_up_cycles = 10 at 1 ms: 10 ms late is caught up, later than that is not.
    clock, _, starts = _run_exact(0, cycles=13, slow_ns={0: 11_000_000}, max_catch_up_cycles=10)
    assert clock.stats.skipped_resyncs == 0 and clock.stats.max_lateness_ns == 10_000_000
    assert starts[:3] == [0, 11_000_000, 11_000_000]  # cycle 1, due at 1 ms, runs 10 ms late
    clock, _, starts = _run_exact(0, cycles=4, slow_ns={0: 11_000_001}, max_catch_up_cycles=10)
    assert clock.stats.skipped_resyncs == 1
    # A new schedule from the late cycle: it runs now, the next one period later.
    assert starts == [0, 11_000_001, 12_000_001, 13_000_001]


def test_every_resync_is_counted() -> None:
    slow = {0: 20_000_000, 3: 20_000_000}  # two cycles of 20 ms with 10 cycles of catch-up
    clock, _, _ = _run_exact(0, cycles=8, slow_ns=slow, max_catch_up_cycles=10)
    assert clock.stats.skipped_resyncs == 2


@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
def test_a_crashed_cycle_is_kept_for_the_service_and_opens_the_gate() -> None:
    failure = RuntimeError("cycle failed")

    def cycle() -> None:
        raise failure

    sim = ExactTime()
    clock = CycleClock(cycle, threading.RLock(), monotonic_ns=sim.monotonic_ns, sleep=sim.sleep)
    clock.start()
    assert clock._thread is not None
    clock._thread.join(10.0)
    assert clock.error is failure
    assert clock.gate.due_ns == NEVER_NS
