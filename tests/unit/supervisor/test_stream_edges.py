"""The sample ring read as byte ranges (the ADS path), and the stream's edges.

The ring here is the bytes of ``GVL_Ads.aSamples`` laid out as the ``plc/`` declarations of
``ST_Sample`` say (167 bytes a record, packed), read through ``sum_read_bytes`` as
``drivers.ads_session.AdsSession`` offers it; the requests it receives are compared with the
byte ranges the ring's slots occupy.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from cellctl.declarations import load_declarations
from cellctl.samples import SAMPLE_DTYPE
from cellctl.stream import Gap, SampleStream, to_rows
from drivers.ads_symbols import Location, numpy_dtype
from tests.unit.supervisor.test_stream import READABLE as PLAIN_READABLE
from tests.unit.supervisor.test_stream import RING_SIZE as PLAIN_SIZE
from tests.unit.supervisor.test_stream import TYPES as PLAIN
from tests.unit.supervisor.test_stream import RacingPlc, RingPlc

TABLE = load_declarations()
ST_SAMPLE = numpy_dtype(TABLE, "ST_Sample")
RING_SIZE = 16
READABLE = 14  # all but the ring's oldest eighth, after an overrun
GROUP, OFFSET = 0x4040, 1000  # where the ring lies in the target's memory
COUNT_AT = (GROUP, 8, 4)  # and nSampleCount
UDINT = 1 << 32


class BytesPlc:
    """The ring as bytes, one ``ST_Sample`` per cycle; byte-range reads in one round trip."""

    def __init__(self, count: int = 0, cycle: int = 0, ring_bytes: int | None = None) -> None:
        self.count = count
        self.cycle = cycle
        self.ring = np.zeros(RING_SIZE, dtype=ST_SAMPLE)
        self.ring_bytes = ST_SAMPLE.itemsize * RING_SIZE if ring_bytes is None else ring_bytes
        self.requests: list[list[tuple[int, int, int]]] = []
        self.by_name: list[str] = []

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            slot = self.ring[self.count % RING_SIZE]
            slot["nCycle"] = self.cycle
            slot["fTime"] = self.cycle * 1e-3
            slot["fFz"] = -0.5 * self.cycle
            slot["eState"] = 3
            slot["bContact"] = self.cycle % 2
            slot["fTauEstimate"] = 0.02
            self.count = (self.count + 1) % UDINT
            self.cycle = (self.cycle + 1) % UDINT

    def read(self, name: str) -> Any:
        self.by_name.append(name)
        return {"GVL_Ads.nSampleCount": self.count, "GVL_Ads.nSampleBufferSize": RING_SIZE}[name]

    def write(self, name: str, value: Any) -> None:
        raise AssertionError("the stream never writes")

    def locate(self, name: str) -> Location:
        if name == "GVL_Ads.aSamples":
            return Location(GROUP, OFFSET, self.ring_bytes, "ARRAY [0..15] OF ST_Sample")
        assert name == "GVL_Ads.nSampleCount"
        return Location(*COUNT_AT, "UDINT")

    def sum_read_bytes(self, requests: list[tuple[int, int, int]]) -> list[bytes]:
        self.requests.append(requests)
        raw = self.ring.tobytes()
        count = self.count.to_bytes(4, "little")
        return [
            count if (g, off, n) == COUNT_AT else raw[off - OFFSET : off - OFFSET + n]
            for g, off, n in requests
        ]


def test_a_batch_that_wraps_round_the_ring_is_two_byte_ranges_and_the_count_in_one_read() -> None:
    plc = BytesPlc()
    stream = SampleStream(plc, TABLE)
    stream.start()
    plc.step(12)
    assert stream.poll()["cycle"].tolist() == list(range(12))
    e = ST_SAMPLE.itemsize
    assert plc.requests == [[(GROUP, OFFSET, 12 * e), COUNT_AT]]
    plc.step(7)  # slots 12..15, then 0..2
    rows = stream.poll()
    assert plc.requests[-1] == [(GROUP, OFFSET + 12 * e, 4 * e), (GROUP, OFFSET, 3 * e), COUNT_AT]
    assert rows["cycle"].tolist() == list(range(12, 19))
    assert rows["t_s"].tolist() == pytest.approx([c * 1e-3 for c in range(12, 19)])
    assert rows["fz"].tolist() == [-0.5 * c for c in range(12, 19)]
    assert rows["state"].tolist() == [3] * 7
    assert rows["contact"].tolist() == [c % 2 == 1 for c in range(12, 19)]
    assert rows["tau_estimate_s"].tolist() == [0.02] * 7
    assert (stream.received, stream.lost) == (19, 0)
    assert len(stream.poll()) == 0  # nothing new: no byte read at all
    assert len(plc.requests) == 2


def test_an_overrun_on_the_byte_path_reads_the_newest_part_only() -> None:
    plc = BytesPlc()
    seen: list[Gap] = []
    stream = SampleStream(plc, TABLE, on_gap=seen.append)
    stream.start()
    plc.step(3)
    stream.poll()
    plc.step(RING_SIZE + 4)  # 20 new samples in a ring of 16
    rows = stream.poll()
    assert rows["cycle"].tolist() == list(range(23 - READABLE, 23))
    assert seen == [Gap(20 - READABLE, 3, "ring overrun")]
    assert stream.gaps == seen and stream.lost == 20 - READABLE


def test_a_ring_whose_size_disagrees_with_the_declarations_is_refused() -> None:
    plc = BytesPlc(ring_bytes=ST_SAMPLE.itemsize * RING_SIZE - 1)
    with pytest.raises(ValueError) as err:
        SampleStream(plc, TABLE)
    assert str(err.value) == (
        "GVL_Ads.aSamples is 2671 bytes, not 16 x 167: "
        "the PLC's declarations and its symbol table disagree"
    )


def test_a_member_an_older_program_lacks_reads_as_nan() -> None:
    old = np.dtype(
        [("nCycle", "<u4"), ("fTime", "<f8"), ("fFz", "<f8"), ("eState", "<i2"), ("bContact", "u1")]
    )
    plc = np.zeros(2, dtype=old)
    plc["nCycle"] = [7, 8]
    plc["fFz"] = [1.5, -2.5]
    rows = to_rows(plc)
    assert rows.dtype == SAMPLE_DTYPE
    assert rows["cycle"].tolist() == [7, 8] and rows["fz"].tolist() == [1.5, -2.5]
    assert np.isnan(rows["fx"]).all() and np.isnan(rows["stiffness_n_per_m"]).all()


@pytest.mark.parametrize("member", ["nCycle", "eState", "bContact"])
def test_a_program_without_a_cycle_state_or_contact_member_is_refused_by_name(member: str) -> None:
    kept = [
        (n, t)
        for n, t in [("nCycle", "<u4"), ("fFz", "<f8"), ("eState", "<i2"), ("bContact", "u1")]
        if n != member
    ]
    with pytest.raises(ValueError, match=f"ST_Sample has no {member}: .*deploy the plc/"):
        to_rows(np.zeros(1, dtype=np.dtype(kept)))
    sample = {n: 0 for n, _ in kept}
    plc = RingPlc()
    plc.ring = [dict(sample) for _ in plc.ring]
    stream = SampleStream(plc, PLAIN)
    stream.start()
    plc.count += 1  # one new sample, read by name, without the member
    with pytest.raises(ValueError, match=f"ST_Sample has no {member}"):
        stream.poll()


# ---- the read-by-name path: the edges of the counting rules -----------------------------------


def test_a_first_poll_without_start_reads_from_then_on() -> None:
    plc = RingPlc(count=40, cycle=40)
    stream = SampleStream(plc, PLAIN)
    first = stream.poll()  # no start(): the first poll starts the stream
    assert first.dtype == SAMPLE_DTYPE and len(first) == 0
    plc.step(3)
    assert stream.poll()["cycle"].tolist() == [40, 41, 42]


def test_a_restart_returns_empty_rows_of_the_sample_dtype() -> None:
    plc = RingPlc(count=1000, cycle=1000)
    stream = SampleStream(plc, PLAIN)
    stream.start()
    plc.count = 5
    rows = stream.poll()
    assert rows.dtype == SAMPLE_DTYPE and len(rows) == 0


@pytest.mark.parametrize(
    ("ahead", "restart"),
    [(UDINT // 2, True), (UDINT // 2 - 1, False), (UDINT // 3 + 10, False), (UDINT - 1, True)],
)
def test_a_count_half_the_modulus_or_more_ahead_is_a_restart(ahead: int, restart: bool) -> None:
    """Serial-number arithmetic on the UDINT count: less than 2^31 ahead is new samples (here
    far more than the ring holds: an overrun), 2^31 or more is the count gone backwards."""
    plc = RingPlc(count=100, cycle=100)
    stream = SampleStream(plc, PLAIN)
    stream.start()
    plc.count = (100 + ahead) % UDINT
    rows = stream.poll()
    if restart:
        assert (len(rows), stream.lost, stream.gaps) == (0, 0, [])
    else:
        assert len(rows) == PLAIN_READABLE
        assert stream.gaps[0] == Gap(ahead - PLAIN_READABLE, -1, "ring overrun")


def test_an_overrun_before_any_sample_was_read_has_no_first_cycle() -> None:
    plc = RingPlc(count=0, cycle=500)
    stream = SampleStream(plc, PLAIN)
    stream.start()
    plc.step(PLAIN_SIZE + 5)
    rows = stream.poll()
    assert stream.gaps == [Gap(PLAIN_SIZE + 5 - PLAIN_READABLE, -1, "ring overrun")]
    assert rows["cycle"].tolist() == list(range(500 + PLAIN_SIZE + 5 - PLAIN_READABLE, 521))


def test_cycles_skipped_inside_an_overrun_are_counted_as_a_jump_too() -> None:
    plc = RingPlc(count=0, cycle=0)
    stream = SampleStream(plc, PLAIN)
    stream.start()
    plc.step(5)
    stream.poll()  # cycles 0..4
    plc.step(9)  # cycles 5..13
    plc.step(16, skip_cycles=10)  # the PLC skipped cycles 14..23, then wrote 24..39
    rows = stream.poll()
    # 25 new samples, the newest 14 read (counts 16..29, cycles 26..39): 11 overrun, and the
    # first sample read is 10 cycles later than the 11 overrun ones account for
    assert rows["cycle"].tolist() == list(range(26, 40))
    assert stream.gaps == [Gap(11, 5, "ring overrun"), Gap(10, 16, "cycle jump")]
    assert stream.lost == 21  # cycles 5..25: all that was not received


@pytest.mark.parametrize(("skip", "counted"), [(UDINT // 2 - 2, True), (UDINT // 2 - 1, False)])
def test_a_cycle_jump_of_less_than_half_the_modulus_is_a_gap(skip: int, counted: bool) -> None:
    """Between two polls and within one batch: forward by less than 2^31 cycles is a gap,
    further is the counter gone backwards (a new program), not a loss."""
    plc = RingPlc(cycle=10)
    stream = SampleStream(plc, PLAIN)
    stream.start()
    plc.step(2)
    stream.poll()
    plc.step(1, skip_cycles=skip + 1)  # between polls: the next cycle is 12 + skip + 1
    stream.poll()
    plc.step(1)
    plc.step(1, skip_cycles=skip + 1)  # inside one batch
    stream.poll()
    jumps = [g.lost for g in stream.gaps if g.reason == "cycle jump"]
    assert jumps == ([skip + 1, skip + 1] if counted else [])


def test_a_read_raced_down_to_its_last_row_keeps_that_row() -> None:
    plc = RacingPlc(during=15)  # rewrites all but the newest slot of a full read
    stream = SampleStream(plc, PLAIN)
    stream.start()
    plc.step(PLAIN_READABLE)
    plc.armed = True
    rows = stream.poll()
    assert rows["cycle"].tolist() == [PLAIN_READABLE - 1]
    assert stream.gaps == [Gap(PLAIN_READABLE - 1, 0, "overwritten while read")]
    # the race wrote cycles 14..28; one more makes 16 unread, two more than a read takes
    plc.step(1)
    assert stream.poll()["cycle"].tolist() == list(range(16, 30))
    assert stream.gaps[1:] == [Gap(2, PLAIN_READABLE, "ring overrun")]
    assert stream.lost == PLAIN_READABLE - 1 + 2


class LateBytesPlc(BytesPlc):
    """Answers the ring read late: the PLC writes `during` more samples after the count was
    read by name and before the sum read is served (a slow link)."""

    def __init__(self, during: int, **kw: Any) -> None:
        super().__init__(**kw)
        self.during = during
        self.armed = False

    def read(self, name: str) -> Any:
        value = super().read(name)
        if name == "GVL_Ads.nSampleCount" and self.armed:
            self.armed = False
            self.step(self.during)
        return value


@pytest.mark.parametrize("during", [RING_SIZE - 1, RING_SIZE, RING_SIZE + 3, 3 * RING_SIZE + 5])
def test_a_ring_rewritten_whole_before_the_answer_is_counted_once(during: int) -> None:
    """However much the PLC wrote before the late answer, the rows read are only genuine ones
    and every sample is received or lost exactly once, over any number of polls."""
    plc = LateBytesPlc(during, cycle=700)
    stream = SampleStream(plc, TABLE)
    stream.start()
    plc.step(5)
    assert stream.poll()["cycle"].tolist() == list(range(700, 705))
    plc.step(READABLE - 2)  # counts 5..16 are due; the answer comes `during` samples later
    plc.armed = True
    rows = stream.poll()
    genuine = [
        c for c in range(705, 705 + READABLE - 2) if c + RING_SIZE >= 705 + READABLE - 2 + during
    ]
    assert rows["cycle"].tolist() == genuine
    assert stream.lost == READABLE - 2 - len(genuine)
    if stream.lost:
        assert stream.gaps == [Gap(stream.lost, 705, "overwritten while read")]
    for _ in range(6):  # the PLC and the reader carry on at the pace of one batch a poll
        plc.step(READABLE - 4)
        stream.poll()
    assert stream.received + stream.lost == plc.count
    assert not [g for g in stream.gaps if g.reason == "cycle jump"]


def test_a_late_answer_after_an_overrun_still_counts_each_sample_once() -> None:
    plc = LateBytesPlc(2 * RING_SIZE, cycle=0)
    stream = SampleStream(plc, TABLE)
    stream.start()
    plc.step(RING_SIZE + 6)  # an overrun: the newest READABLE are read ...
    plc.armed = True  # ... and all of them are rewritten before the answer
    assert len(stream.poll()) == 0
    assert [g.reason for g in stream.gaps] == ["ring overrun", "overwritten while read"]
    assert stream.lost == RING_SIZE + 6
    plc.step(3)
    rows = stream.poll()  # counts 22..56: an overrun again, the newest READABLE read
    assert rows["cycle"].tolist() == list(range(plc.count - READABLE, plc.count))
    assert stream.received + stream.lost == plc.count
    assert not [g for g in stream.gaps if g.reason == "cycle jump"]


# ---- the count read after the ring, at its edges ----------------------------------------------


class CountAfterPlc(BytesPlc):
    """Answers the sum read with a count of its own choosing (a restart or a very late answer)."""

    def __init__(self, count_after: int, **kw: Any) -> None:
        super().__init__(**kw)
        self.count_after = count_after
        self.armed = False

    def sum_read_bytes(self, requests: list[tuple[int, int, int]]) -> list[bytes]:
        answer = super().sum_read_bytes(requests)
        if self.armed:
            answer[-1] = self.count_after.to_bytes(4, "little")
        return answer


def _read_counts_5_to_16_late(plc: CountAfterPlc | LateBytesPlc) -> tuple[SampleStream, np.ndarray]:
    """Counts 0..4 read, then counts 5..16 in a read whose answer `plc` delays (armed)."""
    stream = SampleStream(plc, TABLE)
    stream.start()
    plc.step(5)
    stream.poll()
    plc.step(12)
    plc.armed = True
    return stream, stream.poll()


@pytest.mark.parametrize(
    ("ahead", "dropped"),
    [(UDINT // 2 - 1, 12), (UDINT // 2, 0), (UDINT // 3 + 10, 12), (UDINT - 1, 0)],
)
def test_a_count_after_the_ring_half_the_modulus_past_it_is_a_count_gone_back(
    ahead: int, dropped: int
) -> None:
    """The count read after a batch of counts 5..16 that lies `ahead` past the count that rewrites
    the batch's first slot (5 + 16): less than 2^31 is a PLC that has written on (every row of
    the batch rewritten), 2^31 or more is the count gone backwards (a restart), not a loss."""
    plc = CountAfterPlc(count_after=(5 + RING_SIZE + ahead) % UDINT, cycle=300)
    stream, rows = _read_counts_5_to_16_late(plc)
    assert len(rows) == 12 - dropped
    assert stream.lost == dropped
    assert stream.gaps == ([Gap(12, 305, "overwritten while read")] if dropped else [])


@pytest.mark.parametrize(("during", "lost"), [(4, 0), (5, 1), (6, 2)])
def test_a_late_answer_just_at_a_whole_ring_drops_exactly_the_rewritten_rows(
    during: int, lost: int
) -> None:
    """Counts 5..16 read, the count then at 17 + `during`: count k's slot holds k + 16 once the
    count passes k + 16, so 4 more samples rewrite nothing, 5 rewrite count 5's slot, 6 two."""
    plc = LateBytesPlc(during, cycle=700)
    stream, rows = _read_counts_5_to_16_late(plc)
    assert rows["cycle"].tolist() == list(range(705 + lost, 717))
    assert stream.lost == lost
    assert stream.gaps == ([Gap(lost, 705, "overwritten while read")] if lost else [])


