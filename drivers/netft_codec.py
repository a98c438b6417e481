"""ATI Net F/T RDT codec: pure functions and records, no sockets (the client is drivers/netft.py).

Wire (big endian, facts in PROTOCOLS.md "ATI Net F/T")::

    request  (8 B)   >HHI  header 0x1234 | command | sample count (0 = endless)
    record   (36 B)  >IIIiiiiii  rdt_sequence | ft_sequence | status | Fx Fy Fz Tx Ty Tz (counts)
    datagram         one record (real-time mode) or N records back to back (buffered mode)

Scale: force = counts / cfgcpf, torque = counts / cfgcpt, in the box's units (scfgfu/scfgtu),
all read from ``netftapi2.xml``, converted here to N and N·m. Status words are classified with
saturation first. ``SequenceTracker`` counts loss, reordering and duplication from
``rdt_sequence`` modulo 2^32.
"""

from __future__ import annotations

import enum
import struct
import xml.etree.ElementTree as ET
from collections import deque
from dataclasses import dataclass

RDT_PORT = 49152
HTTP_PORT = 80
RDT_HEADER = 0x1234
_REQUEST = struct.Struct(">HHI")
_RECORD = struct.Struct(">IIIiiiiii")
RECORD_SIZE = _RECORD.size  # 36
_U32 = 1 << 32
_HALF = 1 << 31

STATUS_ERROR = 1 << 31  # error summary
STATUS_SATURATION = 1 << 17  # a gauge saturated, or an A/D error
STATUS_MONITOR_LATCH = 1 << 16  # a threshold monitor latched
STATUS_LATCH_ONLY = STATUS_ERROR | STATUS_MONITOR_LATCH  # 0x80010000: a warning, not a fault

# Units the box reports (scfgfu / scfgtu), keyed without case, spaces or hyphens: SI factor.
_FORCE_UNITS = {
    "n": 1.0,
    "kn": 1e3,
    "lbf": 4.4482216152605,
    "klbf": 4448.2216152605,
    "kgf": 9.80665,
    "gf": 9.80665e-3,
}
_TORQUE_UNITS = {
    "nm": 1.0,
    "nmm": 1e-3,
    "knm": 1e3,
    "lbfin": 0.1129848290276167,
    "lbfft": 1.3558179483314004,
    "kgfcm": 0.0980665,
    "gfcm": 9.80665e-5,
}


class NetFtError(Exception):
    """A Net F/T problem: bad bytes, a bad calibration document, no answer from the box."""


class Command(enum.IntEnum):
    """RDT request commands."""

    STOP = 0x0000
    START_REALTIME = 0x0002
    START_BUFFERED = 0x0003
    RESET_LATCH = 0x0041
    SET_BIAS = 0x0042  # software bias: global on the box, and never acknowledged


class StatusKind(enum.Enum):
    HEALTHY = "healthy"
    SATURATED = "saturated"  # checked first: the reading is clipped and must not be used
    ERROR = "error"
    WARNING = "warning"  # monitor latch only (0x80010000) or bits without the error summary


@dataclass(frozen=True, slots=True)
class Status:
    word: int
    kind: StatusKind

    @property
    def ok(self) -> bool:
        """The reading may be used (healthy or a warning)."""
        return self.kind in (StatusKind.HEALTHY, StatusKind.WARNING)

    def describe(self) -> str:
        text = {
            StatusKind.HEALTHY: "healthy",
            StatusKind.SATURATED: "saturation or A/D error (bit 17): the reading is clipped",
            StatusKind.ERROR: "error (bit 31 set): see the box's web page for the cause",
            StatusKind.WARNING: "warning: monitor latch"
            if self.word == STATUS_LATCH_ONLY
            else "warning: status bits without the error summary",
        }[self.kind]
        return f"0x{self.word:08X} {text}"


def decode_status(word: int) -> Status:
    """Classify a status word; saturation is tested before the error summary it comes with."""
    if not 0 <= word < _U32:
        raise NetFtError(f"status word {word} is not a 32-bit unsigned value")
    if word == 0:
        return Status(word, StatusKind.HEALTHY)
    if word & STATUS_SATURATION:
        return Status(word, StatusKind.SATURATED)
    if word == STATUS_LATCH_ONLY or not word & STATUS_ERROR:
        return Status(word, StatusKind.WARNING)
    return Status(word, StatusKind.ERROR)


