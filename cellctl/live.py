"""The live view: a ``LogSink`` that serves the logbook's channels on a Foxglove WebSocket.

Foxglove (app or browser) connects to ``ws://127.0.0.1:PORT`` and sees the same channels, schemas
and messages as in the MCAP file (``cellctl.logbook.messages``), so the layout in
``config/foxglove/cell.json`` works on both. The server is foxglove-sdk's, bound to loopback, in
a context of its own (several views may run in one process). ``replay_live`` plays a log back
through it, paced by PLC time. Touches only its listening socket.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping
from typing import Any

import foxglove
import numpy as np
import structlog

from cellctl.errors import UserError
from cellctl.logbook import LogData, LogSink
from cellctl.logbook import messages as m
from cellctl.logbook.schema import RECORD_BYTES, RECORD_HEADER_BYTES, encode_records
from cellctl.logbook.writer import SampleFanout, check_rows

LIVE_HOST = "127.0.0.1"
_log = structlog.get_logger(__name__)


class _Subscriptions:
    """foxglove-sdk server listener: notes when a client subscribes to /cell/samples."""

    def __init__(self) -> None:
        self.samples = threading.Event()

    def on_subscribe(self, client: Any, channel: Any) -> None:
        if channel.topic == "/cell/samples":
            self.samples.set()


class LiveView:
    """Serves /cell/samples, /cell/state, /cell/tool, /cell/events, /cell/diagnostics live."""

    def __init__(
        self, *, state_names: Mapping[int, str], port: int = 8765, name: str = "cellctl"
    ) -> None:
        self._context = foxglove.Context()
        self._subscriptions = _Subscriptions()
        try:
            self.server = foxglove.start_server(
                name=name,
                host=LIVE_HOST,
                port=port,
                context=self._context,
                server_listener=self._subscriptions,  # type: ignore[arg-type]
            )
        except Exception as exc:  # the SDK raises its own error type for a busy port
            raise UserError(
                f"cannot serve the live view on {LIVE_HOST}:{port} ({exc}); choose another --port"
            ) from exc
        self.port = self.server.port
        self._channels: dict[int, Any] = {
            ch.channel_id: foxglove.Channel(
                ch.topic,
                schema=foxglove.Schema(
                    name=ch.schema_name, encoding=ch.schema_encoding, data=ch.schema_data
                ),
                message_encoding=ch.message_encoding,
                context=self._context,
            )
            for ch in m.CHANNELS
        }
        self.fanout = SampleFanout(state_names)
        self.closed = False

    @property
    def url(self) -> str:
        return f"ws://{LIVE_HOST}:{self.port}"

    def wait_for_subscriber(self, timeout_s: float) -> bool:
        """Block until a client subscribes to /cell/samples or ``timeout_s`` passes."""
        return self._subscriptions.samples.wait(timeout_s)

    def write_samples(self, rows: np.ndarray, receive_time_ns: int) -> None:
        check_rows(rows)
        if rows.size == 0:
            return
        fan = self.fanout
        log_ns = fan.log_times(rows["t_s"], int(receive_time_ns))
        records = encode_records(rows, m.SAMPLES, log_ns, int(receive_time_ns))
        payloads = records.view(np.uint8).reshape(rows.size, RECORD_BYTES)[:, RECORD_HEADER_BYTES:]
        samples = self._channels[m.SAMPLES]
        for i in range(rows.size):
            samples.log(payloads[i].tobytes(), log_time=int(log_ns[i]))
        for channel, i, data in fan.derived(rows, log_ns):
            self._channels[channel].log(data, log_time=int(log_ns[i]))

    def write_event(
        self, level: str, message: str, name: str = "cellctl", *, t_s: float | None = None
    ) -> None:
        log_ns = self.fanout.to_log_ns(t_s)
        self._channels[m.EVENTS].log(m.encode_log(log_ns, level, message, name), log_time=log_ns)

    def write_diagnostics(
        self, values: Mapping[str, float | int | str], *, t_s: float | None = None
    ) -> None:
        log_ns = self.fanout.to_log_ns(t_s)
        self._channels[m.DIAGNOSTICS].log(m.encode_diagnostics(t_s, values), log_time=log_ns)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        for channel in self._channels.values():
            channel.close()
        self.server.stop()


def replay_live(
    log: LogData,
    *,
    port: int = 8765,
    speed: float = 1.0,
    wait_s: float = 0.0,
    sink: LogSink | None = None,
    batch_s: float = 0.01,
) -> None:
    """Play ``log`` at ``speed`` x PLC time through a live view (or ``sink``), then close it.

    With ``wait_s``, waits that long at most for a client to subscribe before playing.
    """
    if sink is None:
        view = LiveView(state_names=log.state_names, port=port)
        _log.info("live view", url=view.url, samples=int(log.samples.size), speed=speed)
        if wait_s > 0 and not view.wait_for_subscriber(wait_s):
            _log.info("no client subscribed yet; playing anyway", waited_s=wait_s)
        sink = view
    try:
        s = log.samples
        if s.size == 0:
            return
        t = s["t_s"]
        events = sorted((e for e in log.events if e.t_s is not None), key=lambda e: e.t_s or 0.0)
        edges = np.arange(t[0], t[-1] + batch_s, batch_s)
        cuts = np.searchsorted(t, edges[1:], side="left")
        start_wall, start_plc = time.monotonic(), float(t[0])
        i = ei = 0
        for j in [*cuts.tolist(), s.size]:
            if j <= i:
                continue
            while ei < len(events) and (events[ei].t_s or 0.0) <= t[j - 1]:
                e = events[ei]
                sink.write_event(e.level, e.message, e.name, t_s=e.t_s)
                ei += 1
            sink.write_samples(s[i:j], time.time_ns())
            i = j
            delay = (float(t[j - 1]) - start_plc) / speed - (time.monotonic() - start_wall)
            if delay > 0:
                time.sleep(delay)
        for e in events[ei:]:
            sink.write_event(e.level, e.message, e.name, t_s=e.t_s)
    finally:
        sink.close()
