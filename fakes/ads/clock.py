"""The PLC task clock of the simulated cell: runs one cycle function per PLC period.

Modes (``speed``):
- real time (1.0): cycle k starts at t0 + k * period on the monotonic wall clock. A cycle that
  ends after the next start counts as an overrun and the clock catches up by running the late
  cycles back to back; when it falls more than ``max_catch_up_cycles`` behind it gives up on those
  cycles (counted in ``skipped_resyncs``) and restarts its schedule from now, as a PLC that lost
  its time base would.
- accelerated x N (N > 1, or below 1 for slow motion): the same with the period divided by N.
- max (``math.inf``): cycles back to back, yielding every 0.5 ms so ADS clients get the lock.
- stepped (``None``): no thread; tests call ``advance(n)``.

Each cycle runs under ``lock`` (the ADS server's runtime lock). The clock knows nothing of what a
cycle does: the service composes "plant + I/O map + PLC + ADS hook" into the cycle function. A
cycle may return a callable (the ADS hook's sending of notification frames): the clock runs it
right after releasing the lock, before the next cycle, so clients are not kept waiting for it.

Backup thread (``backup``, a paced clock of 0.5 ms or longer wall periods, two cores): on a
virtual machine the host sometimes holds one virtual core off for a few milliseconds (seen
here: 2 ms every 100 ms while the guest's cores are saturated), and a task sleeping on that
core wakes that late, while a thread on the other core runs on. So the task thread keeps to one
core and a second thread, kept to another, waits until ``BACKUP_OFFSET_PERIODS`` after each
cycle's time: it runs a cycle the task thread has not begun by then, and otherwise waits for the
next. It waits in the extension's ``Watch`` (``_frontend_watch.c``), without the interpreter
lock, so that it never asks the task thread for that lock in the middle of a cycle (the switch
would make the task wait for the backup's core); without the extension there is no backup.
One thread runs cycles at a time, in order (``_turn``); ``backup_cycles`` counts the backup's.

Interpreter lock: when it is released it goes to whichever waiting thread takes it first, and
busy ADS reader threads each take it twice a request, tens of thousands of times a second: a PLC
thread woken for its cycle can lose that race again and again (a waiter's timed request for the
lock counts only when no switch at all happened meanwhile). So a paced clock publishes in a
``CycleGate`` when its next cycle is overdue, a quarter period after its start (well inside the
cycle's slack, so that a PLC thread that gets the lock at once costs the clients nothing), and
ADS threads pass the gate before each request: once the cycle is overdue they wait (without the
interpreter lock) until it ran, so that the PLC thread is soon the only one that asks.

Priority: a paced clock thread asks for the real-time policy (SCHED_FIFO, level 2) where the
OS grants it, as TwinCAT runs its PLC task on a real-time core, and gives it up when it falls so
far behind that it resynchronises; otherwise (and at max speed) it runs 10 nice steps up. An ADS
thread holds the interpreter lock (and often the runtime lock) while it serves a request in
Python: if the OS preempted it then for a busy client process, the PLC thread would wait for it
for a time slice. So it serves each request under ``RequestBoost``: SCHED_FIFO level 1 (below
the PLC task) for at most ``BOOST_BUDGET_NS`` of every second, and back at its nice level only
once it released the interpreter lock.
"""

from __future__ import annotations

import collections
import contextlib
import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

CycleFunction = Callable[[], Callable[[], None] | None]
NEVER_NS = 2**63  # no cycle due: the clock is stepped, runs flat out, or stopped
GATE_SLACK_PERIODS = 0.25  # a cycle not started this long after its start is overdue

PERIOD_NS = 1_000_000  # the cell's PLC task: 1 ms
MAX_MODE_YIELD_NS = 500_000  # max speed lets ADS requests in at least every 0.5 ms
OVERRUN_LOG = 256  # the latest overruns a paced clock keeps (``CycleClock.overrun_log``)
BACKUP_OFFSET_PERIODS = 0.3  # a backup thread runs a cycle not begun this long after its time


