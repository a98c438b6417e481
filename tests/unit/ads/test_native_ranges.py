"""``fakes.ads.native.HotRanges``: which ranges the native snapshot holds, within its bounds.

A real native ``Front`` (the extension must be built) and recording readers; the publishing
thread's CPU time is a patched counter and the monotonic clock a hand-moved one, so that no
verdict depends on this machine's speed.
"""

from __future__ import annotations

from collections.abc import Callable

import pytest

from fakes.ads import native
from fakes.ads.native import HotRanges, Key
from fakes.softplc.tables import ImageError

NET_ID = b"\x05\x01\x02\x03\x01\x01"


class Readers:
    """Each range reads as its offset byte repeated; ``broken`` ranges raise ImageError."""

    def __init__(self) -> None:
        self.batches: list[list[Key]] = []
        self.singles: list[Key] = []
        self.broken: set[Key] = set()

    def range_reader(self, ig: int, io: int, length: int) -> Callable[[], bytes]:
        def read() -> bytes:
            self.singles.append((ig, io, length))
            if (ig, io, length) in self.broken:
                raise ImageError(0x706, "does not fit")
            return bytes([io & 0xFF]) * length

        return read

    def batch_reader(self, items: list[Key]) -> Callable[[], bytes]:
        self.batches.append(items)
        readers = [self.range_reader(*item) for item in items]
        return lambda: b"".join(read() for read in readers)


class CpuTime:
    """The patched ``time.thread_time_ns``: each call advances it by ``step_ns``."""

    def __init__(self) -> None:
        self.now_ns = 0
        self.step_ns = 1

    def __call__(self) -> int:
        self.now_ns += self.step_ns
        return self.now_ns


@pytest.fixture
def cpu(monkeypatch: pytest.MonkeyPatch) -> CpuTime:
    clock = CpuTime()
    monkeypatch.setattr(native.time, "thread_time_ns", clock)
    return clock


class Monotonic:
    def __init__(self) -> None:
        self.now_ns = 10**12

    def __call__(self) -> int:
        return self.now_ns


def _ranges(readers: Readers, clock: Monotonic | None = None) -> HotRanges:
    front = native.front_end(NET_ID)
    assert front is not None, "the native extension is not built (pip install -e .)"
    return HotRanges(front, readers, clock if clock is not None else Monotonic())


def test_ranges_are_held_once_each_and_up_to_the_bound(cpu: CpuTime) -> None:
    readers = Readers()
    hot = _ranges(readers)
    for _ in range(2):
        hot.register(0x4040, 0, 4)
    assert len(hot) == 1
    for k in range(native.MAX_SLOTS + 10):
        hot.register(0x4040, 8 + k, 1)
    assert len(hot) == native.MAX_SLOTS
    hot.publish()
    assert len(readers.batches) == 1 and len(readers.batches[0]) == native.MAX_SLOTS
    hot.publish_new()  # nothing new: no read
    assert len(readers.batches) == 1


def test_the_bytes_bound(cpu: CpuTime) -> None:
    hot = _ranges(Readers())
    hot.register(0x4040, 0, native.MAX_SLOT_BYTES - 4)
    hot.register(0x4040, 1, 8)  # over the bound: not held
    hot.register(0x4040, 2, 4)
    assert len(hot) == 2


def test_a_costly_publish_takes_no_new_ranges_and_a_lasting_one_drops_half(cpu: CpuTime) -> None:
    hot = _ranges(Readers())
    for k in range(16):
        hot.register(0x4040, k, 1)
    cpu.step_ns = native.PUBLISH_BUDGET_NS + 1
    hot.publish()
    hot.register(0x4040, 100, 1)
    assert len(hot) == 16  # over the budget: refused
    cpu.step_ns = 2 * native.PUBLISH_BUDGET_NS + 1
    for _ in range(7):
        hot.publish()
    assert len(hot) == 16
    hot.publish()  # the eighth in a row over twice the budget
    assert len(hot) == 8
    cpu.step_ns = 1
    hot.publish()
    hot.register(0x4040, 100, 1)
    assert len(hot) == 9


def test_a_range_that_fails_is_published_alone_and_the_rest_still_are(cpu: CpuTime) -> None:
    readers = Readers()
    hot = _ranges(readers)
    for k in range(3):
        hot.register(0x4040, k, 2)
    readers.broken.add((0x4040, 1, 2))
    hot.publish()
    assert readers.singles[-3:] == [(0x4040, 0, 2), (0x4040, 1, 2), (0x4040, 2, 2)]
    readers.broken.clear()
    readers.singles.clear()
    hot.publish()  # the batch again, planned anew
    assert len(readers.batches) == 2 and len(readers.singles) == 3


def test_ranges_nobody_reads_natively_age_out(cpu: CpuTime) -> None:
    clock = Monotonic()
    hot = _ranges(Readers(), clock)
    hot.register(0x4040, 0, 4)
    for _ in range(10_000):  # publishes alone (a fast PLC) age nothing
        hot.publish()
    assert len(hot) == 1
    clock.now_ns += int(native.AGE_S * 1e9)
    hot.publish()
    assert len(hot) == 1  # new at the first ageing: kept once
    clock.now_ns += int(native.AGE_S * 1e9) - 1
    hot.publish()
    assert len(hot) == 1
    clock.now_ns += 1
    hot.publish()
    assert len(hot) == 0
    hot.register(0x4040, 0, 4)  # read again: held again
    assert len(hot) == 1


def test_reset_drops_everything(cpu: CpuTime) -> None:
    hot = _ranges(Readers())
    hot.register(0x4040, 0, 4)
    hot.reset()
    hot.publish()
    assert len(hot) == 0
