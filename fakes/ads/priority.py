"""Thread priority and cores of the simulated cell's PLC task and ADS threads.

Touches the calling thread's scheduling policy, nice level and CPU affinity (Linux; elsewhere,
or without the privilege, every call leaves the thread as it is).

Priority: a paced clock thread asks for the real-time policy (SCHED_FIFO, level 2) where the
OS grants it, as TwinCAT runs its PLC task on a real-time core, and gives it up when it falls so
far behind that it resynchronises; otherwise (and at max speed) it runs 10 nice steps up. An ADS
thread holds the interpreter lock (and often the runtime lock) while it serves a request in
Python: if the OS preempted it then for a busy client process, the PLC thread would wait for it
for a time slice. So it serves each request under ``RequestBoost``: SCHED_FIFO level 1 (below
the PLC task) for at most ``BOOST_BUDGET_NS`` of every second, and back at its nice level only
once it released the interpreter lock.

Cores: the PLC clock's task thread and its backup (``fakes.ads.clock``) are each kept to one of
the last two cores of the process's affinity, so that a core the host holds off delays only one
of them.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections.abc import Callable

REALTIME_PRIORITY = 2  # the PLC task's SCHED_FIFO level: above every ordinary thread and above
# the ADS threads' boost (``RequestBoost``), below the OS's own real-time threads
BOOST_PRIORITY = 1
BOOST_BUDGET_NS = 100_000_000  # per thread and second: a flood of requests cannot starve the OS
NICE_STEPS = 10  # the clock's priority without the real-time policy, and the ADS threads'
MIN_REALTIME_PERIOD_NS = 500_000  # shorter wall periods run without the real-time policy


def raise_thread_priority(realtime: bool) -> bool:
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


def two_cores() -> tuple[int, int] | None:
    """Two cores of the calling thread's affinity (the last two), or None with fewer."""
    if not hasattr(os, "sched_getaffinity"):
        return None
    cores = sorted(os.sched_getaffinity(0))
    return (cores[-1], cores[-2]) if len(cores) >= 2 else None


def pin(core: int) -> None:
    """Keep the calling thread on ``core`` (where the OS allows it)."""
    with contextlib.suppress(OSError):
        os.sched_setaffinity(threading.get_native_id(), {core})


def drop_realtime() -> None:
    """Back to the ordinary policy: a task that cannot keep its period would only starve the
    machine with real-time priority."""
    with contextlib.suppress(OSError):
        os.sched_setscheduler(threading.get_native_id(), os.SCHED_OTHER, os.sched_param(0))
    raise_nice(NICE_STEPS)
