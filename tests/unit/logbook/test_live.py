"""The live view, watched by a WebSocket client nobody here wrote (``websockets``), on loopback.

The client speaks the Foxglove WebSocket protocol by hand (its v1 messages, under the
subprotocol name foxglove-sdk announces): it reads the advertised channels,
subscribes to /cell/samples and /cell/events, and decodes what arrives with the advertised
schemas through Google's protobuf runtime. Every wait is bounded.
"""

from __future__ import annotations

import base64
import json
import struct
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from websockets.sync.client import ClientConnection, connect

from cellctl.errors import UserError
from cellctl.live import LiveView, replay_live
from cellctl.logbook import read_log
from tests.unit.logbook.synth import STATE_NAMES, pass_rows

_TIMEOUT_S = 10.0
# foxglove-sdk speaks the Foxglove WebSocket protocol under its current subprotocol name
SUBPROTOCOL = "foxglove.sdk.v1"


def _message_class(channel: dict[str, Any]) -> Any:
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


def _json_until(ws: ClientConnection, op: str) -> dict[str, Any]:
    deadline = time.monotonic() + _TIMEOUT_S
    while time.monotonic() < deadline:
        msg = ws.recv(timeout=_TIMEOUT_S)
        if isinstance(msg, str) and json.loads(msg).get("op") == op:
            return dict(json.loads(msg))
    raise AssertionError(f"no {op} from the server")


@pytest.fixture
def view() -> Iterator[LiveView]:
    v = LiveView(state_names=STATE_NAMES, port=0)
    try:
        yield v
    finally:
        v.close()


def test_a_client_sees_the_channels_and_decodes_samples_and_events(view: LiveView) -> None:
    with connect(view.url, subprotocols=[SUBPROTOCOL], open_timeout=_TIMEOUT_S) as ws:
        _json_until(ws, "serverInfo")
        advertised: dict[str, dict[str, Any]] = {}
        deadline = time.monotonic() + _TIMEOUT_S
        while len(advertised) < 5 and time.monotonic() < deadline:
            for ch in _json_until(ws, "advertise")["channels"]:
                advertised[ch["topic"]] = ch
        assert set(advertised) == {
            "/cell/samples", "/cell/state", "/cell/tool", "/cell/events", "/cell/diagnostics"
        }  # fmt: skip
        samples, events = advertised["/cell/samples"], advertised["/cell/events"]
        assert samples["encoding"] == "protobuf" and samples["schemaName"] == "cellctl.Sample"
        subs = [{"id": 1, "channelId": samples["id"]}, {"id": 2, "channelId": events["id"]}]
        ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        assert view.wait_for_subscriber(_TIMEOUT_S)
        # the protocol does not acknowledge a subscription: probe until data flows
        probe = pass_rows(cycle0=100_000)[:1]
        deadline = time.monotonic() + _TIMEOUT_S
        while time.monotonic() < deadline:
            view.write_samples(probe, time.time_ns())
            try:
                msg = ws.recv(timeout=0.05)
            except TimeoutError:
                continue
            if isinstance(msg, bytes) and msg[0] == 0x01:
                break
        rows = pass_rows()[1:41]
        view.write_samples(rows, time.time_ns())
        view.write_event("error", "drive fault", t_s=float(rows["t_s"][-1]))
        sample_cls, log_cls = _message_class(samples), _message_class(events)
        decoded: list[Any] = []
        logs: list[bytes] = []
        deadline = time.monotonic() + _TIMEOUT_S
        while (len(decoded) < rows.size or not logs) and time.monotonic() < deadline:
            msg = ws.recv(timeout=_TIMEOUT_S)
            if isinstance(msg, bytes) and msg[0] == 0x01:  # MessageData
                sub_id, _ts = struct.unpack_from("<IQ", msg, 1)
                if sub_id == 2:
                    logs.append(msg[13:])
                elif (d := sample_cls.FromString(msg[13:])).cycle < 100_000:
                    decoded.append(d)
    assert [d.cycle for d in decoded] == rows["cycle"].tolist()
    assert np.array_equal([d.z for d in decoded], rows["z"])
    (log,) = [log_cls.FromString(b) for b in logs]
    assert (log.level, log.message) == (4, "drive fault")  # foxglove.Log ERROR


def test_a_busy_port_is_a_user_error(view: LiveView) -> None:
    with pytest.raises(UserError, match="another --port"):
        LiveView(state_names=STATE_NAMES, port=view.port)


class _Recorder:
    """A LogSink that keeps what it is given."""

    def __init__(self) -> None:
        self.rows: list[np.ndarray] = []
        self.events: list[tuple[str, str, float | None]] = []
        self.closed = False

    def write_samples(self, rows: np.ndarray, receive_time_ns: int) -> None:
        self.rows.append(rows.copy())

    def write_event(
        self, level: str, message: str, name: str = "cellctl", *, t_s: float | None = None
    ) -> None:
        self.events.append((level, message, t_s))

    def write_diagnostics(self, values: Any, *, t_s: float | None = None) -> None:
        raise AssertionError("replay does not invent diagnostics")

    def close(self) -> None:
        self.closed = True


def test_replay_plays_every_sample_and_event_in_order(pass_log: Any) -> None:
    log = read_log(pass_log)
    rec = _Recorder()
    replay_live(log, speed=1e6, sink=rec)
    played = np.concatenate(rec.rows)
    assert np.array_equal(played, log.samples)
    assert max(r.size for r in rec.rows) <= 11  # 10 ms batches at 1 kHz
    assert [e[1] for e in rec.events] == ["pass start", "pass end"]
    assert rec.closed
