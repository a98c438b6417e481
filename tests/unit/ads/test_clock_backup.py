"""The PLC clock's backup thread (``CycleClock(backup=True)``): on another core, it runs the
cycles the task thread has not begun ``BACKUP_OFFSET_PERIODS`` after their time, one thread at
a time and in order. Real time, bounded: each clock runs a few hundred milliseconds. The task
thread is held off by a sleep that oversleeps (as on a virtual core the host holds off)."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable

import pytest

from fakes.ads import priority
from fakes.ads.clock import CycleClock
from fakes.ads.native import Watch, new_watch

needs_two_cores = pytest.mark.skipif(
    len(os.sched_getaffinity(0)) < 2, reason="a backup thread needs a second core"
)


def _oversleeping_task_thread(extra_s: float) -> Callable[[float], None]:
    """A sleep that lasts ``extra_s`` longer in the clock's task thread only."""

    def sleep(seconds: float) -> None:
        late = extra_s if threading.current_thread().name == "plc-clock" else 0.0
        time.sleep(seconds + late)

    return sleep


class Cycles:
    """A cycle function that records which thread ran each cycle and any overlap."""

    def __init__(self) -> None:
        self.threads: list[str] = []
        self.overlaps = 0
        self._inside = False
        self.action: Callable[[], None] | None = None

    def __call__(self) -> None:
        if self._inside:
            self.overlaps += 1
        self._inside = True
        self.threads.append(threading.current_thread().name)
        time.sleep(0.0001)  # a little work, so that an overlap would show
        if self.action is not None:
            self.action()
        self._inside = False


def _run(clock: CycleClock, seconds: float) -> None:
    clock.start()
    time.sleep(seconds)
    clock.stop()
    assert clock._thread is None  # stopped within the join's bound
    assert clock.error is None  # (a stop that failed would be kept here)


def _cpu_ns(thread: threading.Thread) -> int:
    """The thread's time on a core so far (Linux schedstat)."""
    with open(f"/proc/{os.getpid()}/task/{thread.native_id}/schedstat") as f:
        return int(f.read().split()[0])


@needs_two_cores
def test_the_backup_runs_the_cycles_a_held_off_task_thread_misses() -> None:
    cycles = Cycles()
    clock = CycleClock(
        cycles, threading.RLock(), speed=1.0, sleep=_oversleeping_task_thread(0.004), backup=True
    )
    _run(clock, 0.4)
    ran = len(cycles.threads)
    # The task thread wakes 4 ms late every time: the backup, 0.3 ms after each cycle's time,
    # has run most of them; nothing ran twice at once and the schedule kept its rate.
    assert cycles.overlaps == 0
    assert clock.backup_cycles == cycles.threads.count("plc-clock-backup")
    assert clock.backup_cycles > ran // 2
    assert 250 <= ran <= 420 and clock.stats.cycles == ran


@needs_two_cores
def test_a_task_thread_on_time_leaves_the_backup_asleep() -> None:
    cycles = Cycles()
    clock = CycleClock(cycles, threading.RLock(), speed=1.0, backup=True)
    clock.start()
    time.sleep(0.05)
    backup = next(t for t in threading.enumerate() if t.name == "plc-clock-backup")
    cpu_ns = _cpu_ns(backup)
    time.sleep(0.4)
    # It wakes once a cycle, without the interpreter lock: about 30 us of a core each here
    # (3 % of it); a backup that spun would take the whole core (0.4 s).
    assert _cpu_ns(backup) - cpu_ns < 100_000_000
    clock.stop()
    assert clock.error is None
    names = {t.name for t in threading.enumerate()}
    assert "plc-clock-backup" not in names  # stopped with the clock
    # (a busy machine may hold the task thread off now and then: the backup ran those only)
    assert clock.backup_cycles < len(cycles.threads) // 4
    assert cycles.overlaps == 0


def test_without_backup_one_thread_runs_every_cycle() -> None:
    cycles = Cycles()
    clock = CycleClock(cycles, threading.RLock(), speed=1.0, sleep=_oversleeping_task_thread(0.002))
    _run(clock, 0.2)
    assert set(cycles.threads) == {"plc-clock"} and clock.backup_cycles == 0


