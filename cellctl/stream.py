"""The PLC's sample ring read out in batches, every sample accounted for (plc/README.md, "Samples").

Every PLC cycle writes ``GVL_Ads.aSamples[n MOD size]`` and then ``nSampleCount := n + 1``. A
reader that last saw count ``c0`` and now sees ``c1`` reads ``c1 - c0`` samples (modulo 2^32); more
than the ring holds means the oldest were overwritten: they are counted as lost and reported as a
gap, never silently skipped. The cycle numbers of the samples are checked for continuity too, so
a PLC restart or a skipped range shows up as a gap with its cycle numbers.

Over ADS the ring is read as byte ranges of the symbol's area in one sum read (decoded with numpy
from the layout the target declares); through a plain read-by-name target (the in-process cell)
element by element. Either way the result is rows of ``cellctl.samples.SAMPLE_DTYPE``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from cellctl.contract import UDINT_MODULO, SymbolIO
from cellctl.samples import SAMPLE_DTYPE, SAMPLE_FIELDS
from drivers.ads_symbols import Location, numpy_dtype
from drivers.plc_types import PlcTypeTable

RING = "GVL_Ads.aSamples"
COUNT = "GVL_Ads.nSampleCount"
SIZE = "GVL_Ads.nSampleBufferSize"
# The share of the ring left unread at its old end after an overrun (256 of 2048 samples): the
# PLC may write that many cycles while a read is under way without rewriting a slot being read.
OVERWRITE_MARGIN_SHARE = 1 / 8


@runtime_checkable
class ByteRangeIO(Protocol):
    """A target that reads byte ranges in one round trip (``drivers.ads_session.AdsSession``)."""

    def locate(self, name: str) -> Location: ...
    def sum_read_bytes(self, requests: list[tuple[int, int, int]]) -> list[bytes]: ...


@dataclass(frozen=True)
class Gap:
    """Samples that were not received: how many, from which cycle, and why."""

    lost: int
    first_cycle: int  # cycle number of the first missing sample (PLC cycle count)
    reason: str  # "ring overrun" (read too late), "cycle jump" (the PLC skipped or restarted)


class SampleStream:
    """New samples since the last poll, as ``SAMPLE_DTYPE`` rows; gaps counted in ``lost``."""

    def __init__(
        self,
        io: SymbolIO,
        types: PlcTypeTable,
        *,
        on_gap: Callable[[Gap], None] | None = None,
    ) -> None:
        self.io = io
        self.types = types
        self.on_gap = on_gap
        self.size = int(io.read(SIZE))
        self.received = 0
        self.lost = 0
        self.gaps: list[Gap] = []
        self._next: int | None = None  # nSampleCount of the next sample to read
        self._next_cycle: int | None = None
        self._fast = isinstance(io, ByteRangeIO)
        if self._fast:
            self._ring = io.locate(RING)  # type: ignore[attr-defined]
            self._count = io.locate(COUNT)  # type: ignore[attr-defined]
            self._plc_dtype = numpy_dtype(types, "ST_Sample")
            self._element = self._plc_dtype.itemsize
            if self._ring.size != self._element * self.size:
                raise ValueError(
                    f"{RING} is {self._ring.size} bytes, not {self.size} x {self._element}: "
                    "the PLC's declarations and its symbol table disagree"
                )

    def start(self) -> None:
        """Read from the samples written from now on."""
        self._next = int(self.io.read(COUNT))
        self._next_cycle = None

    def poll(self) -> np.ndarray:
        """The samples written since the last poll (at most one ring's worth)."""
        if self._next is None:
            self.start()
        assert self._next is not None
        count = int(self.io.read(COUNT))
        new = (count - self._next) % UDINT_MODULO
        if new >= UDINT_MODULO // 2:  # the count went backwards: the PLC restarted
            self._next = count
            self._next_cycle = None
            return np.zeros(0, dtype=SAMPLE_DTYPE)
        readable = self.size - int(self.size * OVERWRITE_MARGIN_SHARE)
        if new > readable:
            # The oldest slots are being overwritten while we read: take the newest part only.
            skipped = new - readable
            self._next = (count - readable) % UDINT_MODULO
            first = self._next_cycle if self._next_cycle is not None else -1
            self._gap(Gap(skipped, first, "ring overrun"))
            if self._next_cycle is not None:
                self._next_cycle = (self._next_cycle + skipped) % UDINT_MODULO
            new = readable
        rows = self._read(self._next, new)
        self._next = count
        if len(rows):
            rows = self._drop_overwritten(rows)
            self._check_cycles(rows)
        self.received += len(rows)
        return rows

    def _drop_overwritten(self, rows: np.ndarray) -> np.ndarray:
        """Rows whose slot the PLC rewrote during the read hold a sample newer than the newest
        row read (which is always genuine): the samples that were there are gone."""
        ahead = (rows["cycle"].astype(np.int64) - int(rows["cycle"][-1])) % UDINT_MODULO
        newer = (ahead > 0) & (ahead < UDINT_MODULO // 2)
        if not bool(newer.any()):
            return rows
        kept = rows[~newer]
        bad = int(np.count_nonzero(newer))
        first_bad = (int(kept["cycle"][0]) - bad) % UDINT_MODULO
        self._gap(Gap(bad, first_bad, "overwritten while read"))
        if self._next_cycle is not None:
            self._next_cycle = int(kept["cycle"][0])  # accounted above, not again as a jump
        return kept

    def _check_cycles(self, rows: np.ndarray) -> None:
        cycles = rows["cycle"].astype(np.int64)
        expected = self._next_cycle
        if expected is not None and int(cycles[0]) != expected:
            jump = (int(cycles[0]) - expected) % UDINT_MODULO
            if jump < UDINT_MODULO // 2:
                self._gap(Gap(jump, expected, "cycle jump"))
        steps = np.diff(cycles) % UDINT_MODULO
        for i in np.flatnonzero(steps != 1):
            jump = int(steps[i]) - 1
            if 0 < jump < UDINT_MODULO // 2:
                self._gap(Gap(jump, (int(cycles[i]) + 1) % UDINT_MODULO, "cycle jump"))
        self._next_cycle = (int(cycles[-1]) + 1) % UDINT_MODULO

    def _gap(self, gap: Gap) -> None:
        self.lost += gap.lost
        self.gaps.append(gap)
        if self.on_gap is not None:
            self.on_gap(gap)

    # ---- reading ---------------------------------------------------------------------------------
    def _read(self, first: int, n: int) -> np.ndarray:
        if n == 0:
            return np.zeros(0, dtype=SAMPLE_DTYPE)
        start = first % self.size
        spans = [(start, min(n, self.size - start))]
        if spans[0][1] < n:
            spans.append((0, n - spans[0][1]))
        if self._fast:
            return self._read_bytes(spans)
        out = np.zeros(n, dtype=SAMPLE_DTYPE)
        k = 0
        for begin, length in spans:
            for idx in range(begin, begin + length):
                _fill(out, k, self.io.read(f"{RING}[{idx}]"))
                k += 1
        return out

    def _read_bytes(self, spans: list[tuple[int, int]]) -> np.ndarray:
        g, o, e = self._ring.index_group, self._ring.index_offset, self._element
        reads = [(g, o + begin * e, length * e) for begin, length in spans]
        data = b"".join(self.io.sum_read_bytes(reads))  # type: ignore[attr-defined]
        plc = np.frombuffer(data, dtype=self._plc_dtype)
        return to_rows(plc)


def to_rows(plc: np.ndarray) -> np.ndarray:
    """``ST_Sample`` records (a numpy array with the PLC's member names) as ``SAMPLE_DTYPE``."""
    out = np.zeros(len(plc), dtype=SAMPLE_DTYPE)
    names = plc.dtype.names or ()
    for field, member in SAMPLE_FIELDS.items():
        out[field] = plc[member] if member in names else np.nan
    return out


def _fill(out: np.ndarray, k: int, sample: dict[str, Any]) -> None:
    for field, member in SAMPLE_FIELDS.items():
        out[field][k] = sample.get(member, np.nan)