@dataclass(frozen=True, slots=True)
class RdtRecord:
    """One RDT record as sent: sequences, status word and six values in counts."""

    rdt_sequence: int
    ft_sequence: int
    status: int
    counts: tuple[int, int, int, int, int, int]  # Fx Fy Fz Tx Ty Tz


def encode_request(command: Command | int, sample_count: int = 0) -> bytes:
    if not 0 <= sample_count < _U32:
        raise NetFtError(f"sample count {sample_count} does not fit 32 bits (0 = endless)")
    return _REQUEST.pack(RDT_HEADER, int(command), sample_count)


def decode_request(data: bytes) -> tuple[int, int]:
    """(command, sample count) of an 8-byte request; the header must be 0x1234."""
    if len(data) != _REQUEST.size:
        raise NetFtError(f"an RDT request has 8 bytes, got {len(data)}")
    header, command, count = _REQUEST.unpack(data)
    if header != RDT_HEADER:
        raise NetFtError(f"RDT request header 0x{header:04X}, expected 0x{RDT_HEADER:04X}")
    return command, count


def encode_records(records: list[RdtRecord]) -> bytes:
    return b"".join(
        _RECORD.pack(r.rdt_sequence, r.ft_sequence, r.status, *r.counts) for r in records
    )


def decode_records(data: bytes) -> list[RdtRecord]:
    """The records of one datagram (one in real-time mode, several in buffered mode)."""
    if not data or len(data) % RECORD_SIZE:
        raise NetFtError(
            f"an RDT datagram holds whole 36-byte records, got {len(data)} bytes "
            "(is something else sending to this port?)"
        )
    return [
        RdtRecord(v[0], v[1], v[2], (v[3], v[4], v[5], v[6], v[7], v[8]))
        for v in _RECORD.iter_unpack(data)
    ]


@dataclass(frozen=True, slots=True)
class Calibration:
    """The scale of the counts, from netftapi2.xml, with the factors to N and N·m."""

    counts_per_force: float  # cfgcpf: counts per force unit
    counts_per_torque: float  # cfgcpt: counts per torque unit
    force_unit: str  # scfgfu as the box names it
    torque_unit: str  # scfgtu
    n_per_force_unit: float
    nm_per_torque_unit: float
    serial: str = ""
    rdt_rate_hz: float | None = None  # comrdtrate
    rdt_buffer_size: int | None = None  # comrdtbsiz: records per datagram in buffered mode

    def force_n(self, counts: int) -> float:
        return counts / self.counts_per_force * self.n_per_force_unit

    def torque_nm(self, counts: int) -> float:
        return counts / self.counts_per_torque * self.nm_per_torque_unit


def _unit_factor(name: str, table: dict[str, float], what: str) -> float:
    key = name.replace("-", "").replace(" ", "").replace("·", "").lower()
    if key not in table:
        raise NetFtError(f"netftapi2.xml: unknown {what} unit {name!r} (known: {sorted(table)})")
    return table[key]


def parse_calibration(xml_text: str | bytes) -> Calibration:
    """Read cfgcpf, cfgcpt, scfgfu, scfgtu (and serial, RDT rate, buffer size if present)."""
    try:
        root = ET.fromstring(xml_text)
    except ET.ParseError as exc:
        raise NetFtError(f"netftapi2.xml is not XML: {exc}") from exc

    def text(tag: str, required: bool = True) -> str:
        el = root.find(f".//{tag}")
        value = (el.text or "").strip() if el is not None else ""
        if required and not value:
            raise NetFtError(f"netftapi2.xml has no <{tag}>: is this a Net F/T?")
        return value

    def positive(tag: str) -> float:
        raw = text(tag)
        try:
            value = float(raw)
        except ValueError:
            raise NetFtError(f"netftapi2.xml: <{tag}> {raw!r} is not a number") from None
        if not value > 0.0:
            raise NetFtError(f"netftapi2.xml: <{tag}> must be > 0, got {raw!r}")
        return value

    def optional_number(tag: str) -> float | None:
        raw = text(tag, required=False)
        try:
            return float(raw) if raw else None
        except ValueError:
            raise NetFtError(f"netftapi2.xml: <{tag}> {raw!r} is not a number") from None

    fu, tu = text("scfgfu"), text("scfgtu")
    bsiz = optional_number("comrdtbsiz")
    return Calibration(
        counts_per_force=positive("cfgcpf"),
        counts_per_torque=positive("cfgcpt"),
        force_unit=fu,
        torque_unit=tu,
        n_per_force_unit=_unit_factor(fu, _FORCE_UNITS, "force"),
        nm_per_torque_unit=_unit_factor(tu, _TORQUE_UNITS, "torque"),
        serial=text("setserial", required=False),
        rdt_rate_hz=optional_number("comrdtrate"),
        rdt_buffer_size=int(bsiz) if bsiz else None,
    )