def parse_speed(text: str) -> float | None:
    """``realtime`` -> 1.0, ``max`` -> inf, ``stepped`` -> None, ``N`` -> N (x real time)."""
    value = text.strip().lower()
    if value in ("realtime", "real-time", "rt"):
        return 1.0
    if value == "max":
        return math.inf
    if value == "stepped":
        return None
    speed = float(value.rstrip("x"))
    if not speed > 0:
        raise ValueError(f"speed must be positive, got {text!r}")
    return speed


REALTIME_PRIORITY = 2  # the PLC task's SCHED_FIFO level: above every ordinary thread and above
# the ADS threads' boost (``RequestBoost``), below the OS's own real-time threads
BOOST_PRIORITY = 1
BOOST_BUDGET_NS = 100_000_000  # per thread and second: a flood of requests cannot starve the OS
NICE_STEPS = 10  # the clock's priority without the real-time policy, and the ADS threads'
MIN_REALTIME_PERIOD_NS = 500_000  # shorter wall periods run without the real-time policy


def _raise_thread_priority(realtime: bool) -> bool:
    """Favour the calling (clock) thread as a PLC task is favoured over ADS; True when it got
    the real-time policy.

    With ``realtime`` (a paced clock that sleeps most of its period, so takes little from
    others) first SCHED_FIFO: the task then wakes on time however many clients keep the cores
    busy (``serve`` also cuts the interpreter's switch interval, so that it gets the GIL from a
    busy ADS thread within 0.2 ms). Otherwise, or without the privilege, 10 nice
    steps above the process (also privileged when it means below 0); a refusal of both leaves
    the thread as it is: the clock still works, only less on time under load.
    """
    if realtime and hasattr(os, "sched_setscheduler"):
        with contextlib.suppress(OSError):
            policy = os.sched_param(REALTIME_PRIORITY)
            os.sched_setscheduler(threading.get_native_id(), os.SCHED_FIFO, policy)
            return True
    raise_nice(NICE_STEPS)
    return False


def raise_nice(steps: int) -> None:
    """Run the calling thread ``steps`` nice steps above its process where the OS allows it
    (Linux takes a thread id for PRIO_PROCESS); relative, so that a cell started under ``nice``
    stays below others."""
    if not hasattr(os, "setpriority"):
        return
    tid = threading.get_native_id()
    with contextlib.suppress(OSError):
        os.setpriority(os.PRIO_PROCESS, tid, max(-20, os.getpriority(os.PRIO_PROCESS, tid) - steps))


class RequestBoost:
    """``with boost:`` runs the calling thread at ``BOOST_PRIORITY`` (see the module docstring);
    one per thread. Where the OS refuses the policy it stops asking.

    The thread keeps the boost after the block until ``drop`` (call it before the thread waits
    for input), or until the native pump drops it once it released the interpreter lock
    (``hand_over``): a thread that lost its boost while it held that lock could be preempted
    there by any busy process, and the PLC thread would wait for the lock meanwhile.
    """

    def __init__(self, monotonic_ns: Callable[[], int] = time.monotonic_ns) -> None:
        self.allowed = hasattr(os, "sched_setscheduler")
        self.used_ns = 0  # boosted time in the current second
        self._window_ns = 0
        self._since_ns: int | None = None
        self.boosted = False  # the policy is set (from __enter__ until drop or hand_over)
        self._now_ns = monotonic_ns

    def __enter__(self) -> RequestBoost:
        if not self.allowed:
            return self
        now_ns = self._now_ns()
        if now_ns - self._window_ns >= 1_000_000_000:
            self._window_ns, self.used_ns = now_ns, 0
        if self.used_ns < BOOST_BUDGET_NS:
            if not self.boosted:
                try:
                    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(BOOST_PRIORITY))
                except OSError:
                    self.allowed = False
                    return self
                self.boosted = True
            self._since_ns = now_ns
        return self

    def __exit__(self, *exc: object) -> None:
        if self._since_ns is not None:
            self.used_ns += self._now_ns() - self._since_ns
            self._since_ns = None

    def drop(self) -> None:
        """Back to the ordinary policy; Linux keeps the thread's nice level meanwhile."""
        if self.boosted:
            self.boosted = False
            with contextlib.suppress(OSError):
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))

    def hand_over(self) -> bool:
        """Whether the boost is on, for the caller to drop it itself (the native pump does,
        without the interpreter lock); it counts as dropped from now on."""
        boosted, self.boosted = self.boosted, False
        return boosted


