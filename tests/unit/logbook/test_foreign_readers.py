"""The logbook read by readers nobody here wrote: mcap's reader with mcap-protobuf-support's
decoder (CRCs checked), and Google's protobuf runtime on the file's own FileDescriptorSet."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import NonSeekingReader, make_reader
from mcap_protobuf.decoder import DecoderFactory

from cellctl.samples import SAMPLE_DTYPE


def test_mcap_reader_with_protobuf_decoder_reads_every_sample(
    pass_log: Path, rows: np.ndarray
) -> None:
    with pass_log.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()], validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        topics = {c.topic: c.id for c in summary.channels.values()}
        assert summary.statistics.channel_message_counts[topics["/cell/samples"]] == rows.size
        decoded = [d for _s, _c, _m, d in reader.iter_decoded_messages(topics=["/cell/samples"])]
    assert len(decoded) == rows.size
    for name in SAMPLE_DTYPE.names or ():
        got = np.array([getattr(d, name) for d in decoded])
        assert np.array_equal(got, rows[name]), name


def test_events_and_tool_are_foxglove_messages(pass_log: Path, rows: np.ndarray) -> None:
    with pass_log.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        logs = [
            (s.name, d) for s, _c, _m, d in reader.iter_decoded_messages(topics=["/cell/events"])
        ]
        tools = [
            (s.name, m, d) for s, _c, m, d in reader.iter_decoded_messages(topics=["/cell/tool"])
        ]
    assert [n for n, _ in logs] == ["foxglove.Log", "foxglove.Log"]
    assert [(d.level, d.message, d.name) for _n, d in logs] == [
        (2, "pass start", "cellctl"),  # foxglove.Log.Level INFO
        (3, "pass end", "supervisor"),  # WARNING
    ]
    name, msg, first = tools[0]
    assert name == "foxglove.FrameTransform"
    assert (first.parent_frame_id, first.child_frame_id) == ("world", "tool")
    assert first.translation.z == rows["z"][0] and first.rotation.w == 1.0
    assert first.timestamp.ToNanoseconds() == msg.log_time


def test_json_channels_decode_as_json(pass_log: Path) -> None:
    with pass_log.open("rb") as fh:
        msgs = list(make_reader(fh).iter_messages(topics=["/cell/state", "/cell/diagnostics"]))
    states = [json.loads(m.data) for _s, c, m in msgs if c.topic == "/cell/state"]
    assert [s["state_name"] for s in states[:3]] == ["ARMED", "APPROACH", "CONTACT"]
    assert all(c.message_encoding == "json" and s.encoding == "jsonschema" for s, c, _m in msgs)


def test_googles_runtime_decodes_with_the_schema_in_the_file(
    pass_log: Path, rows: np.ndarray
) -> None:
    with pass_log.open("rb") as fh:
        reader = make_reader(fh)
        it = reader.iter_messages(topics=["/cell/samples"])
        schema, _c, message = next(it)
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
    sample = cls.FromString(message.data)
    assert sample.cycle == rows["cycle"][0] and sample.z == rows["z"][0]
    assert sample.state == rows["state"][0] and sample.contact == bool(rows["contact"][0])


def test_non_seeking_reader_streams_the_whole_file(pass_log: Path, rows: np.ndarray) -> None:
    with pass_log.open("rb") as fh:
        n = sum(1 for _s, c, _m in NonSeekingReader(fh, validate_crcs=True).iter_messages()
                if c.topic == "/cell/samples")  # fmt: skip
    assert n == rows.size


def test_a_log_from_another_writer_is_read_through_the_generic_decoder(
    tmp_path: Path, rows: np.ndarray
) -> None:
    """mcap-protobuf-support's writer, Google's serialization (zero fields left out, so every
    message has its own length): read_log still gets every row back."""
    from mcap_protobuf.writer import Writer

    from cellctl.logbook import read_log
    from cellctl.logbook.schema import sample_message_class

    cls = sample_message_class()
    names = SAMPLE_DTYPE.names or ()
    part = rows[:700]
    path = tmp_path / "other.mcap"
    with path.open("wb") as fh, Writer(fh) as w:
        for row in part.tolist():
            t = int(row[1] * 1e9)
            w.write_message("/cell/samples", cls(**dict(zip(names, row, strict=True))), t, t)
    log = read_log(path)
    assert np.array_equal(log.samples, part)


def test_the_data_section_crc_covers_every_byte_before_data_end(pass_log: Path) -> None:
    import struct
    import zlib

    data = pass_log.read_bytes()
    # footer: opcode, length 20, summary_start, summary_offset_start, summary_crc; then magic
    (summary_start,) = struct.unpack_from("<Q", data, len(data) - 8 - 29 + 9)
    data_end = summary_start - 13  # Data End: opcode, length 4, data_section_crc
    assert data[data_end] == 0x0F
    (crc,) = struct.unpack_from("<I", data, data_end + 9)
    assert crc == zlib.crc32(data[:data_end])
