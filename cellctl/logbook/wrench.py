"""The logbook's wrench channel: ATI Net F/T records as ``cellctl.Wrench`` protobuf messages.

``/sensor/wrench`` carries one message per RDT record that ``cellctl sensor stream --log`` kept:
its RDT and F/T sequence numbers, the status word, force [N] and torque [N*m] after the box's
calibration (and any software bias), and ``t_s``, the record's time from the first one, counted
by RDT sequence at the box's output rate (records lost on the wire leave their gap in time; a
reordered record gets its own time back). The log time of a message is that time anchored at the
first record's arrival. Same family as the pass log's ``cellctl.Sample``: a binary
FileDescriptorSet built here at run time, one message per record, readable by MCAP's protobuf
profile and Foxglove. Pure: no I/O.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from cellctl.logbook.messages import ChannelSpec

WRENCH = 6  # channel and schema id, after the pass log's five
WRENCH_TOPIC = "/sensor/wrench"
WRENCH_SCHEMA_NAME = "cellctl.Wrench"
UINT32_MODULO = 1 << 32

_FDP = descriptor_pb2.FieldDescriptorProto
# field, protobuf type, numpy type (field numbers follow the order)
_FIELDS: list[tuple[str, int, str]] = [
    ("rdt_sequence", _FDP.TYPE_FIXED32, "<u4"),  # RDT sequence number (wraps at 2^32)
    ("ft_sequence", _FDP.TYPE_FIXED32, "<u4"),  # the box's internal sample number
    ("status", _FDP.TYPE_FIXED32, "<u4"),  # status word (0 healthy, bit 17 saturation, bit 31)
    ("t_s", _FDP.TYPE_DOUBLE, "<f8"),  # time from the first record, by RDT sequence [s]
    *((name, _FDP.TYPE_DOUBLE, "<f8") for name in ("fx", "fy", "fz")),  # force [N]
    *((name, _FDP.TYPE_DOUBLE, "<f8") for name in ("tx", "ty", "tz")),  # torque [N*m]
]
WRENCH_DTYPE = np.dtype([(name, np_type) for name, _pb, np_type in _FIELDS])


def _file_descriptor() -> descriptor_pb2.FileDescriptorProto:
    fdp = descriptor_pb2.FileDescriptorProto(
        name="cellctl/wrench.proto", package="cellctl", syntax="proto3"
    )
    msg = fdp.message_type.add(name="Wrench")
    for number, (name, pb_type, _np) in enumerate(_FIELDS, start=1):
        msg.field.add(name=name, number=number, type=pb_type, label=_FDP.LABEL_OPTIONAL)
    return fdp


_WRENCH_FDP = _file_descriptor()
WRENCH_SCHEMA_DATA = descriptor_pb2.FileDescriptorSet(file=[_WRENCH_FDP]).SerializeToString()
WRENCH_CHANNEL = ChannelSpec(
    WRENCH, WRENCH_TOPIC, WRENCH_SCHEMA_NAME, "protobuf", WRENCH_SCHEMA_DATA, "protobuf"
)


def wrench_message_class() -> Any:
    """A protobuf message class for ``cellctl.Wrench``."""
    pool = descriptor_pool.DescriptorPool()
    pool.Add(_WRENCH_FDP)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(WRENCH_SCHEMA_NAME))


_CLASS = wrench_message_class()


def encode_wrench(row: np.void) -> bytes:
    """One ``cellctl.Wrench`` message from a row of ``WRENCH_DTYPE``."""
    values = row.tolist()
    msg = _CLASS(**{name: values[i] for i, (name, _pb, _np) in enumerate(_FIELDS)})
    return bytes(msg.SerializeToString())


def decode_wrench(data: bytes) -> np.ndarray:
    """One ``WRENCH_DTYPE`` row from a ``cellctl.Wrench`` message."""
    msg = _CLASS.FromString(data)
    row = np.zeros(1, dtype=WRENCH_DTYPE)
    for name, _pb, _np in _FIELDS:
        row[name] = getattr(msg, name)
    return row


class WrenchClock:
    """Record times from RDT sequence numbers: anchored at the first record, at ``rate_hz``."""

    def __init__(self, rate_hz: float) -> None:
        if not rate_hz > 0:
            raise ValueError(f"the RDT output rate must be > 0 Hz, got {rate_hz}")
        self.period_s = 1.0 / rate_hz
        self.first: tuple[int, int] | None = None  # (RDT sequence, arrival ns) of the first

    def rows(self, readings: Sequence[Any]) -> np.ndarray:
        """``WRENCH_DTYPE`` rows of ``drivers.netft`` readings (``t_s`` set here)."""
        out = np.zeros(len(readings), dtype=WRENCH_DTYPE)
        for i, r in enumerate(readings):
            if self.first is None:
                self.first = (r.rdt_sequence, r.received_ns)
            step = (r.rdt_sequence - self.first[0]) % UINT32_MODULO
            if step >= UINT32_MODULO // 2:  # older than the first (reordered): before it
                step -= UINT32_MODULO
            out[i] = (r.rdt_sequence, r.ft_sequence, r.status.word, step * self.period_s,
                      *r.force_n, *r.torque_nm)  # fmt: skip
        return out

    def log_ns(self, rows: np.ndarray, anchor_ns: int) -> np.ndarray:
        """Log times of ``rows``: their ``t_s`` after ``anchor_ns`` (the first arrival's time)."""
        return anchor_ns + np.round(rows["t_s"] * 1e9).astype(np.int64)