class Watch(Protocol):
    """What ``fakes.ads._frontend.Watch`` offers (``_frontend_watch.c``)."""

    def begin(self, due_ns: int) -> None: ...

    def next(self, due_ns: int) -> None: ...

    def stop(self) -> None: ...

    def wait(self, offset_ns: int, recheck_ns: int) -> bool | None: ...


def new_watch() -> Watch | None:
    """A backup watch, or None where the extension is not built (the clock then runs without
    a backup)."""
    try:
        from fakes.ads import _frontend  # type: ignore[attr-defined]
    except ImportError:
        return None
    watch: Watch = _frontend.Watch()
    return watch


def _two_cores() -> tuple[int, int] | None:
    """Two cores of the calling thread's affinity (the last two), or None with fewer."""
    if not hasattr(os, "sched_getaffinity"):
        return None
    cores = sorted(os.sched_getaffinity(0))
    return (cores[-1], cores[-2]) if len(cores) >= 2 else None


def _pin(core: int) -> None:
    """Keep the calling thread on ``core`` (where the OS allows it)."""
    with contextlib.suppress(OSError):
        os.sched_setaffinity(threading.get_native_id(), {core})


def _drop_realtime() -> None:
    """Back to the ordinary policy: a task that cannot keep its period would only starve the
    machine with real-time priority."""
    with contextlib.suppress(OSError):
        os.sched_setscheduler(threading.get_native_id(), os.SCHED_OTHER, os.sched_param(0))
    raise_nice(NICE_STEPS)


class CycleGate:
    """Where ADS threads step aside for a due PLC cycle (see the module docstring).

    ``due_ns`` is when the next cycle is overdue, on the clock's monotonic time (``NEVER_NS``:
    never). ``wait`` is what an ADS thread calls before serving a request: it returns at once
    before that time, else once the clock ran a cycle, or after ``timeout_s`` whatever the
    clock does. One cycle per call at most, so that a clock behind its schedule (catching up
    back to back) still lets every request through between two of its cycles.
    """

    def __init__(self, monotonic_ns: Callable[[], int] = time.monotonic_ns) -> None:
        self.due_ns = NEVER_NS
        self.cycles = 0  # cycles run since the gate was made
        self.waits = 0  # requests that waited for a cycle
        self._now_ns = monotonic_ns
        self._cond = threading.Condition(threading.Lock())

    def wait(self, timeout_s: float = 0.005) -> None:
        seen = self.cycles  # read before the time: a cycle that ends in between lets us through
        if self._now_ns() < self.due_ns:
            return
        self.waits += 1
        with self._cond:
            self._cond.wait_for(
                lambda: self.cycles != seen or self._now_ns() < self.due_ns, timeout_s
            )

    def ran(self, next_due_ns: int) -> None:
        """The clock ran a cycle; the next one is overdue at ``next_due_ns``."""
        with self._cond:
            self.cycles += 1
            self.due_ns = next_due_ns
            self._cond.notify_all()

    def open(self) -> None:
        """No cycle overdue until the clock says so again (it stopped, or does not pace)."""
        with self._cond:
            self.due_ns = NEVER_NS
            self._cond.notify_all()


@dataclass
class ClockStats:
    cycles: int = 0
    overruns: int = 0  # cycles that ended after the next cycle's start time
    skipped_resyncs: int = 0  # times the clock dropped its schedule after falling too far behind
    max_lateness_ns: int = 0


