"""The PLC clock: speed parsing, stepped advance, pacing, overruns and resynchronisation."""

from __future__ import annotations

import math
import threading
import time

import pytest

from fakes.ads.clock import CycleClock, parse_speed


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
    clock.start()  # no thread in stepped mode
    time.sleep(0.05)
    assert calls == []
    clock.advance(7)
    assert len(calls) == 7 and clock.stats.cycles == 7
    clock.stop()


def test_accelerated_clock_keeps_its_rate() -> None:
    clock = CycleClock(lambda: None, threading.RLock(), speed=4.0)
    clock.start()
    time.sleep(0.5)
    clock.stop()
    # 0.5 s at 4 kHz: 2000 cycles; allow for a loaded machine but not for a free-running loop.
    assert 1500 <= clock.stats.cycles <= 2100


def test_slow_cycles_count_overruns_and_catch_up() -> None:
    slow = {"left": 5}

    def cycle() -> None:
        if slow["left"]:
            slow["left"] -= 1
            time.sleep(0.004)  # 4 ms in a 1 ms cycle

    clock = CycleClock(cycle, threading.RLock(), speed=1.0)
    clock.start()
    time.sleep(0.3)
    clock.stop()
    assert clock.stats.overruns >= 5
    assert clock.stats.skipped_resyncs == 0
    # Catch-up: the cycles lost to the slow ones are run back to back, not dropped.
    assert 250 <= clock.stats.cycles <= 305


def test_falling_far_behind_resynchronises() -> None:
    state = {"first": True}

    def cycle() -> None:
        if state["first"]:
            state["first"] = False
            time.sleep(0.05)  # 50 cycles late, beyond max_catch_up_cycles=10

    clock = CycleClock(cycle, threading.RLock(), speed=1.0, max_catch_up_cycles=10)
    clock.start()
    time.sleep(0.2)
    clock.stop()
    assert clock.stats.skipped_resyncs == 1
    assert clock.stats.cycles < 190  # the 50 late cycles were not replayed


def test_max_speed_yields_the_lock() -> None:
    lock = threading.RLock()
    clock = CycleClock(lambda: None, lock, speed=math.inf)
    clock.start()
    got = 0
    deadline = time.monotonic() + 0.3
    while time.monotonic() < deadline:
        with lock:  # like an ADS request: take the lock, then wait for the next one
            got += 1
        time.sleep(0.001)
    clock.stop()
    assert got > 50 and clock.stats.cycles > 1000
