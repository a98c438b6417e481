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

Priority and cores (``fakes.ads.priority``): the task thread asks for the real-time policy,
the backup the same; both are kept to their cores.
"""

from __future__ import annotations

import collections
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from fakes.ads import priority
from fakes.ads.native import Watch, new_watch
from fakes.ads.priority import MIN_REALTIME_PERIOD_NS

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
        self._slack_ns: int  # a cycle not begun this long after its time is overdue (the gate)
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
        self.realtime = priority.raise_thread_priority(
            paced and wall_period_ns >= MIN_REALTIME_PERIOD_NS
        )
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
        self._slack_ns = round(GATE_SLACK_PERIODS * self._wall_ns)
        self._start_ns, self._k = self._now_ns(), 0
        self.gate.due_ns = self._start_ns + self._slack_ns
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
        cores = priority.two_cores()
        if cores is None:
            return None
        watch = new_watch()
        if watch is None:
            return None
        priority.pin(cores[0])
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
        priority.pin(core)
        priority.raise_thread_priority(self.realtime)  # the task thread's priority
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
                priority.drop_realtime()
                realtime = False
            due_ns = self._start_ns + self._k * wall_ns
            began_ns = self._now_ns()
            if began_ns < due_ns + offset_ns:
                return realtime  # another thread ran the cycle this one waited for (or early)
            lateness_ns = began_ns - due_ns
            self.stats.max_lateness_ns = max(self.stats.max_lateness_ns, lateness_ns)
            if lateness_ns > self.max_catch_up_cycles * wall_ns:
                self.stats.skipped_resyncs += 1
                self._start_ns, self._k, due_ns = began_ns, 0, began_ns
                self.realtime = False
                if realtime:
                    priority.drop_realtime()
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
            self.gate.ran(next_due_ns + self._slack_ns)
            end_ns = self._now_ns()
            if end_ns > next_due_ns:
                self.stats.overruns += 1
                self.overrun_log.append((due_ns, began_ns, end_ns))
        return realtime