def test_a_cycle_jump_behind_rows_rewritten_while_read_is_still_counted() -> None:
    plc = RacingPlc(during=7)
    stream = SampleStream(plc, PLAIN)
    stream.start()
    plc.step(10)
    stream.poll()  # cycles 0..9
    plc.step(2)  # cycles 10, 11 (counts 10, 11)
    plc.step(10, skip_cycles=5)  # the PLC skipped 12..16: cycles 17..26 (counts 12..21)
    plc.armed = True  # 7 more during the read: the slots of counts 10, 11, 12 are rewritten
    rows = stream.poll()
    assert rows["cycle"].tolist() == list(range(18, 27))
    # 3 samples overwritten (cycles 10, 11 and 17) and 5 cycles never written: 8 not received,
    # the overwritten ones taken as cycles 10..12, the jump then as the 5 from 13 on
    assert stream.gaps == [Gap(3, 10, "overwritten while read"), Gap(5, 13, "cycle jump")]
    assert stream.lost == 8


@pytest.mark.parametrize("cycle", [500, UDINT - 2])
def test_rows_rewritten_in_the_first_read_are_numbered_from_the_first_row_kept(cycle: int) -> None:
    """No cycle known yet: the overwritten samples are the cycles just before the first row
    kept (from the top of the UDINT range down when that row's cycle has wrapped to 1)."""
    plc = RacingPlc(during=7)
    plc.cycle = cycle
    stream = SampleStream(plc, PLAIN)
    stream.start()
    plc.step(12)  # counts 0..11; 7 more during the read rewrite the slots of counts 0..2
    plc.armed = True
    rows = stream.poll()
    assert rows["cycle"].tolist() == [(cycle + k) % UDINT for k in range(3, 12)]
    assert stream.gaps == [Gap(3, cycle, "overwritten while read")]


def test_a_whole_first_read_rewritten_has_no_first_cycle() -> None:
    plc = LateBytesPlc(2 * RING_SIZE, cycle=0)
    stream = SampleStream(plc, TABLE)
    stream.start()
    plc.step(RING_SIZE + 6)
    plc.armed = True
    assert len(stream.poll()) == 0
    assert stream.gaps == [
        Gap(RING_SIZE + 6 - READABLE, -1, "ring overrun"),
        Gap(READABLE, -1, "overwritten while read"),
    ]


def test_a_count_symbol_that_is_not_a_udint_is_refused() -> None:
    class WideCount(BytesPlc):
        def locate(self, name: str) -> Location:
            if name == "GVL_Ads.nSampleCount":
                return Location(GROUP, 8, 8, "ULINT")
            return super().locate(name)

    with pytest.raises(ValueError) as err:
        SampleStream(WideCount(), TABLE)
    assert str(err.value) == "GVL_Ads.nSampleCount is 8 bytes, not a UDINT's 4"