@needs_two_cores
def test_a_stop_from_a_cycle_of_the_backup_ends_both_threads() -> None:
    cycles = Cycles()
    clock = CycleClock(
        cycles, threading.RLock(), speed=1.0, sleep=_oversleeping_task_thread(0.01), backup=True
    )

    took: list[float] = []

    def stop_from_backup() -> None:
        if threading.current_thread().name == "plc-clock-backup":
            start = time.monotonic()
            clock.stop()  # as a cycle may; it must not wait for the task thread (that waits)
            took.append(time.monotonic() - start)

    cycles.action = stop_from_backup
    clock.start()
    deadline = time.monotonic() + 5.0
    while clock.backup_cycles == 0 and time.monotonic() < deadline:
        time.sleep(0.005)
    clock.stop()
    assert clock._thread is None
    assert not any(t.name.startswith("plc-clock") for t in threading.enumerate())
    assert clock.backup_cycles == 1 and cycles.threads[-1] == "plc-clock-backup"
    assert len(took) == 1 and took[0] < 1.0


@needs_two_cores
@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
def test_an_exception_in_a_cycle_of_the_backup_stops_the_clock_and_is_kept() -> None:
    cycles = Cycles()
    clock = CycleClock(
        cycles, threading.RLock(), speed=1.0, sleep=_oversleeping_task_thread(0.01), backup=True
    )

    def fail_in_backup() -> None:
        if threading.current_thread().name == "plc-clock-backup":
            raise RuntimeError("PLC exception")

    cycles.action = fail_in_backup
    clock.start()
    deadline = time.monotonic() + 5.0
    while clock.error is None and time.monotonic() < deadline:
        time.sleep(0.005)
    assert isinstance(clock.error, RuntimeError)
    clock.stop()
    assert not any(t.name.startswith("plc-clock") for t in threading.enumerate())


@needs_two_cores
def test_a_resync_drops_the_realtime_policy_of_both_threads(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # A cycle of 30 ms in a 1 ms task that catches up at most 10 cycles: the next turn resyncs
    # and drops its thread's real-time policy; the other thread drops its own at its next turn.

    dropped: list[str] = []
    monkeypatch.setattr(priority, "raise_thread_priority", lambda realtime: realtime)
    monkeypatch.setattr(
        priority, "drop_realtime", lambda: dropped.append(threading.current_thread().name)
    )
    cycles = Cycles()
    cycles.action = lambda: time.sleep(0.03) if len(cycles.threads) == 20 else None
    clock = CycleClock(
        cycles, threading.RLock(), speed=1.0, max_catch_up_cycles=10, backup=True,
        sleep=_oversleeping_task_thread(0.0005),
    )  # fmt: skip
    _run(clock, 0.3)
    assert clock.stats.skipped_resyncs == 1 and clock.realtime is False
    assert sorted(dropped) == ["plc-clock", "plc-clock-backup"]


def _watch() -> Watch:
    watch = new_watch()
    assert watch is not None  # the extension is built (pip install -e .)
    return watch


def _wait_in_thread(
    watch: object, offset_ns: int, recheck_ns: int
) -> tuple[threading.Thread, list]:
    out: list[object] = []
    thread = threading.Thread(
        target=lambda: out.append(watch.wait(offset_ns, recheck_ns)),
        daemon=True,
    )
    thread.start()
    return thread, out


def test_the_watch_returns_for_a_cycle_not_begun_in_time() -> None:
    watch = _watch()
    now = time.monotonic_ns()
    watch.next(now + 20_000_000)
    start = time.monotonic()
    assert watch.wait(1_000_000, 1_000_000) is True
    assert time.monotonic() - start >= 0.02  # not before the cycle's time and the offset


def test_the_watch_waits_on_while_the_cycle_begun_runs_and_for_the_next() -> None:
    watch = _watch()
    now = time.monotonic_ns()
    watch.next(now)
    watch.begin(now)  # (begun, still running)
    thread, out = _wait_in_thread(watch, 0, 1_000_000)
    thread.join(0.1)
    assert thread.is_alive() and out == []
    # It ended; the next one, due in 50 ms, is not begun by then: the watch returns.
    watch.next(time.monotonic_ns() + 50_000_000)
    thread.join(5.0)
    assert out == [True]


def test_a_stop_ends_a_wait_soon_whatever_the_period() -> None:
    watch = _watch()
    watch.next(time.monotonic_ns() + 3_600 * 10**9)  # (in an hour)
    thread, out = _wait_in_thread(watch, 0, 1_000_000)
    thread.join(0.1)
    assert thread.is_alive()
    start = time.monotonic()
    watch.stop()
    thread.join(5.0)
    assert out == [None] and time.monotonic() - start < 0.5  # its sleeps last 50 ms at most
    with pytest.raises(ValueError, match="recheck"):
        watch.wait(0, 0)


def test_a_turn_runs_only_a_cycle_past_its_time_and_the_offset() -> None:
    # The schedule at cycle 1 (due at 1 ms); the backup's offset 0.3 ms.
    now = [0]
    cycles = Cycles()
    clock = CycleClock(cycles, threading.RLock(), monotonic_ns=lambda: now[0])
    clock._wall_ns, clock._slack_ns, clock._start_ns, clock._k = 1_000_000, 250_000, 0, 1
    for at, offset, runs in ((800_000, 300_000, False), (1_200_000, 300_000, False),
                             (999_999, 0, False), (1_300_000, 300_000, True)):  # fmt: skip
        now[0] = at
        clock._take_turn(offset, False)
        assert len(cycles.threads) == int(runs), (at, offset)
    assert clock._k == 2 and clock.backup_cycles == 1


def test_two_cores_are_the_last_two_of_the_processs_own(monkeypatch: pytest.MonkeyPatch) -> None:

    affinity = {0: {0, 1, 2, 5}}  # the calling process (0); pid 1 would be another
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: affinity.get(pid, {7}))
    assert priority.two_cores() == (5, 2)
    affinity[0] = {3}
    assert priority.two_cores() is None


