"""Device notifications of the fake PLC port: registrations, sampling at cycle boundaries, batching.

The clock calls ``sample`` after every PLC cycle while it holds the runtime lock, so every sample
is a consistent cycle-boundary snapshot. A subscription is due every ``cycle time`` of PLC time
(every cycle when 0). Server-cycle subscriptions send every due sample, on-change ones only when
the bytes differ from the last sent sample (the first sample is always sent, as TwinCAT does).
Samples wait in a per-client batch until holding them one more cycle would exceed the max delay
of one of them, so one frame carries several stamps; a max delay below one cycle (0 included)
sends at the end of the same cycle.

Frames go FROM the server's NetId and the PLC port the subscription was made to, TO the client's
NetId and port that made it, with exactly the registered length: AdsLib drops anything else.
Queueing is ``Connection.send``, which never blocks the clock.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

from fakes.ads.codec import (
    AddNotificationRequest,
    AmsHeader,
    encode_packet,
)
from fakes.ads.constants import (
    ADSERR_DEVICE_INVALIDSIZE,
    ADSERR_DEVICE_NOTIFYHNDINVALID,
    ADSERR_DEVICE_TRANSMODENOTSUPP,
    STATE_FLAGS_REQUEST,
    Command,
    TransMode,
)
from fakes.ads.stream import Stamp, encode_notification
from fakes.ads.transport import Connection
from fakes.softplc.tables import ImageError, PlcImage

ON_CHANGE_MODES = frozenset({TransMode.SERVERONCHA, TransMode.SERVERONCHA2})
CYCLIC_MODES = frozenset({TransMode.SERVERCYCLE, TransMode.SERVERCYCLE2})
MAX_BATCH_BYTES = 64 * 1024  # flush a batch early rather than build huge frames
MAX_NOTIFICATION_BYTES = 1024 * 1024  # a larger registered length is refused (0x705)
_NS_PER_100NS = 100

# (index group, index offset, length) -> the memory (group, offset) to sample; raises ImageError
Resolver = Callable[[int, int, int], tuple[int, int]]


@dataclass
class Subscription:
    handle: int
    conn: Connection
    client_net_id: bytes
    client_port: int
    server_port: int
    index_group: int
    index_offset: int
    length: int
    on_change: bool
    cycle_ns: int
    max_delay_ns: int
    next_due_ns: int | None = None
    last_data: bytes | None = None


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


class NotificationManager:
    """All notification subscriptions of one AMS port of the fake target."""

    def __init__(
        self,
        image: PlcImage,
        server_net_id: bytes,
        server_port: int,
        resolve: Resolver | None = None,
    ) -> None:
        self._image = image
        self._resolve = resolve
        self._net_id = server_net_id
        self._port = server_port
        self._subs: dict[int, Subscription] = {}
        self._handles = itertools.count(1)
        self._batches: dict[tuple[int, bytes, int], _Batch] = {}
        self._last_time_ns: int | None = None
        self.stats = NotificationStats()

    def set_image(self, image: PlcImage) -> None:
        self._image = image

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
        group, offset = req.index_group, req.index_offset
        try:
            if self._resolve is not None:
                # Symbol handles (0xF005) resolve to memory once, at registration, as in TwinCAT.
                group, offset = self._resolve(group, offset, req.length)
            # Validates group, offset and size exactly as a read would.
            self._image.read_bytes(group, offset, req.length)
        except ImageError as exc:
            return exc.ads_error, 0
        handle = next(self._handles)
        self._subs[handle] = Subscription(
            handle,
            conn,
            client_net_id,
            client_port,
            self._port,
            group,
            offset,
            req.length,
            req.trans_mode in ON_CHANGE_MODES,
            req.cycle_time_100ns * _NS_PER_100NS,
            req.max_delay_100ns * _NS_PER_100NS,
        )
        return 0, handle

    def delete(self, conn: Connection, handle: int) -> int:
        sub = self._subs.get(handle)
        if sub is None or sub.conn is not conn:
            return ADSERR_DEVICE_NOTIFYHNDINVALID
        del self._subs[handle]
        return 0

    def drop_connection(self, conn: Connection) -> None:
        for handle in [h for h, s in self._subs.items() if s.conn is conn]:
            del self._subs[handle]
        for key in [k for k, b in self._batches.items() if b.conn is conn]:
            del self._batches[key]

    def clear(self) -> None:
        self._subs.clear()
        self._batches.clear()

    def sample(self, plc_time_ns: int, filetime: int) -> None:
        """Take the due samples of this cycle and send batches whose max delay ran out."""
        # Frames leave at cycle boundaries only: a batch goes now if holding it to the next
        # boundary would exceed its max delay (so a delay below one cycle sends at once).
        period_ns = 0 if self._last_time_ns is None else plc_time_ns - self._last_time_ns
        self._last_time_ns = plc_time_ns
        stamp_samples: dict[tuple[int, bytes, int], list[tuple[int, bytes]]] = {}
        for sub in list(self._subs.values()):
            if sub.conn.closed:
                del self._subs[sub.handle]
                continue
            if sub.next_due_ns is not None and plc_time_ns < sub.next_due_ns:
                continue
            # Stay on the subscription's own grid so a 10 ms subscription samples every 10 ms.
            if sub.next_due_ns is None or sub.cycle_ns == 0:
                sub.next_due_ns = plc_time_ns + sub.cycle_ns
            else:
                while sub.next_due_ns <= plc_time_ns:
                    sub.next_due_ns += sub.cycle_ns
            try:
                data = self._image.read_bytes(sub.index_group, sub.index_offset, sub.length)
            except ImageError:
                continue  # the area vanished (new program); TwinCAT sends nothing either
            if sub.on_change and data == sub.last_data:
                continue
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
                batch = _Batch(sub.conn, header, deadline_ns=plc_time_ns + sub.max_delay_ns)
                self._batches[key] = batch
            else:
                batch.deadline_ns = min(batch.deadline_ns, plc_time_ns + sub.max_delay_ns)
            stamp_samples.setdefault(key, []).append((sub.handle, data))
            batch.size_bytes += 8 + len(data)
        for key, samples in stamp_samples.items():
            batch = self._batches[key]
            batch.stamps.append(Stamp(filetime, tuple(samples)))
            batch.size_bytes += 12
        for key in list(self._batches):
            # A failed send disconnects its client, which removes that client's other batches.
            found = self._batches.get(key)
            if found is None:
                continue
            batch = found
            late = batch.deadline_ns < plc_time_ns + max(period_ns, 1)
            if late or batch.size_bytes >= MAX_BATCH_BYTES:
                self._flush(key, batch)

    def flush_all(self) -> None:
        for key in list(self._batches):
            batch = self._batches.get(key)
            if batch is not None:
                self._flush(key, batch)

    def _flush(self, key: tuple[int, bytes, int], batch: _Batch) -> None:
        self._batches.pop(key, None)
        if not batch.stamps:
            return
        frame = encode_packet(batch.header, encode_notification(batch.stamps))
        if batch.conn.send(frame):
            self.stats.frames_sent += 1
            self.stats.samples_sent += sum(len(s.samples) for s in batch.stamps)
        else:
            self.stats.frames_dropped += 1
