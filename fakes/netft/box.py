"""The Net F/T box without sockets: RDT requests in, datagrams out, with injectable wire faults.

The box keeps its own encoding of the wire (``>HHI`` requests, ``>IIIiiiiii`` records, PROTOCOLS.md
"ATI Net F/T"), written apart from the client's codec so that a mistake on one side shows up as a
failing test instead of cancelling out.

Faults act on datagrams, numbered from 0 at every start request: ``drop`` (never sent),
``duplicate`` (sent twice in a row), ``reorder`` (held back and sent after the next datagram that
is sent), plus seeded random rates of each. ``saturate`` clips the values to the sensor's range and
sets the saturation status; ``status_word`` forces a status word on every record. The box counts
what it did (``WireStats``), the ground truth a client's accounting is tested against.
"""

from __future__ import annotations

import random
import struct
import threading
from dataclasses import dataclass, field

from fakes.netft.sources import Source

HEADER = 0x1234
CMD_STOP = 0x0000
CMD_START_REALTIME = 0x0002
CMD_START_BUFFERED = 0x0003
CMD_RESET_LATCH = 0x0041
CMD_SET_BIAS = 0x0042
STATUS_ERROR = 0x80000000
STATUS_SATURATION = 0x00020000
_REQUEST = struct.Struct(">HHI")
_RECORD = struct.Struct(">IIIiiiiii")
_U32 = 1 << 32
_I32_MAX = (1 << 31) - 1


@dataclass
class WireFaults:
    drop: set[int] = field(default_factory=set)  # datagram numbers never sent
    duplicate: set[int] = field(default_factory=set)  # sent twice
    reorder: set[int] = field(default_factory=set)  # sent after the next datagram
    drop_rate: float = 0.0  # probability per datagram, from the seeded generator
    duplicate_rate: float = 0.0
    reorder_rate: float = 0.0
    seed: int = 1
    saturate: bool = False  # clip to the range, status 0x80020000
    status_word: int | None = None  # forced status word on every record


@dataclass
class WireStats:
    """What the box did since the last start request (records, not datagrams)."""

    produced: int = 0  # records made (each exactly once)
    sent: int = 0  # records put on the wire, duplicates included
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0
    datagrams: int = 0  # datagrams handed to the transport


@dataclass
class StreamState:
    active: bool = False
    buffered: bool = False
    remaining: int | None = None  # None = endless
    datagram_index: int = 0