def test_a_refused_pin_leaves_the_thread_where_it_is(monkeypatch: pytest.MonkeyPatch) -> None:

    def refuse(tid: int, cores: set[int]) -> None:
        raise PermissionError("not allowed")

    monkeypatch.setattr(os, "sched_setaffinity", refuse)
    priority.pin(0)  # no exception: the clock runs unpinned


@needs_two_cores
def test_the_threads_keep_to_two_cores_and_ask_for_the_same_priority(
    monkeypatch: pytest.MonkeyPatch,
) -> None:

    pinned: dict[str, int] = {}
    asked: list[tuple[str, object]] = []
    monkeypatch.setattr(
        priority, "pin", lambda core: pinned.__setitem__(threading.current_thread().name, core)
    )

    def granted(realtime: bool) -> bool:
        asked.append((threading.current_thread().name, realtime))
        return realtime  # as if granted

    monkeypatch.setattr(priority, "raise_thread_priority", granted)
    daemons: list[bool] = []
    cycles = Cycles()
    cycles.action = lambda: daemons.extend(
        t.daemon for t in threading.enumerate() if t.name == "plc-clock-backup"
    )
    clock = CycleClock(cycles, threading.RLock(), speed=1.0, backup=True)
    _run(clock, 0.05)
    first, second = priority.two_cores() or (-1, -1)
    assert pinned == {"plc-clock": first, "plc-clock-backup": second} and first != second
    assert asked == [("plc-clock", True), ("plc-clock-backup", True)]
    assert daemons and all(daemons)  # (a hung cycle must not keep the process alive)


@needs_two_cores
@pytest.mark.parametrize(("speed", "backed"), [(2.0, True), (2.001, False), (1.0, True)])
def test_a_backup_down_to_the_shortest_real_time_period(speed: float, backed: bool) -> None:
    # 0.5 ms of wall time is the shortest period paced with the real-time policy, and backed.
    seen: list[bool] = []
    cycles = Cycles()
    cycles.action = lambda: seen.append(
        any(t.name == "plc-clock-backup" for t in threading.enumerate())
    )
    _run(CycleClock(cycles, threading.RLock(), speed=speed, backup=True), 0.05)
    assert seen and all(s is backed for s in seen)


@pytest.mark.parametrize("missing", ["clock.new_watch", "priority.two_cores"])
def test_without_the_extension_or_a_second_core_the_clock_runs_without_a_backup(
    monkeypatch: pytest.MonkeyPatch, missing: str
) -> None:
    from fakes.ads import clock as clock_module

    module, name = missing.split(".")
    monkeypatch.setattr({"clock": clock_module, "priority": priority}[module], name, lambda: None)
    cycles = Cycles()
    clock = CycleClock(
        cycles, threading.RLock(), speed=1.0, sleep=_oversleeping_task_thread(0.002), backup=True
    )
    _run(clock, 0.1)
    assert clock.error is None and set(cycles.threads) == {"plc-clock"} and cycles.threads
