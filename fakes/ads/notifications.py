"""Device notifications of the fake PLC port: registrations, sampling at cycle boundaries, batching.

The clock calls ``collect`` after every PLC cycle while it holds the runtime lock, so every sample
is a consistent cycle-boundary snapshot; the frames it builds are encoded and queued by the
callable it returns, which the clock runs after releasing the lock. A subscription is due every
``cycle time`` of PLC time (every cycle when 0). Server-cycle subscriptions send every due sample,
on-change ones only when the bytes differ from the last sent sample (the first sample is always
sent, as TwinCAT does). Samples wait in a per-client batch until holding them one more cycle
would exceed the max delay of one of them, so one frame carries several stamps; a max delay below
one cycle (0 included) sends at the end of the same cycle.

Cost per cycle: subscriptions to the same bytes share one *region*, read once per cycle. When a
region's bytes did not change, its on-change subscriptions are not looked at, so a thousand
subscriptions to a quiet variable cost one small read; work grows with the data that changed and
with the server-cycle subscriptions that are due. Counts are bounded per connection and in total,
and so are the distinct bytes read per cycle (beyond: ADS 0x70A, no memory; one subscription is
at most 64 KiB, beyond: 0x705), so no client can make sampling outgrow the PLC cycle.

Frames go FROM the server's NetId and the PLC port the subscription was made to, TO the client's
NetId and port that made it, with exactly the registered length: AdsLib drops anything else.
Queueing is ``Connection.send``, which never blocks the clock.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field

from fakes.ads.codec import AddNotificationRequest, AmsHeader, encode_packet
from fakes.ads.constants import (
    ADSERR_DEVICE_INVALIDSIZE,
    ADSERR_DEVICE_NOMEMORY,
    ADSERR_DEVICE_NOTIFYHNDINVALID,
    ADSERR_DEVICE_TRANSMODENOTSUPP,
    STATE_FLAGS_REQUEST,
    Command,
    TransMode,
)
from fakes.ads.stream import Stamp, encode_notification
from fakes.ads.transport import Connection
from fakes.softplc.tables import ImageError

ON_CHANGE_MODES = frozenset({TransMode.SERVERONCHA, TransMode.SERVERONCHA2})
CYCLIC_MODES = frozenset({TransMode.SERVERCYCLE, TransMode.SERVERCYCLE2})
MAX_BATCH_BYTES = 64 * 1024  # flush a batch early rather than build huge frames
MAX_NOTIFICATION_BYTES = 64 * 1024  # a larger registered length is refused (0x705)
MAX_PER_CONNECTION = 500  # subscriptions one connection may hold (then 0x70A)
MAX_TOTAL = 2000  # subscriptions all connections together may hold (then 0x70A)
MAX_SAMPLED_BYTES = 256 * 1024  # distinct bytes sampled per cycle, all regions (then 0x70A)
_NS_PER_100NS = 100

Deferred = Callable[[], None]
_BatchKey = tuple[int, bytes, int]


@dataclass(frozen=True)
class Source:
    """What a subscription samples: equal keys share one read per cycle."""

    key: Hashable
    read: Callable[[], bytes]


# (index group, index offset, length) -> the source to sample; raises ImageError (with its code)
Resolver = Callable[[int, int, int], Source]


@dataclass(eq=False)
class Subscription:
    handle: int
    conn: Connection
    client_net_id: bytes
    client_port: int
    source_key: Hashable
    length: int
    on_change: bool
    cycle_ns: int
    max_delay_ns: int
    next_due_ns: int | None = None
    last_data: bytes | None = None


@dataclass(eq=False)
class _Region:
    read: Callable[[], bytes]
    length: int
    on_change: dict[int, Subscription] = field(default_factory=dict)
    cyclic: dict[int, Subscription] = field(default_factory=dict)
    last: bytes | None = None
    stale: set[int] = field(default_factory=set)  # on-change handles not yet sent ``last``


@dataclass
class _Batch:
    conn: Connection
    header: AmsHeader
    stamps: list[Stamp] = field(default_factory=list)
    deadline_ns: int = 0
    size_bytes: int = 0


@dataclass
class NotificationStats:
    samples_sent: int = 0
    frames_sent: int = 0
    frames_dropped: int = 0  # frames a full client queue refused (the client was disconnected)
    refused_full: int = 0  # registrations refused with 0x70A (a per-connection or total cap)
    region_reads: int = 0  # reads of subscribed bytes (one per region and cycle)
    checks: int = 0  # subscriptions looked at while sampling (the work beyond the reads)


def _is_due(sub: Subscription, now_ns: int) -> bool:
    """Whether ``sub`` samples at ``now_ns``; advances it on its own grid when it does."""
    if sub.next_due_ns is not None and now_ns < sub.next_due_ns:
        return False
    if sub.next_due_ns is None or sub.cycle_ns == 0:
        sub.next_due_ns = now_ns + sub.cycle_ns
    else:
        # Stay on the subscription's grid (a 10 ms subscription samples every 10 ms) without
        # walking it step by step after a long quiet spell.
        missed = (now_ns - sub.next_due_ns) // sub.cycle_ns + 1
        sub.next_due_ns += missed * sub.cycle_ns
    return True


class NotificationManager:
    """All notification subscriptions of one AMS port of the fake target."""

    def __init__(
        self,
        server_net_id: bytes,
        server_port: int,
        resolve: Resolver,
        max_per_connection: int = MAX_PER_CONNECTION,
        max_total: int = MAX_TOTAL,
    ) -> None:
        self._resolve = resolve
        self._net_id = server_net_id
        self._port = server_port
        self.max_per_connection = max_per_connection
        self.max_total = max_total
        self._subs: dict[int, Subscription] = {}
        self._per_conn: dict[int, int] = {}
        self._regions: dict[Hashable, _Region] = {}
        self._sampled_bytes = 0  # sum of the regions' lengths: what one cycle reads
        self._handles = itertools.count(1)
        self._batches: dict[_BatchKey, _Batch] = {}
        self._last_time_ns: int | None = None
        self.stats = NotificationStats()

    def __len__(self) -> int:
        return len(self._subs)

    def add(
        self, conn: Connection, client_net_id: bytes, client_port: int, req: AddNotificationRequest
    ) -> tuple[int, int]:
        """Register; returns (ADS result, handle). Caller holds the runtime lock."""
        if req.trans_mode not in ON_CHANGE_MODES | CYCLIC_MODES:
            return ADSERR_DEVICE_TRANSMODENOTSUPP, 0
        if not 0 < req.length <= MAX_NOTIFICATION_BYTES:
            return ADSERR_DEVICE_INVALIDSIZE, 0
        if (
            len(self._subs) >= self.max_total
            or self._per_conn.get(conn.id, 0) >= self.max_per_connection
        ):
            self.stats.refused_full += 1
            return ADSERR_DEVICE_NOMEMORY, 0
        try:
            # Validates group, offset and size exactly as a read would; symbol handles resolve
            # to memory once, at registration, as in TwinCAT.
            source = self._resolve(req.index_group, req.index_offset, req.length)
        except ImageError as exc:
            return exc.ads_error, 0
        new_region = source.key not in self._regions
        if new_region and self._sampled_bytes + req.length > MAX_SAMPLED_BYTES:
            self.stats.refused_full += 1
            return ADSERR_DEVICE_NOMEMORY, 0
        handle = next(self._handles)
        on_change = req.trans_mode in ON_CHANGE_MODES
        sub = Subscription(
            handle,
            conn,
            client_net_id,
            client_port,
            source.key,
            req.length,
            on_change,
            req.cycle_time_100ns * _NS_PER_100NS,
            req.max_delay_100ns * _NS_PER_100NS,
        )
        self._subs[handle] = sub
        self._per_conn[conn.id] = self._per_conn.get(conn.id, 0) + 1
        region = self._regions.get(source.key)
        if region is None:
            region = self._regions[source.key] = _Region(source.read, req.length)
            self._sampled_bytes += req.length
        if on_change:
            region.on_change[handle] = sub
            region.stale.add(handle)
        else:
            region.cyclic[handle] = sub
        return 0, handle

    def delete(self, conn: Connection, handle: int) -> int:
        sub = self._subs.get(handle)
        if sub is None or sub.conn is not conn:
            return ADSERR_DEVICE_NOTIFYHNDINVALID
        self._remove(sub)
        return 0

    def _remove(self, sub: Subscription) -> None:
        del self._subs[sub.handle]
        left = self._per_conn.get(sub.conn.id, 1) - 1
        if left:
            self._per_conn[sub.conn.id] = left
        else:
            self._per_conn.pop(sub.conn.id, None)
        region = self._regions.get(sub.source_key)
        if region is None:
            return
        region.on_change.pop(sub.handle, None)
        region.cyclic.pop(sub.handle, None)
        region.stale.discard(sub.handle)
        if not region.on_change and not region.cyclic:
            del self._regions[sub.source_key]
            self._sampled_bytes -= region.length

    def drop_connection(self, conn: Connection) -> None:
        for sub in [s for s in self._subs.values() if s.conn is conn]:
            self._remove(sub)
        for key in [k for k, b in self._batches.items() if b.conn is conn]:
            del self._batches[key]

    def clear(self) -> None:
        self._subs.clear()
        self._per_conn.clear()
        self._regions.clear()
        self._sampled_bytes = 0
        self._batches.clear()

    # --- sampling ---------------------------------------------------------------------------

    def sample(self, plc_time_ns: int, filetime: int) -> None:
        """``collect`` and send at once (for callers that hold no lock worth releasing)."""
        self.collect(plc_time_ns, filetime)()

    def collect(self, plc_time_ns: int, filetime: int) -> Deferred:
        """Take the due samples of this cycle; returns the sending of the batches that are due.

        Run under the runtime lock; run the returned callable after releasing it.
        """
        # Frames leave at cycle boundaries only: a batch goes now if holding it to the next
        # boundary would exceed its max delay (so a delay below one cycle sends at once).
        period_ns = 0 if self._last_time_ns is None else plc_time_ns - self._last_time_ns
        self._last_time_ns = plc_time_ns
        taken: dict[_BatchKey, list[tuple[int, bytes]]] = {}
        gone: list[Subscription] = []  # subscriptions of clients found closed
        for region in self._regions.values():
            try:
                data = region.read()
            except ImageError:
                continue  # the area vanished (new program); TwinCAT sends nothing either
            self.stats.region_reads += 1
            if data != region.last:
                region.last = data
                region.stale = set(region.on_change)
            if region.stale:
                for handle in list(region.stale):
                    sub = region.on_change[handle]
                    self.stats.checks += 1
                    if not _is_due(sub, plc_time_ns):
                        continue
                    region.stale.discard(handle)
                    if sub.last_data != data:
                        self._take(sub, data, plc_time_ns, taken, gone)
            for sub in region.cyclic.values():
                self.stats.checks += 1
                if _is_due(sub, plc_time_ns):
                    self._take(sub, data, plc_time_ns, taken, gone)
        for sub in gone:
            if sub.handle in self._subs:
                self._remove(sub)
        for key, samples in taken.items():
            batch = self._batches[key]
            batch.stamps.append(Stamp(filetime, tuple(samples)))
            batch.size_bytes += 12
        due: list[_Batch] = []
        for key, batch in list(self._batches.items()):
            late = batch.deadline_ns < plc_time_ns + max(period_ns, 1)
            if late or batch.size_bytes >= MAX_BATCH_BYTES:
                del self._batches[key]
                due.append(batch)
        return lambda: self._send(due)

    def _take(
        self,
        sub: Subscription,
        data: bytes,
        now_ns: int,
        taken: dict[_BatchKey, list[tuple[int, bytes]]],
        gone: list[Subscription],
    ) -> None:
        if sub.conn.closed:
            gone.append(sub)
            return
        sub.last_data = data
        key = (sub.conn.id, sub.client_net_id, sub.client_port)
        batch = self._batches.get(key)
        if batch is None:
            header = AmsHeader(
                sub.client_net_id,
                sub.client_port,
                self._net_id,
                self._port,
                Command.DEVICE_NOTIFICATION,
                STATE_FLAGS_REQUEST,
                0,
                0,
                0,
            )
            batch = _Batch(sub.conn, header, deadline_ns=now_ns + sub.max_delay_ns)
            self._batches[key] = batch
        else:
            batch.deadline_ns = min(batch.deadline_ns, now_ns + sub.max_delay_ns)
        taken.setdefault(key, []).append((sub.handle, data))
        batch.size_bytes += 8 + len(data)

    def flush_all(self) -> None:
        batches = list(self._batches.values())
        self._batches.clear()
        self._send(batches)

    def _send(self, batches: list[_Batch]) -> None:
        for batch in batches:
            if not batch.stamps:
                continue
            frame = encode_packet(batch.header, encode_notification(batch.stamps))
            if batch.conn.send(frame):
                self.stats.frames_sent += 1
                self.stats.samples_sent += sum(len(s.samples) for s in batch.stamps)
            else:
                self.stats.frames_dropped += 1