class CycleClock:
    """Runs ``cycle()`` every period (see the module docstring for the modes)."""

    def __init__(
        self,
        cycle: CycleFunction,
        lock: threading.RLock,
        speed: float | None = 1.0,
        period_ns: int = PERIOD_NS,
        max_catch_up_cycles: int = 200,
        monotonic_ns: Callable[[], int] = time.monotonic_ns,
        sleep: Callable[[float], None] = time.sleep,
        gate: CycleGate | None = None,
        backup: bool = False,
    ) -> None:
        self._now_ns = monotonic_ns  # injectable so the pacing can be tested on simulated time
        self._sleep = sleep
        self._cycle = cycle
        self._lock = lock
        self.speed = speed
        self.period_ns = period_ns
        self.max_catch_up_cycles = max_catch_up_cycles
        self.stats = ClockStats()
        # A paced clock publishes here when a cycle is overdue; ADS threads wait at it then.
        self.gate = gate if gate is not None else CycleGate(monotonic_ns)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        # A backup thread on another core (see the module docstring), asked for with ``backup``
        # and started where the process may use two cores.
        self.backup = backup
        self._backup: threading.Thread | None = None
        self._watch: Watch | None = None  # what the backup waits on
        self.backup_cycles = 0  # cycles the backup thread ran
        self._turn = threading.Lock()  # one thread runs a cycle (and the schedule) at a time
        # The paced schedule, set when the clock starts: cycle k is due at _start_ns + k * _wall_ns.
        self._start_ns: int
        self._k: int
        self._wall_ns: int
        self.error: BaseException | None = None
        self.realtime = False  # the thread runs with the real-time policy (SCHED_FIFO)
        # The latest overruns of a paced clock: (when the cycle was due, began, ended) on the
        # monotonic clock: one that began late was held off its core (or the interpreter lock),
        # one that began on time ran long.
        self.overrun_log: collections.deque[tuple[int, int, int]] = collections.deque(
            maxlen=OVERRUN_LOG
        )

    @property
    def stepped(self) -> bool:
        return self.speed is None

    def advance(self, cycles: int = 1) -> None:
        """Run ``cycles`` cycles now, in the caller's thread (stepped mode, or tests)."""
        for _ in range(cycles):
            self._run_cycle()

    def _run_cycle(self) -> None:
        with self._lock:
            after = self._cycle()
        if after is not None:
            after()
        self.stats.cycles += 1

    def start(self) -> None:
        if self.stepped or self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="plc-clock", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the threads; safe to call from inside a cycle (they then end after it)."""
        self._stop.set()
        thread = self._thread
        current = threading.current_thread()
        if thread is not None and current is not thread and current is not self._backup:
            thread.join(5.0)  # (the task thread joins its backup)
            self._thread = None

    def _run(self) -> None:
        # Cycles back to back (max speed, or a wall period too short to sleep in) must not take
        # a core for good with real-time priority.
        paced = self.speed != math.inf
        wall_period_ns = self.period_ns / self.speed if self.speed else 0.0
        self.realtime = _raise_thread_priority(paced and wall_period_ns >= MIN_REALTIME_PERIOD_NS)
        try:
            if not paced:
                self._run_max()
            else:
                assert self.speed is not None
                self._run_paced(self.speed)
        except BaseException as exc:  # the service reports a crashed PLC task and stops
            self.error = exc
            raise
        finally:
            self.gate.open()

    def _run_max(self) -> None:
        last_yield_ns = self._now_ns()
        while not self._stop.is_set():
            self._run_cycle()
            now_ns = self._now_ns()
            if now_ns - last_yield_ns > MAX_MODE_YIELD_NS:
                # Hand the GIL (and so the lock) to waiting ADS threads. Not every cycle: a
                # sleep(0) costs tens of microseconds, far more than a small program's cycle.
                self._sleep(0)
                last_yield_ns = self._now_ns()

    def _run_paced(self, speed: float) -> None:
        self._wall_ns = max(1, round(self.period_ns / speed))
        self._start_ns, self._k = self._now_ns(), 0
        self.gate.due_ns = self._start_ns + round(GATE_SLACK_PERIODS * self._wall_ns)
        backup = self._start_backup()
        try:
            realtime = self.realtime
            while not self._stop.is_set():
                # (read without the turn: the decision is taken under it, on fresh values)
                due_ns = self._start_ns + self._k * self._wall_ns
                now_ns = self._now_ns()
                if now_ns < due_ns:
                    # One sleep, no spinning: it overshoots by ~0.1 ms, far inside the 1 ms
                    # budget, and a spin would take the interpreter from the ADS threads.
                    self._sleep((due_ns - now_ns) / 1e9)
                realtime = self._take_turn(0, realtime)
        finally:
            if backup is not None:
                self._stop.set()
                backup[1].stop()
                backup[0].join(5.0)
                self._backup = None
            self._watch = None

    def _start_backup(self) -> tuple[threading.Thread, Watch] | None:
        """The backup thread, started, and its watch; None where the clock has none: not asked
        for, a wall period too short to sleep in (no real-time policy then), one core, or the
        extension not built."""
        if not self.backup or self._wall_ns < MIN_REALTIME_PERIOD_NS:
            return None
        cores = _two_cores()
        if cores is None:
            return None
        watch = new_watch()
        if watch is None:
            return None
        _pin(cores[0])
        watch.next(self._start_ns)
        self._watch = watch
        # (a daemon, as the task thread that starts it)
        thread = threading.Thread(
            target=self._run_backup, args=(cores[1], watch), name="plc-clock-backup"
        )
        self._backup = thread
        thread.start()
        return thread, watch

    def _run_backup(self, core: int, watch: Watch) -> None:
        _pin(core)
        _raise_thread_priority(self.realtime)  # the task thread's priority
        offset_ns = round(BACKUP_OFFSET_PERIODS * self._wall_ns)
        recheck_ns = self._wall_ns // 10  # (0.05 ms or more; the watch sleeps 50 ms at most)
        realtime = self.realtime
        try:
            # The watch returns (with the interpreter lock) only for a cycle not begun in time.
            while not self._stop.is_set() and watch.wait(offset_ns, recheck_ns):
                realtime = self._take_turn(offset_ns, realtime)
        except BaseException as exc:  # as the task thread's: the service reports it and stops
            self.error = exc
            self._stop.set()
            raise

    def _take_turn(self, offset_ns: int, realtime: bool) -> bool:
        """Run the next cycle if it is ``offset_ns`` past its time (a backup's offset, 0 for
        the task thread) and no other thread ran it; whether the thread still has the
        real-time policy."""
        wall_ns = self._wall_ns
        with self._turn:
            if self._stop.is_set():
                return realtime
            if realtime and not self.realtime:  # the other thread resynchronised
                _drop_realtime()
                realtime = False
            due_ns = self._start_ns + self._k * wall_ns
            began_ns = self._now_ns()
            if began_ns < due_ns + offset_ns:
                return realtime  # another thread ran the cycle this one waited for
            lateness_ns = began_ns - due_ns
            self.stats.max_lateness_ns = max(self.stats.max_lateness_ns, lateness_ns)
            if lateness_ns > self.max_catch_up_cycles * wall_ns:
                self.stats.skipped_resyncs += 1
                self._start_ns, self._k, due_ns = began_ns, 0, began_ns
                self.realtime = False
                if realtime:
                    _drop_realtime()
                    realtime = False
            watch = self._watch
            if watch is not None:
                watch.begin(due_ns)
            self._run_cycle()
            if offset_ns:
                self.backup_cycles += 1
            self._k += 1
            next_due_ns = self._start_ns + self._k * wall_ns
            if watch is not None:
                watch.next(next_due_ns)
            self.gate.ran(next_due_ns + round(GATE_SLACK_PERIODS * wall_ns))
            end_ns = self._now_ns()
            if end_ns > next_due_ns:
                self.stats.overruns += 1
                self.overrun_log.append((due_ns, began_ns, end_ns))
        return realtime
