"""The logbook's message schemas and the fixed-layout protobuf encoding of sample rows.

``/cell/samples`` carries one ``cellctl.Sample`` protobuf message per PLC sample. The schema is
built here at run time as a ``FileDescriptorSet`` (what MCAP's protobuf profile and Foxglove want
in the Schema record). Every field has a fixed-width wire type (``fixed32``, ``double``,
``sfixed32``, a one-byte ``bool`` varint) and the encoder writes every field, zeros included, so
each message has the same length and the same tag bytes at the same offsets. That lets a whole
batch of rows be encoded (and decoded) as one numpy structured array, MCAP record header and all,
without building a message object per sample; the bytes are still plain proto3 that any protobuf
decoder reads (proto3 accepts fields present with their default value). Pure: no I/O.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from cellctl.samples import SAMPLE_DTYPE

SAMPLE_SCHEMA_NAME = "cellctl.Sample"
MESSAGE_OPCODE = 0x05
# MCAP Message record: opcode u8, length u64, channel_id u16, sequence u32, log_time u64,
# publish_time u64, then the message data.
RECORD_HEADER_BYTES = 1 + 8 + 2 + 4 + 8 + 8

_FDP = descriptor_pb2.FieldDescriptorProto
# (row field, protobuf type, wire type, numpy type of the value); field numbers follow the order.
_LAYOUT: list[tuple[str, int, int, str]] = [
    ("cycle", _FDP.TYPE_FIXED32, 5, "<u4"),
    ("t_s", _FDP.TYPE_DOUBLE, 1, "<f8"),  # PLC time of the sample [s]
    *((name, _FDP.TYPE_DOUBLE, 1, "<f8") for name in (SAMPLE_DTYPE.names or ())[2:19]),
    ("state", _FDP.TYPE_SFIXED32, 5, "<i4"),
    ("contact", _FDP.TYPE_BOOL, 0, "u1"),  # a bool varint is one byte: 0 or 1
    ("stiffness_n_per_m", _FDP.TYPE_DOUBLE, 1, "<f8"),
    ("tau_estimate_s", _FDP.TYPE_DOUBLE, 1, "<f8"),  # servo lag identified online [s]
]
assert tuple(name for name, *_ in _LAYOUT) == SAMPLE_DTYPE.names


def _varint(value: int) -> bytes:
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def _tag(number: int, wire_type: int) -> bytes:
    return _varint(number << 3 | wire_type)


def _sample_file_descriptor() -> descriptor_pb2.FileDescriptorProto:
    fdp = descriptor_pb2.FileDescriptorProto(
        name="cellctl/sample.proto", package="cellctl", syntax="proto3"
    )
    msg = fdp.message_type.add(name="Sample")
    for number, (name, pb_type, _wire, _np) in enumerate(_LAYOUT, start=1):
        msg.field.add(name=name, number=number, type=pb_type, label=_FDP.LABEL_OPTIONAL)
    return fdp


_SAMPLE_FDP = _sample_file_descriptor()
SAMPLE_SCHEMA_DATA: bytes = descriptor_pb2.FileDescriptorSet(file=[_SAMPLE_FDP]).SerializeToString()


def sample_message_class() -> Any:
    """A protobuf message class for ``cellctl.Sample`` (the slow, generic decoder)."""
    pool = descriptor_pool.DescriptorPool()
    pool.Add(_SAMPLE_FDP)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(SAMPLE_SCHEMA_NAME))


def _record_dtype() -> tuple[np.dtype[Any], np.ndarray]:
    """The packed dtype of one whole Message record and a template row with the tags set."""
    fields: list[tuple[str, Any]] = [
        ("opcode", "u1"),
        ("length", "<u8"),
        ("channel_id", "<u2"),
        ("sequence", "<u4"),
        ("log_time", "<u8"),
        ("publish_time", "<u8"),
    ]
    tags: dict[str, bytes] = {}
    for number, (name, _pb, wire, np_type) in enumerate(_LAYOUT, start=1):
        tag = _tag(number, wire)
        tags[f"tag_{name}"] = tag
        fields.append((f"tag_{name}", ("u1", (len(tag),))))
        fields.append((f"v_{name}", np_type))
    dtype = np.dtype(fields)  # packed: no alignment padding, as on the wire
    template = np.zeros(1, dtype=dtype)
    template["opcode"] = MESSAGE_OPCODE
    template["length"] = dtype.itemsize - 9
    for key, tag in tags.items():
        template[key] = np.frombuffer(tag, dtype=np.uint8)
    return dtype, template


RECORD_DTYPE, _TEMPLATE = _record_dtype()
RECORD_BYTES = RECORD_DTYPE.itemsize
SAMPLE_MESSAGE_BYTES = RECORD_BYTES - RECORD_HEADER_BYTES
_TAG_FIELDS = [name for name in RECORD_DTYPE.names or () if name.startswith("tag_")]


def encode_records(
    rows: np.ndarray, channel_id: int, log_time_ns: np.ndarray, publish_time_ns: np.ndarray | int
) -> np.ndarray:
    """MCAP Message records, one per row, as a packed array: ``.tobytes()`` is the wire form."""
    out = np.empty(rows.shape[0], dtype=RECORD_DTYPE)
    out[...] = _TEMPLATE[0]
    out["channel_id"] = channel_id
    out["sequence"] = rows["cycle"]
    out["log_time"] = log_time_ns
    out["publish_time"] = publish_time_ns
    for name in SAMPLE_DTYPE.names or ():
        out[f"v_{name}"] = rows[name]
    return out


def decode_records(records: np.ndarray) -> np.ndarray:
    """Sample rows from records of ``RECORD_DTYPE`` (checked with :func:`valid_records`)."""
    rows = np.empty(records.shape[0], dtype=SAMPLE_DTYPE)
    for name in SAMPLE_DTYPE.names or ():
        rows[name] = records[f"v_{name}"]
    return rows


def _constant_bytes() -> tuple[np.ndarray, np.ndarray]:
    """Byte positions in a record that every sample record shares (opcode, length, tags)."""
    names = ["opcode", "length", *_TAG_FIELDS]
    fields: dict[str, Any] = dict(RECORD_DTYPE.fields or {})
    positions = np.concatenate(
        [np.arange(fields[n][1], fields[n][1] + fields[n][0].itemsize) for n in names]
    )
    return positions, _TEMPLATE.view(np.uint8)[positions]


_CONST_POS, _CONST_BYTES = _constant_bytes()


def valid_records(records: np.ndarray, channel_id: int) -> np.ndarray:
    """Mask of the records that are fixed-layout sample messages of ``channel_id``."""
    raw = records.view(np.uint8).reshape(records.shape[0], RECORD_BYTES)
    ok = np.all(raw[:, _CONST_POS] == _CONST_BYTES, axis=1)
    ok &= (records["channel_id"] == channel_id) & (records["v_contact"] <= 1)
    return np.asarray(ok, dtype=bool)


def decode_message(data: bytes, message_class: Any) -> np.ndarray:
    """One sample row from any valid ``cellctl.Sample`` encoding (the generic, slow path)."""
    msg = message_class.FromString(data)
    row = np.zeros(1, dtype=SAMPLE_DTYPE)
    for name in SAMPLE_DTYPE.names or ():
        row[name] = getattr(msg, name)
    return row