class NetFtBox:
    """One box: its stream state, bias, sequence counter and faults. Thread-safe."""

    def __init__(
        self,
        source: Source,
        *,
        rdt_rate_hz: float = 1000.0,
        buffer_size: int = 40,
        initial_rdt_sequence: int = 0,
        serial: str = "FT-FAKE-0001",
        faults: WireFaults | None = None,
    ) -> None:
        if rdt_rate_hz <= 0.0 or buffer_size < 1:
            raise ValueError("rdt_rate_hz must be > 0 and buffer_size >= 1")
        self.source = source
        self.rdt_rate_hz = rdt_rate_hz
        self.buffer_size = buffer_size
        self.serial = serial
        self.faults = faults or WireFaults()
        self.stats = WireStats()
        self.stream = StreamState()
        self.requests: list[tuple[int, int]] = []  # every valid request: (command, count)
        self.rejected = 0  # datagrams that were not a valid request
        self._rdt_sequence = initial_rdt_sequence % _U32
        self._bias = (0, 0, 0, 0, 0, 0)
        self._held: bytes | None = None
        self._held_records = 0
        self._held_is_late_copy = False
        self._rng = random.Random(self.faults.seed)
        self._lock = threading.Lock()

    # -- requests ------------------------------------------------------------------------------
    def handle_request(self, data: bytes) -> None:
        """Apply one request datagram; a malformed one is counted and ignored, as the box does."""
        if len(data) != _REQUEST.size:
            self.rejected += 1
            return
        header, command, count = _REQUEST.unpack(data)
        if header != HEADER:
            self.rejected += 1
            return
        with self._lock:
            self.requests.append((command, count))
            if command in (CMD_START_REALTIME, CMD_START_BUFFERED):
                self.stream = StreamState(True, command == CMD_START_BUFFERED, count or None)
                self.stats = WireStats()
                self._held, self._held_records = None, 0
                self._rng = random.Random(self.faults.seed)
            elif command == CMD_STOP:
                self.stream.active = False
                self._held, self._held_records = None, 0
            elif command == CMD_SET_BIAS:
                counts, _status, _ft = self.source.sample()
                self._bias = counts
            elif command == CMD_RESET_LATCH:
                pass  # the fake has no threshold monitors to latch
            else:
                self.rejected += 1

    @property
    def records_per_datagram(self) -> int:
        return self.buffer_size if self.stream.buffered else 1

    # -- producing -----------------------------------------------------------------------------
    def next_datagrams(self) -> list[bytes]:
        """The wire output of the next datagram's worth of records (0, 1 or 2 datagrams after
        faults); [] when not streaming."""
        with self._lock:
            st = self.stream
            if not st.active:
                return []
            n = self.records_per_datagram
            if st.remaining is not None:
                n = min(n, st.remaining)
                st.remaining -= n
                if st.remaining == 0:
                    st.active = False
            payload = b"".join(self._record() for _ in range(n))
            self.stats.produced += n
            out = self._apply_faults(st.datagram_index, payload, n)
            st.datagram_index += 1
            if not st.active and self._held is not None:  # the stream ends: flush in order
                out.append(self._held)
                self.stats.sent += self._held_records
                self._held, self._held_records = None, 0
            self.stats.datagrams += len(out)
            return out

    def _apply_faults(self, index: int, payload: bytes, n: int) -> list[bytes]:
        f, s, rng = self.faults, self.stats, self._rng
        drop = index in f.drop or (f.drop_rate > 0.0 and rng.random() < f.drop_rate)
        dup = index in f.duplicate or (f.duplicate_rate > 0.0 and rng.random() < f.duplicate_rate)
        hold = index in f.reorder or (f.reorder_rate > 0.0 and rng.random() < f.reorder_rate)
        if drop:
            s.dropped += n
            return []
        out = [payload, payload] if dup else [payload]
        if dup:
            s.duplicated += n
        if hold and self._held is None:
            self._held, self._held_records = payload, n
            # duplicated and held: one copy goes out now, the other later (a late duplicate,
            # not a reordered record: the receiver has it already)
            self._held_is_late_copy = dup
            s.sent += n if dup else 0
            return out[1:]
        s.sent += len(out) * n
        if self._held is not None:  # the held datagram goes out after this one
            out.append(self._held)
            s.sent += self._held_records
            if not self._held_is_late_copy:
                s.reordered += self._held_records
            self._held, self._held_records = None, 0
        return out

    def _record(self) -> bytes:
        counts, status, ft_sequence = self.source.sample()
        values = [c - b for c, b in zip(counts, self._bias, strict=True)]
        f = self.faults
        if f.saturate:
            top = self.source.range_counts()
            values = [max(-t, min(t, v)) for v, t in zip(values, top, strict=True)]
            values[0] = top[0]  # a lateral axis saturates first: Fx stands at its limit
            status = STATUS_ERROR | STATUS_SATURATION
        if f.status_word is not None:
            status = f.status_word
        values = [max(-_I32_MAX - 1, min(_I32_MAX, v)) for v in values]
        seq = self._rdt_sequence
        self._rdt_sequence = (seq + 1) % _U32
        return _RECORD.pack(seq, ft_sequence % _U32, status % _U32, *values)

    # -- calibration document ------------------------------------------------------------------
    def netftapi2_xml(self) -> str:
        src = self.source
        ranges = ",".join(f"{r:g}" for r in src.range_si())
        return (
            '<?xml version="1.0" encoding="utf-8"?>\n<netft>'
            f"<setserial>{self.serial}</setserial>"
            f"<cfgcpf>{src.counts_per_force:g}</cfgcpf><cfgcpt>{src.counts_per_torque:g}</cfgcpt>"
            f"<scfgfu>{src.force_unit}</scfgfu><scfgtu>{src.torque_unit}</scfgtu>"
            f"<comrdtrate>{self.rdt_rate_hz:g}</comrdtrate><comrdtbsiz>{self.buffer_size}</comrdtbsiz>"
            f"<cfgmr>{ranges}</cfgmr></netft>\n"
        )
