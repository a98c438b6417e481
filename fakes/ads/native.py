"""The native front end's Python side: which PLC ranges its snapshot holds, and publishing them.

Touches: the PLC image through the port's readers (the caller holds the runtime lock) and the C
extension ``fakes.ads._frontend`` (built from ``_frontend.c`` by ``pip install -e .``).

The extension answers reads on port 851 without the interpreter (so that client reads neither
wait for nor take the interpreter lock the PLC task needs): reads by handle, reads by index
group/offset of PLC memory and sum reads (0xF080) of PLC memory, each of a range held in its
snapshot. ``HotRanges`` decides those ranges: every range the Python path read successfully by
handle, by group/offset or in a sum read. Bounds: ``MAX_SLOTS`` ranges, ``MAX_SLOT_BYTES``
together, no new range while a publish costs more than ``PUBLISH_BUDGET_NS`` of CPU time, the
newest half dropped after eight publishes in a row over twice that, and a range not read
natively for ``AGE_S`` (on the monotonic clock, whatever the PLC's speed) dropped until it is
read again.

``publish`` reads them all at once (the soft PLC packs its scalars with one struct call) into
the snapshot; the server calls it under the runtime lock at the end of every PLC cycle and after
every request that may have changed the image or the target's state, before that request is
answered. So a native read returns the image as it was when the runtime lock was last released:
between two cycles, never torn, and after any write whose answer the client has.

Polling: a link whose client sends its next request within ``POLL_NS`` of the last native
answer (a client reading back to back) polls its socket that long after each answer instead of
sleeping in recv, one link at a time, yielding its core at every try: on a virtual machine
waking a halted core for each request costs more than serving it (a pyads client reading by
handle on an idle 2-core VM: about 9 000 reads/s sleeping, 14 000-21 000 polling).
``CELLCTL_ADS_POLL_US`` sets the window in microseconds (0: never poll).

The extension also holds the PLC clock's backup watch (``new_watch``, ``_frontend_watch.c``;
see ``fakes.ads.clock``).

Without the extension (or with ``CELLCTL_ADS_NATIVE=0``) ``front_end`` returns None, with one
log line, and the server serves every request in Python.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Protocol

import structlog

from fakes.softplc.tables import ImageError

if TYPE_CHECKING:
    from fakes.ads.plc_sums import Refused

log = structlog.get_logger(__name__)

ENV_SWITCH = "CELLCTL_ADS_NATIVE"  # "0": serve every request in Python
ENV_POLL = "CELLCTL_ADS_POLL_US"  # the poll window in microseconds, "0": never poll
POLL_NS = 150_000  # longer than a flat-out pyads client's gap between answer and next request
MAX_POLL_US = 10_000
MAX_SLOTS = 256  # each costs PLC time at every publish: a bound on the cycle's overhead
MAX_SLOT_BYTES = 256 * 1024
# A publish that takes longer takes no new ranges; twice as long drops the newest half (a range
# that is not one scalar costs a few microseconds, a scalar a fraction of one).
PUBLISH_BUDGET_NS = 100_000
AGE_S = 4.0  # ranges nobody read natively for this long are dropped

Key = tuple[int, int, int]  # index group, offset, length


class Front(Protocol):
    """What ``fakes.ads._frontend.Front`` offers (the extension has no type stubs)."""

    served: int
    routes_version: int
    enabled: bool
    polls: int  # times a link polled for its client's next request
    poll_hits: int  # requests that came while it polled
    poll_ns: int

    def set_slots(self, keys: Sequence[Key]) -> None: ...

    def publish(self, data: bytes, valid: bytes | None = None) -> None: ...

    def take_hits(self) -> list[int]: ...

    def set_enabled(self, on: bool) -> None: ...

    def bump_routes(self) -> None: ...

    def set_poll(self, ns: int) -> None: ...


def _load() -> tuple[Any, str | None]:
    try:
        from fakes.ads import _frontend  # type: ignore[attr-defined]
    except ImportError as exc:
        return None, str(exc)
    return _frontend, None


_EXTENSION, _IMPORT_ERROR = _load()
_told = False


def front_end(net_id: bytes) -> Front | None:
    """A native front for a server of ``net_id``, or None (logged once per process) when the
    extension is not built or is switched off."""
    global _told
    if os.environ.get(ENV_SWITCH, "1").strip() == "0":
        reason: str | None = f"{ENV_SWITCH}=0"
    elif _EXTENSION is None:
        reason = f"not built ({_IMPORT_ERROR}; `pip install -e .` builds it with a C compiler)"
    else:
        front: Front = _EXTENSION.Front(net_id)
        front.set_poll(poll_window_ns())
        return front
    if not _told:
        _told = True
        log.warning(f"ads native front end off: {reason}; every request is served in Python")
    return None


def poll_window_ns() -> int:
    """``POLL_NS``, or ``CELLCTL_ADS_POLL_US`` when set (ValueError naming it when it is not a
    whole number of microseconds from 0 to ``MAX_POLL_US``)."""
    text = os.environ.get(ENV_POLL, "").strip()
    if not text:
        return POLL_NS
    if not text.isdigit() or int(text) > MAX_POLL_US:
        raise ValueError(
            f"{ENV_POLL}={text!r}: give the poll window in whole microseconds, 0 to {MAX_POLL_US}"
            " (0: never poll)"
        )
    return int(text) * 1000


class Watch(Protocol):
    """What ``fakes.ads._frontend.Watch`` offers (``_frontend_watch.c``): what the PLC clock's
    backup thread waits on (``fakes.ads.clock``)."""

    def begin(self, due_ns: int) -> None: ...

    def next(self, due_ns: int) -> None: ...

    def stop(self) -> None: ...

    def wait(self, offset_ns: int, recheck_ns: int) -> bool | None: ...


def new_watch() -> Watch | None:
    """A backup watch, or None where the extension is not built (the clock then runs without
    a backup)."""
    if _EXTENSION is None:
        return None
    watch: Watch = _EXTENSION.Watch()
    return watch


def new_link(front: Front, fd: int, max_frame_bytes: int) -> Any:
    """The native side of one client socket (see ``fakes.ads.transport.Connection``)."""
    return _EXTENSION.Link(front, fd, max_frame_bytes)


class Readers(Protocol):
    """What ``HotRanges`` needs of the PLC port (each raises ``Refused``)."""

    def range_reader(self, ig: int, io: int, length: int) -> Callable[[], bytes]: ...

    def batch_reader(self, items: list[Key]) -> Callable[[], bytes]: ...


class HotRanges:
    """The ranges of the native snapshot and their publishing (see the module docstring)."""

    def __init__(
        self, front: Front, readers: Readers, monotonic_ns: Callable[[], int] = time.monotonic_ns
    ) -> None:
        self.front = front
        self._readers = readers
        self._keys: list[Key] = []
        self._index: set[Key] = set()
        self._bytes = 0
        self._changed = False
        self._read: Callable[[], bytes] | None = None
        self._now_ns = monotonic_ns
        self._age_at_ns = monotonic_ns() + int(AGE_S * 1e9)
        self._fresh: set[Key] = set()  # added since the last ageing: kept by it once
        self.cost_ns = 0  # what the last publish took (CPU time)
        self._over = 0  # publishes in a row over twice the budget

    def __len__(self) -> int:
        return len(self._keys)

    def register(self, ig: int, io: int, length: int) -> None:
        """Hold (ig, io, length) from the next publish on (a range just read successfully)."""
        key = (ig, io, length)
        if key in self._index:
            return
        if len(self._keys) >= MAX_SLOTS or self._bytes + length > MAX_SLOT_BYTES:
            return
        if self.cost_ns > PUBLISH_BUDGET_NS:
            return
        self._keys.append(key)
        self._index.add(key)
        self._fresh.add(key)
        self._bytes += length
        self._changed = True

    def reset(self) -> None:
        """No ranges (a new program: every reader is stale)."""
        self._set([])

    def publish_new(self) -> None:
        """Publish only when ranges were added (after a read: the image did not change)."""
        if self._changed:
            self.publish()

    def publish(self) -> None:
        """Read every range into the snapshot. The caller holds the runtime lock."""
        self._publish()
        self._over = self._over + 1 if self.cost_ns > 2 * PUBLISH_BUDGET_NS else 0
        if self._over >= 8 and len(self._keys) > 1:
            self._set(self._keys[: len(self._keys) // 2])  # the oldest: handles, first reads
            self._over = 0

    def _publish(self) -> None:
        now_ns = self._now_ns()
        if now_ns >= self._age_at_ns:
            self._age_at_ns = now_ns + int(AGE_S * 1e9)
            if self._keys:
                self._age()
        if self._changed:
            self.front.set_slots(self._keys)
            self._read = None
            self._changed = False
        if not self._keys:
            return
        from fakes.ads.plc_sums import Refused

        data: bytes | None = None
        try:
            if self._read is None:
                self._read = self._readers.batch_reader(list(self._keys))
            start_ns = time.thread_time_ns()  # the reading, what every cycle pays
            data = self._read()
            self.cost_ns = time.thread_time_ns() - start_ns
        except (ImageError, Refused):
            self._read = None
        if data is not None and len(data) == self._bytes:
            self.front.publish(data)
        else:
            self._publish_each(Refused)

    def _publish_each(self, refused: type[Refused]) -> None:
        """One range at a time, the ones that fail marked invalid (served in Python)."""
        parts: list[bytes] = []
        valid = bytearray()
        for ig, io, length in self._keys:
            try:
                block = self._readers.range_reader(ig, io, length)()
                ok = len(block) == length
            except (ImageError, refused):
                ok = False
            parts.append(block if ok else bytes(length))
            valid.append(ok)
        self.front.publish(b"".join(parts), bytes(valid))

    def _age(self) -> None:
        hits = self.front.take_hits()
        if len(hits) != len(self._keys) or self._changed:
            return  # the slots changed since the last publish: age them next time
        kept = [k for k, n in zip(self._keys, hits, strict=True) if n or k in self._fresh]
        self._fresh.clear()
        if len(kept) != len(self._keys):
            self._set(kept)

    def _set(self, keys: list[Key]) -> None:
        self._keys = keys
        self._index = set(keys)
        self._bytes = sum(length for _, _, length in keys)
        self._changed = True
        self._read = None