@dataclass(frozen=True, slots=True)
class Reading:
    """A record in SI units."""

    rdt_sequence: int
    ft_sequence: int
    status: Status
    force_n: tuple[float, float, float]
    torque_nm: tuple[float, float, float]
    received_ns: int  # time.monotonic_ns() when its datagram arrived


def to_reading(record: RdtRecord, cal: Calibration, received_ns: int = 0) -> Reading:
    c = record.counts
    return Reading(
        record.rdt_sequence,
        record.ft_sequence,
        decode_status(record.status),
        (cal.force_n(c[0]), cal.force_n(c[1]), cal.force_n(c[2])),
        (cal.torque_nm(c[3]), cal.torque_nm(c[4]), cal.torque_nm(c[5])),
        received_ns,
    )


class SequenceTracker:
    """Exact loss / reordering / duplication accounting from rdt_sequence, modulo 2^32.

    A sequence ahead of the newest (by less than 2^31) opens a gap: the skipped numbers are
    *missing*. A number behind the newest is *reordered* if it was missing, else a *duplicate*.
    Missing numbers older than ``window`` records count as lost for good, and so do gaps wider
    than the window. ``lost`` is every number still missing.
    """

    def __init__(self, window: int = 65536) -> None:
        self.window = window
        self.unique = 0  # records delivered once
        self.duplicates = 0
        self.reordered = 0
        self._newest: int | None = None
        self._oldest = 0  # the oldest sequence seen: a late one behind it opens a gap too
        self._missing: set[int] = set()
        self._missing_order: deque[int] = deque()
        self._expired = 0  # missing numbers that fell out of the window
        self._seen: set[int] = set()
        self._seen_order: deque[int] = deque()

    @property
    def lost(self) -> int:
        return self._expired + len(self._missing)

    @property
    def newest(self) -> int | None:
        return self._newest

    def accept(self, seq: int) -> bool:
        """Account for one record; True if it is new (deliver it), False for a duplicate."""
        seq %= _U32
        if self._newest is None:
            self._newest = self._oldest = seq
            self._remember(seq)
            return True
        ahead = (seq - self._newest) % _U32
        if ahead == 0 or (ahead >= _HALF and seq in self._seen):
            self.duplicates += 1
            return False
        if ahead < _HALF:
            skipped = ahead - 1
            if skipped > self.window:
                self._expired += skipped
            else:
                for k in range(1, ahead):
                    self._add_missing((self._newest + k) % _U32)
            self._newest = seq
        elif seq in self._missing:
            self._missing.discard(seq)
            self.reordered += 1
        elif 0 < (self._oldest - seq) % _U32 < _HALF:  # older than the first one seen
            before = (self._oldest - seq) % _U32 - 1
            if before > self.window:
                self._expired += before
            else:
                for k in range(1, before + 1):
                    self._add_missing((seq + k) % _U32)
            self._oldest = seq
            self.reordered += 1
        else:  # it was given up as lost when it fell out of the window: a late arrival
            self.reordered += 1
            self._expired = max(0, self._expired - 1)
        self._remember(seq)
        return True

    def lost_against(self, expected: int) -> int:
        """Loss when the box was asked for ``expected`` records: it includes the first and last
        ones, which sequence gaps alone cannot see."""
        return max(self.lost, expected - self.unique)

    def _add_missing(self, seq: int) -> None:
        self._missing.add(seq)
        self._missing_order.append(seq)
        while len(self._missing_order) > self.window:
            old = self._missing_order.popleft()
            if old in self._missing:
                self._missing.discard(old)
                self._expired += 1

    def _remember(self, seq: int) -> None:
        self.unique += 1
        self._seen.add(seq)
        self._seen_order.append(seq)
        if len(self._seen_order) > self.window:
            self._seen.discard(self._seen_order.popleft())
        # drop stale entries of the missing queue that were filled (keeps it bounded)
        while self._missing_order and self._missing_order[0] not in self._missing:
            self._missing_order.popleft()
