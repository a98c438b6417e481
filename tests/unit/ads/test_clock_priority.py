"""The PLC clock thread: its priority requests, observed through patched ``os`` calls, and its
defaults and life cycle (start, stop, start again).

The arguments are the Linux ones (sched(7), setpriority(2)): SCHED_FIFO at level 2 for a paced
clock, back to SCHED_OTHER (level 0) when it resynchronises, else 10 nice steps above the
process, never below the nice floor of -20; an ADS thread's request boost at level 1, below the
clock, within its budget. Nothing here changes a real priority.
"""

from __future__ import annotations

import math
import os
import threading
from typing import Any

import pytest

from fakes.ads import clock as clock_module
from fakes.ads import priority
from fakes.ads.clock import CycleClock
from tests.unit.ads.test_clock import SimulatedTime, run_cycles


class FakeOs:
    """Records the priority calls; ``refuse`` names the calls that raise PermissionError."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch, nice: int = 0) -> None:
        self.calls: list[tuple[Any, ...]] = []
        self.nice = nice
        self.refuse: set[str] = set()
        monkeypatch.setattr(os, "setpriority", self.setpriority)
        monkeypatch.setattr(os, "getpriority", self.getpriority)
        monkeypatch.setattr(os, "sched_setscheduler", self.sched_setscheduler)

    def _check(self, name: str) -> None:
        if name in self.refuse:
            raise PermissionError(1, "Operation not permitted")

    def getpriority(self, which: int, who: int) -> int:
        self.calls.append(("getpriority", which, who))
        return self.nice

    def setpriority(self, which: int, who: int, value: int) -> None:
        self.calls.append(("setpriority", which, who, value))
        self._check("setpriority")

    def sched_setscheduler(self, who: int, policy: int, param: os.sched_param) -> None:
        self.calls.append(("sched_setscheduler", who, policy, param.sched_priority))
        self._check("sched_setscheduler")


def test_raise_nice_is_relative_to_the_process(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeOs(monkeypatch, nice=5)  # a cell started under `nice -n 5`
    tid = threading.get_native_id()
    priority.raise_nice(10)
    assert fake.calls == [
        ("getpriority", os.PRIO_PROCESS, tid), ("setpriority", os.PRIO_PROCESS, tid, -5),
    ]  # fmt: skip
    fake.calls.clear()
    fake.nice = -15
    priority.raise_nice(10)
    assert fake.calls[-1] == ("setpriority", os.PRIO_PROCESS, tid, -20)  # the floor
    fake.nice = -10
    priority.raise_nice(10)
    assert fake.calls[-1] == ("setpriority", os.PRIO_PROCESS, tid, -20)
    fake.nice = 0
    priority.raise_nice(3)
    assert fake.calls[-1] == ("setpriority", os.PRIO_PROCESS, tid, -3)


def test_a_refused_nice_leaves_the_thread_as_it_is(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeOs(monkeypatch)
    fake.refuse.add("setpriority")
    priority.raise_nice(10)  # no exception: the clock still works
    assert [c[0] for c in fake.calls] == ["getpriority", "setpriority"]


def test_without_setpriority_nothing_is_asked(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeOs(monkeypatch)
    monkeypatch.delattr(os, "setpriority")
    priority.raise_nice(10)
    assert fake.calls == []


def test_a_realtime_request_asks_for_fifo_level_2(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeOs(monkeypatch)
    tid = threading.get_native_id()
    assert priority.raise_thread_priority(True) is True
    assert fake.calls == [("sched_setscheduler", tid, os.SCHED_FIFO, 2)]  # and no nice steps


def test_a_refused_realtime_policy_falls_back_to_nice(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeOs(monkeypatch)
    fake.refuse.add("sched_setscheduler")
    tid = threading.get_native_id()
    assert priority.raise_thread_priority(True) is False
    assert fake.calls == [
        ("sched_setscheduler", tid, os.SCHED_FIFO, 2),
        ("getpriority", os.PRIO_PROCESS, tid),
        ("setpriority", os.PRIO_PROCESS, tid, -10),
    ]


def test_without_realtime_only_nice_is_asked(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeOs(monkeypatch)
    assert priority.raise_thread_priority(False) is False
    assert [c[0] for c in fake.calls] == ["getpriority", "setpriority"]
    fake.calls.clear()
    monkeypatch.delattr(os, "sched_setscheduler")  # an OS without the real-time policy
    assert priority.raise_thread_priority(True) is False
    assert [c[0] for c in fake.calls] == ["getpriority", "setpriority"]


def test_dropping_realtime_returns_to_the_ordinary_policy(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeOs(monkeypatch)
    tid = threading.get_native_id()
    priority.drop_realtime()
    assert fake.calls == [
        ("sched_setscheduler", tid, os.SCHED_OTHER, 0),
        ("getpriority", os.PRIO_PROCESS, tid),
        ("setpriority", os.PRIO_PROCESS, tid, -10),
    ]
    fake.calls.clear()
    fake.refuse.add("sched_setscheduler")
    priority.drop_realtime()  # refused: still the nice steps, and no exception
    assert [c[0] for c in fake.calls] == ["sched_setscheduler", "getpriority", "setpriority"]


def _run(speed: float, cycles: int, slow_cycle: int = -1, **kwargs: Any) -> CycleClock:
    """A clock thread on simulated time; cycle ``slow_cycle`` takes 50 ms."""
    sim = SimulatedTime()

    def step(n: int) -> None:
        if n == slow_cycle:
            sim.now_ns += 50_000_000

    clock = run_cycles(step, cycles, sim, speed, **kwargs)
    assert clock._thread is not None
    assert not clock._thread.is_alive() and clock.error is None
    return clock


def _policies(fake: FakeOs) -> list[int]:
    return [c[2] for c in fake.calls if c[0] == "sched_setscheduler"]


@pytest.mark.parametrize(
    ("speed", "asked"),
    [
        (1.0, True),  # the cell's 1 ms period
        (2.0, True),  # 0.5 ms of wall time: the shortest period paced with the policy
        (2.001, False),  # shorter: back to back in effect
        (0.5, True),  # slow motion
        (math.inf, False),  # max speed never sleeps
    ],
)
def test_which_clocks_ask_for_the_realtime_policy(
    monkeypatch: pytest.MonkeyPatch, speed: float, asked: bool
) -> None:
    fake = FakeOs(monkeypatch)
    clock = _run(speed, cycles=5)
    assert _policies(fake) == ([os.SCHED_FIFO] if asked else [])
    assert clock.realtime is asked
    if not asked:  # the nice steps instead
        assert [c[0] for c in fake.calls] == ["getpriority", "setpriority"]


def test_a_resync_drops_the_policy_once(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeOs(monkeypatch)
    clock = _run(1.0, cycles=40, slow_cycle=5, max_catch_up_cycles=10)
    assert clock.stats.skipped_resyncs == 1
    assert _policies(fake) == [os.SCHED_FIFO, os.SCHED_OTHER]
    assert clock.realtime is False
    # Without the policy granted, a resync has nothing to drop.
    fake.calls.clear()
    fake.refuse.add("sched_setscheduler")
    clock = _run(1.0, cycles=40, slow_cycle=5, max_catch_up_cycles=10)
    assert clock.stats.skipped_resyncs == 1
    assert _policies(fake) == [os.SCHED_FIFO]


def test_defaults() -> None:
    clock = CycleClock(lambda: None, threading.RLock())
    assert (clock.speed, clock.period_ns, clock.realtime) == (1.0, 1_000_000, False)
    stepped = CycleClock(lambda: None, threading.RLock(), speed=None)
    assert stepped.stepped and stepped.realtime is False
    gate = clock_module.CycleGate()
    assert CycleClock(lambda: None, threading.RLock(), gate=gate).gate is gate  # shared with ADS


def test_200_cycles_of_catch_up_by_default(monkeypatch: pytest.MonkeyPatch) -> None:
    FakeOs(monkeypatch)
    # One cycle 200 ms late is caught up (200 cycles back to back); a nanosecond more is not.
    caught_up = _run_exact_slow(201_000_000)
    assert caught_up.stats.skipped_resyncs == 0
    assert _run_exact_slow(201_000_001).stats.skipped_resyncs == 1


def _run_exact_slow(first_cycle_ns: int) -> CycleClock:
    now = {"ns": 0}
    count = {"n": 0}

    def sleep(seconds: float) -> None:
        now["ns"] += round(seconds * 1e9)

    def cycle() -> None:
        if count["n"] == 0:
            now["ns"] += first_cycle_ns
        count["n"] += 1
        if count["n"] == 3:
            clock.stop()

    clock = CycleClock(cycle, threading.RLock(), monotonic_ns=lambda: now["ns"], sleep=sleep)
    clock.start()
    assert clock._thread is not None
    clock._thread.join(10.0)
    return clock


def test_the_thread_is_a_named_daemon_and_can_start_again(monkeypatch: pytest.MonkeyPatch) -> None:
    FakeOs(monkeypatch)
    sim = SimulatedTime()
    ran = threading.Event()

    def cycle() -> None:
        ran.set()

    clock = CycleClock(cycle, threading.RLock(), monotonic_ns=sim.monotonic_ns, sleep=sim.sleep)
    for _ in range(2):  # stopped, it starts again
        ran.clear()
        clock.start()
        thread = clock._thread
        assert thread is not None
        assert (thread.name, thread.daemon) == ("plc-clock", True)  # never keeps a process up
        clock.start()  # already running: the same thread
        assert clock._thread is thread
        assert ran.wait(10.0)
        clock.stop()
        assert clock._thread is None and not thread.is_alive()


def test_stop_waits_five_seconds_at_most() -> None:
    timeouts: list[float | None] = []

    class Thread:
        def join(self, timeout: float | None = None) -> None:
            timeouts.append(timeout)

    clock = CycleClock(lambda: None, threading.RLock())
    clock._thread = Thread()  # type: ignore[assignment]
    clock.stop()  # a hung cycle does not hang the service's shutdown
    assert timeouts == [5.0] and clock._thread is None


@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
def test_a_zero_speed_is_reported_as_a_crashed_task(monkeypatch: pytest.MonkeyPatch) -> None:
    # parse_speed refuses 0; a clock made with it directly cannot pace, and says so through
    # ``error`` (what the service checks) instead of a thread that died unnoticed.
    FakeOs(monkeypatch)
    clock = CycleClock(lambda: None, threading.RLock(), speed=0.0)
    clock.start()
    assert clock._thread is not None
    clock._thread.join(10.0)
    assert isinstance(clock.error, ZeroDivisionError)
    assert clock.realtime is False


def test_a_request_waits_five_milliseconds_at_most_by_default() -> None:
    # The bound is observed as the timeout handed to the condition (no wall clock involved).
    timeouts: list[float | None] = []

    class Condition:
        def __enter__(self) -> None:
            return None

        def __exit__(self, *_: object) -> None:
            return None

        def wait_for(self, predicate: Any, timeout: float | None = None) -> bool:
            timeouts.append(timeout)
            return True

    gate = clock_module.CycleGate(lambda: 10)
    gate.due_ns = 0  # overdue
    gate._cond = Condition()  # type: ignore[assignment]
    gate.wait()
    assert timeouts == [0.005] and gate.waits == 1


class Ticks:
    """A monotonic clock the test moves by hand (ns)."""

    def __init__(self) -> None:
        self.now_ns = 10**12

    def __call__(self) -> int:
        return self.now_ns


def test_a_request_boost_runs_below_the_clock_until_dropped(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    fake = FakeOs(monkeypatch)
    boost = priority.RequestBoost(Ticks())
    with boost:
        assert fake.calls == [("sched_setscheduler", 0, os.SCHED_FIFO, 1)]  # the calling thread
    with boost:  # still boosted: nothing asked again
        pass
    assert len(fake.calls) == 1 and boost.boosted
    boost.drop()
    assert fake.calls[1:] == [("sched_setscheduler", 0, os.SCHED_OTHER, 0)]
    boost.drop()  # once only
    assert len(fake.calls) == 2
    assert priority.BOOST_PRIORITY < priority.REALTIME_PRIORITY


def test_a_boost_handed_over_is_not_dropped_here(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeOs(monkeypatch)
    boost = priority.RequestBoost(Ticks())
    assert boost.hand_over() is False
    with boost:
        pass
    assert boost.hand_over() is True  # the native pump drops it, without the interpreter lock
    boost.drop()
    assert fake.calls == [("sched_setscheduler", 0, os.SCHED_FIFO, 1)]
    with boost:  # asked again after the hand-over
        pass
    assert len(fake.calls) == 2


def test_the_boost_keeps_to_its_budget_per_second(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeOs(monkeypatch)
    ticks = Ticks()
    boost = priority.RequestBoost(ticks)
    budget_ns = priority.BOOST_BUDGET_NS
    for _ in range(4):  # 4 requests of a quarter of the budget each use it up
        with boost:
            ticks.now_ns += budget_ns // 4
        boost.drop()
    assert boost.used_ns == budget_ns
    fake.calls.clear()
    with boost:  # over budget: served at the thread's own level
        ticks.now_ns += 1000
    boost.drop()
    assert fake.calls == []
    ticks.now_ns += 1_000_000_000  # a new second: boosted again
    with boost:
        pass
    boost.drop()
    assert fake.calls == [
        ("sched_setscheduler", 0, os.SCHED_FIFO, 1), ("sched_setscheduler", 0, os.SCHED_OTHER, 0),
    ]  # fmt: skip


def test_a_refused_boost_is_not_asked_again(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeOs(monkeypatch)
    fake.refuse.add("sched_setscheduler")
    boost = priority.RequestBoost(Ticks())
    with boost:
        pass
    with boost:
        pass
    boost.drop()
    assert fake.calls == [("sched_setscheduler", 0, os.SCHED_FIFO, 1)]
    assert boost.allowed is False and boost.boosted is False


def test_a_dropped_boost_has_nothing_to_hand_over(monkeypatch: pytest.MonkeyPatch) -> None:
    FakeOs(monkeypatch)
    boost = priority.RequestBoost(Ticks())
    with boost:
        pass
    boost.drop()
    assert boost.hand_over() is False  # the pump must not drop it a second time


def test_a_refused_drop_leaves_the_thread_serving(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[int] = []

    def sched_setscheduler(who: int, policy: int, param: os.sched_param) -> None:
        calls.append(policy)
        if policy == os.SCHED_OTHER:  # e.g. a container that lets a thread up, not back down
            raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", sched_setscheduler)
    boost = priority.RequestBoost(Ticks())
    with boost:
        pass
    boost.drop()  # no exception: the request is still answered
    assert calls == [os.SCHED_FIFO, os.SCHED_OTHER] and boost.boosted is False


def test_the_budget_second_starts_at_the_first_boost_and_lasts_1_s(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    fake = FakeOs(monkeypatch)
    ticks = Ticks()
    ticks.now_ns = 0  # a monotonic clock that starts with the thread
    boost = priority.RequestBoost(ticks)
    budget_ns = priority.BOOST_BUDGET_NS
    assert budget_ns == 100_000_000  # 100 ms of every second (the module docstring)
    for _ in range(4):
        with boost:
            ticks.now_ns += budget_ns // 4
        boost.drop()
    assert boost.used_ns == budget_ns  # counted from nothing
    fake.calls.clear()
    ticks.now_ns = 1_000_000_000 - 1  # the last nanosecond of that second: over budget still
    with boost:
        pass
    assert fake.calls == []
    ticks.now_ns = 1_000_000_000  # the next second: a new budget
    with boost:
        ticks.now_ns += 1000
    assert fake.calls == [("sched_setscheduler", 0, os.SCHED_FIFO, 1)]
    assert boost.used_ns == 1000


def test_the_budget_second_counts_from_a_late_first_boost(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeOs(monkeypatch)
    ticks = Ticks()  # 1000 s after boot
    start_ns = ticks.now_ns
    boost = priority.RequestBoost(ticks)
    with boost:
        ticks.now_ns += priority.BOOST_BUDGET_NS  # one long request uses it all
    boost.drop()
    fake.calls.clear()
    ticks.now_ns = start_ns + 1_000_000_000 - 1
    with boost:
        pass
    assert fake.calls == []
    ticks.now_ns = start_ns + 1_000_000_000
    with boost:
        pass
    assert fake.calls == [("sched_setscheduler", 0, os.SCHED_FIFO, 1)]
