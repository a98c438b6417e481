"""The sample ring readout: every sample accounted for, overruns and cycle jumps counted exactly."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from cellctl.samples import SAMPLE_FIELDS
from cellctl.stream import Gap, SampleStream
from drivers.plc_types import PlcEnum, PlcTypeTable

RING_SIZE = 16  # a small ring makes overruns cheap to provoke; the logic is the PLC's (2048)
READABLE = 14  # what the stream reads of a ring that overran: all but its oldest eighth
UDINT = 1 << 32


class RingPlc:
    """A read-by-name PLC that writes one sample per cycle into a ring, as plc/ does."""

    def __init__(self, count: int = 0, cycle: int = 0) -> None:
        self.count = count  # nSampleCount
        self.cycle = cycle  # nCycle of the next sample
        self.ring: list[dict[str, Any]] = [self._sample(0) for _ in range(RING_SIZE)]

    @staticmethod
    def _sample(cycle: int) -> dict[str, Any]:
        s: dict[str, Any] = {member: 0.0 for member in SAMPLE_FIELDS.values()}
        s.update(nCycle=cycle, fTime=cycle * 1e-3, eState=0, bContact=False)
        return s

    def step(self, n: int = 1, *, skip_cycles: int = 0) -> None:
        self.cycle = (self.cycle + skip_cycles) % UDINT
        for _ in range(n):
            self.ring[self.count % RING_SIZE] = self._sample(self.cycle)
            self.count = (self.count + 1) % UDINT
            self.cycle = (self.cycle + 1) % UDINT

    def read(self, name: str) -> Any:
        if name == "GVL_Ads.nSampleCount":
            return self.count
        if name == "GVL_Ads.nSampleBufferSize":
            return RING_SIZE
        index = int(name.removeprefix("GVL_Ads.aSamples[").removesuffix("]"))
        return self.ring[index]

    def write(self, name: str, value: Any) -> None:
        raise AssertionError("the stream never writes")


TYPES = PlcTypeTable(enums={"E_CellState": PlcEnum("E_CellState", "INT", {"IDLE": 0})})


def test_reads_every_new_sample_in_order() -> None:
    plc = RingPlc()
    stream = SampleStream(plc, TYPES)
    stream.start()
    got = []
    for n in (3, 0, 7, READABLE):  # up to 7/8 of the ring between polls: nothing lost
        plc.step(n)
        got.append(stream.poll())
    cycles = np.concatenate(got)["cycle"]
    assert cycles.tolist() == list(range(3 + 7 + READABLE))
    assert (stream.received, stream.lost, stream.gaps) == (24, 0, [])


def test_an_overrun_is_counted_exactly_and_reported() -> None:
    plc = RingPlc()
    seen: list[Gap] = []
    stream = SampleStream(plc, TYPES, on_gap=seen.append)
    stream.start()
    plc.step(5)
    stream.poll()
    plc.step(RING_SIZE + 9)  # nine samples overwritten before the next read
    rows = stream.poll()
    # the oldest slots may be rewritten while they are read: only the newest 14 are taken
    skipped = RING_SIZE + 9 - READABLE
    assert rows["cycle"].tolist() == list(range(5 + skipped, 5 + RING_SIZE + 9))
    assert stream.lost == skipped
    assert seen == [Gap(skipped, 5, "ring overrun")]
    plc.step(2)
    assert stream.poll()["cycle"].tolist() == [30, 31]  # continuity after the gap
    assert stream.lost == skipped and len(stream.gaps) == 1


class RacingPlc(RingPlc):
    """Writes `during` more samples after the count was read, before the ring is read."""

    def __init__(self, during: int) -> None:
        super().__init__()
        self.during = during
        self.armed = False

    def read(self, name: str) -> Any:
        value = super().read(name)
        if name == "GVL_Ads.nSampleCount" and self.armed:
            self.armed = False
            self.step(self.during)  # the PLC goes on while the supervisor reads
        return value


def test_samples_rewritten_during_the_read_are_dropped_and_counted() -> None:
    plc = RacingPlc(during=7)  # cycles 22..28 go to slots 6..12
    stream = SampleStream(plc, TYPES)
    stream.start()
    plc.step(10)
    stream.poll()  # cycles 0..9
    plc.step(12)  # cycles 10..21 in slots 10..15, 0..5: the read below covers them
    plc.armed = True
    rows = stream.poll()
    # slots of cycles 10, 11, 12 now hold cycles 26, 27, 28: those three samples are gone
    assert rows["cycle"].tolist() == list(range(13, 22))
    assert [(g.lost, g.first_cycle, g.reason) for g in stream.gaps] == [
        (3, 10, "overwritten while read")
    ]
    assert stream.lost == 3
    plc.step(1)
    assert stream.poll()["cycle"].tolist() == [22, 23, 24, 25, 26, 27, 28, 29]
    assert stream.lost == 3


def test_counts_wrap_at_two_to_the_32() -> None:
    plc = RingPlc(count=UDINT - 3, cycle=UDINT - 3)
    stream = SampleStream(plc, TYPES)
    stream.start()
    plc.step(6)
    rows = stream.poll()
    assert rows["cycle"].tolist() == [UDINT - 3, UDINT - 2, UDINT - 1, 0, 1, 2]
    assert stream.lost == 0


def test_a_cycle_jump_is_a_gap_with_its_first_missing_cycle() -> None:
    plc = RingPlc(cycle=100)
    stream = SampleStream(plc, TYPES)
    stream.start()
    plc.step(2)
    stream.poll()
    plc.step(1, skip_cycles=4)  # the PLC skipped cycles 102..105 (e.g. an overrun on TwinCAT)
    plc.step(1, skip_cycles=1)  # and 107 inside the same batch
    stream.poll()
    assert [(g.lost, g.first_cycle, g.reason) for g in stream.gaps] == [
        (4, 102, "cycle jump"),
        (1, 107, "cycle jump"),
    ]
    assert stream.lost == 5


def test_a_plc_restart_resynchronises_without_counting_loss() -> None:
    plc = RingPlc(count=1000, cycle=1000)
    stream = SampleStream(plc, TYPES)
    stream.start()
    plc.step(3)
    assert len(stream.poll()) == 3
    plc.count, plc.cycle = 0, 0  # a new program: counts start again
    plc.step(2)
    assert len(stream.poll()) == 0  # the read after a restart only resynchronises
    plc.step(4)
    assert stream.poll()["cycle"].tolist() == [2, 3, 4, 5]
    assert stream.lost == 0


@pytest.mark.parametrize("between", [1, 5, READABLE])
def test_polls_at_any_rate_lose_nothing_within_one_ring(between: int) -> None:
    plc = RingPlc()
    stream = SampleStream(plc, TYPES)
    stream.start()
    for _ in range(10):
        plc.step(between)
        stream.poll()
    assert (stream.received, stream.lost) == (10 * between, 0)
