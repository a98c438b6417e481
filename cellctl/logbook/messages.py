"""The logbook's channels and the encoders of their non-sample messages (shared by file and live).

Channels (topic, schema, encoding): ``/cell/samples`` ``cellctl.Sample`` protobuf (one per PLC
sample, see :mod:`cellctl.logbook.schema`); ``/cell/state`` JSON on every change of state or
contact; ``/cell/tool`` ``foxglove.FrameTransform`` protobuf (world -> tool, from x y z) for the
3D panel; ``/cell/events`` ``foxglove.Log`` protobuf for the log panel; ``/cell/diagnostics``
JSON (rates, lost samples, latency). Pure: no I/O.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass

from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.Log_pb2 import Log
from mcap_protobuf.schema import build_file_descriptor_set

from cellctl.logbook.schema import SAMPLE_SCHEMA_DATA, SAMPLE_SCHEMA_NAME

TOOL_PERIOD_S = 0.02  # /cell/tool at 50 Hz of PLC time
LEVELS = {"debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}  # foxglove.Log.Level
LEVEL_NAMES = {v: k for k, v in LEVELS.items()}

_STATE_JSONSCHEMA = {
    "type": "object",
    "properties": {
        "cycle": {"type": "integer"},
        "t_s": {"type": "number"},
        "state": {"type": "integer"},
        "state_name": {"type": "string"},
        "contact": {"type": "boolean"},
    },
}
_DIAGNOSTICS_JSONSCHEMA = {"type": "object", "additionalProperties": True}


@dataclass(frozen=True)
class ChannelSpec:
    channel_id: int
    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str


def _fds(message_class: type) -> bytes:
    return bytes(build_file_descriptor_set(message_class).SerializeToString())


SAMPLES, STATE, TOOL, EVENTS, DIAGNOSTICS = 1, 2, 3, 4, 5
CHANNELS: tuple[ChannelSpec, ...] = (
    ChannelSpec(
        SAMPLES, "/cell/samples", SAMPLE_SCHEMA_NAME, "protobuf", SAMPLE_SCHEMA_DATA, "protobuf"
    ),
    ChannelSpec(
        STATE, "/cell/state", "cellctl.State", "jsonschema",
        json.dumps(_STATE_JSONSCHEMA).encode(), "json",
    ),
    ChannelSpec(
        TOOL, "/cell/tool", "foxglove.FrameTransform", "protobuf", _fds(FrameTransform), "protobuf"
    ),
    ChannelSpec(EVENTS, "/cell/events", "foxglove.Log", "protobuf", _fds(Log), "protobuf"),
    ChannelSpec(
        DIAGNOSTICS, "/cell/diagnostics", "cellctl.Diagnostics", "jsonschema",
        json.dumps(_DIAGNOSTICS_JSONSCHEMA).encode(), "json",
    ),
)  # fmt: skip


class ToolEncoder:
    """``foxglove.FrameTransform`` world -> tool; one reused message object (cheap at 50 Hz)."""

    def __init__(self) -> None:
        self._msg = FrameTransform(parent_frame_id="world", child_frame_id="tool")
        self._msg.rotation.w = 1.0

    def encode(self, log_time_ns: int, x_m: float, y_m: float, z_m: float) -> bytes:
        msg = self._msg
        msg.timestamp.FromNanoseconds(log_time_ns)
        msg.translation.x, msg.translation.y, msg.translation.z = x_m, y_m, z_m
        return bytes(msg.SerializeToString())


def encode_state(cycle: int, t_s: float, state: int, state_name: str, contact: bool) -> bytes:
    body = {"cycle": cycle, "t_s": t_s, "state": state, "state_name": state_name}
    return json.dumps({**body, "contact": contact}).encode()


def encode_log(log_time_ns: int, level: str, message: str, name: str) -> bytes:
    if level not in LEVELS:
        raise ValueError(f"event level {level!r} is not one of {', '.join(LEVELS)}")
    msg = Log(level=LEVELS[level], message=message, name=name)  # type: ignore[arg-type]
    msg.timestamp.FromNanoseconds(log_time_ns)
    return bytes(msg.SerializeToString())


def decode_log(data: bytes) -> tuple[int, str, str, str]:
    """(timestamp ns, level name, message, name) of a ``foxglove.Log``."""
    msg = Log.FromString(data)
    level = LEVEL_NAMES.get(int(msg.level), "unknown")
    return msg.timestamp.ToNanoseconds(), level, msg.message, msg.name


def encode_diagnostics(t_s: float | None, values: Mapping[str, float | int | str]) -> bytes:
    return json.dumps({"t_s": t_s, **values}).encode()
