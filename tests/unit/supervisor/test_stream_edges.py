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

TABLE = load_declarations()
ST_SAMPLE = numpy_dtype(TABLE, "ST_Sample")
RING_SIZE = 16
READABLE = 14  # all but the ring's oldest eighth, after an overrun
GROUP, OFFSET = 0x4040, 1000  # where the ring lies in the target's memory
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
        return Location(GROUP, 8, 4, "UDINT")

    def sum_read_bytes(self, requests: list[tuple[int, int, int]]) -> list[bytes]:
        self.requests.append(requests)
        raw = self.ring.tobytes()
        return [raw[off - OFFSET : off - OFFSET + n] for g, off, n in requests if g == GROUP]


def test_a_batch_that_wraps_round_the_ring_is_two_byte_ranges_in_one_read() -> None:
    plc = BytesPlc()
    stream = SampleStream(plc, TABLE)
    stream.start()
    plc.step(12)
    assert stream.poll()["cycle"].tolist() == list(range(12))
    e = ST_SAMPLE.itemsize
    assert plc.requests == [[(GROUP, OFFSET, 12 * e)]]
    plc.step(7)  # slots 12..15, then 0..2
    rows = stream.poll()
    assert plc.requests[-1] == [(GROUP, OFFSET + 12 * e, 4 * e), (GROUP, OFFSET, 3 * e)]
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
