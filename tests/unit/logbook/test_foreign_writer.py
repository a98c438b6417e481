"""Logs written by writers nobody here wrote, read and recovered by the logbook.

mcap's own ``Writer`` and mcap-protobuf-support's ``Writer`` frame records their way: schemas and
channels inside the chunks, zstd, lz4 or no compression, Message Index
records after each chunk, or no chunks at all. Google's protobuf runtime encodes ``cellctl.Sample``
without its zero fields, so those messages take the reader's generic path; a message with every
field set is byte for byte the fixed layout and takes the fast path, in the middle of the others.
"""

from __future__ import annotations

import json
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zstandard
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.Log_pb2 import Log
from mcap import records as mr
from mcap.data_stream import RecordBuilder
from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_protobuf.writer import Writer as ProtobufWriter

from cellctl.errors import LogError
from cellctl.logbook import log_info, read_log, recover
from cellctl.logbook.schema import SAMPLE_SCHEMA_DATA, encode_records, sample_message_class
from cellctl.logbook.wrench import WRENCH_DTYPE, WRENCH_SCHEMA_DATA, encode_wrench
from cellctl.samples import SAMPLE_DTYPE, empty_samples

ANCHOR_NS = 1_750_000_000_000_000_000  # log time of PLC time T0_S
T0_S = 40.0
N = 240


def foreign_rows() -> np.ndarray:
    """N rows at 1 ms; the first 30 and then every third row have every field non-zero (then
    Google's encoding is the fixed layout), the others have zeros that Google's encoder leaves
    out."""
    rows = empty_samples(N)
    k = np.arange(N)
    full = (k % 3 == 0) | (k < 30)
    rows["cycle"] = 7000 + k
    rows["t_s"] = T0_S + k * 0.001
    for j, name in enumerate(SAMPLE_DTYPE.names or ()):
        if SAMPLE_DTYPE[name].kind == "f" and name != "t_s":
            rows[name] = np.where(full, 0.5 + j + 0.001 * k, 0.0)
    rows["state"] = np.where(full, 3, np.where(k < N // 2, 0, -2))
    rows["contact"] = full
    return rows


def log_ns(t_s: float) -> int:
    return ANCHOR_NS + round((t_s - T0_S) * 1e9)


CLOCK = {"anchor_log_time_ns": str(ANCHOR_NS), "anchor_plc_time_s": repr(T0_S)}


def write_with_protobuf_writer(path: Path, rows: np.ndarray, compression: CompressionType) -> None:
    cls = sample_message_class()
    with path.open("wb") as fh:
        writer = ProtobufWriter(fh, chunk_size=2500, compression=compression)
        writer._writer.add_metadata("cellctl.clock", CLOCK)
        writer._writer.add_metadata("cellctl.state_names", {"3": "CONTACT", "-2": "ODD"})
        for k, row in enumerate(rows):
            t = log_ns(float(row["t_s"]))
            values = dict(zip(SAMPLE_DTYPE.names or (), row.tolist(), strict=True))
            writer.write_message("/cell/samples", cls(**values), t, t + 5, int(row["cycle"]))
            if k % 50 == 0:
                tool = FrameTransform(parent_frame_id="world", child_frame_id="tool")
                tool.translation.z = float(row["z"])
                writer.write_message("/cell/tool", tool, t, t)
            if k in (10, 200):
                msg = Log(level=4 if k == 10 else 1, message=f"at {k}", name="plc")
                msg.timestamp.FromNanoseconds(t)
                writer.write_message("/cell/events", msg, t, t)
        writer.finish()


def expected_events() -> list[tuple[int, float, str, str, str]]:
    return [
        (log_ns(T0_S + 0.010), pytest.approx(T0_S + 0.010, abs=1e-12), "error", "at 10", "plc"),
        (log_ns(T0_S + 0.200), pytest.approx(T0_S + 0.200, abs=1e-12), "debug", "at 200", "plc"),
    ]


@pytest.mark.parametrize(
    "compression", [CompressionType.ZSTD, CompressionType.LZ4, CompressionType.NONE]
)
def test_a_protobuf_writer_s_log_reads_in_full(tmp_path: Path, compression: Any) -> None:
    path = tmp_path / "foreign.mcap"
    rows = foreign_rows()
    write_with_protobuf_writer(path, rows, compression)
    with path.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    chunks = len(summary.chunk_indexes)
    assert chunks > 5  # many chunks, each with its own schema and channel records
    log = read_log(path)
    assert log.complete and log.chunks == chunks and log.corrupt_chunks == 0
    assert np.array_equal(log.samples, rows)
    assert log.channel_counts == {"/cell/samples": N, "/cell/tool": 5, "/cell/events": 2}
    assert [(e.log_time_ns, e.t_s, e.level, e.message, e.name) for e in log.events] == (
        expected_events()
    )
    assert log.state_names == {3: "CONTACT", -2: "ODD"}
    assert log.metadata["cellctl.clock"] == CLOCK
    info = log_info(path)
    assert (info["samples"], info["lost_samples"], info["gaps"]) == (N, 0, [])
    assert info["start_t_s"] == T0_S and info["duration_s"] == pytest.approx((N - 1) * 0.001)
    assert info["channels"] == log.channel_counts and info["events"] == 2


def test_a_foreign_file_without_chunks(tmp_path: Path) -> None:
    """mcap's Writer without chunking: every message a top-level record, ids of its choosing."""
    rows = foreign_rows()
    full = rows.copy()
    full["fx"] = 1.0  # every field non-zero: fixed-layout records, as the fast path reads them
    full["state"] = 2
    full["contact"] = True
    full["cycle"] += 1  # no zero cycle either
    path = tmp_path / "loose.mcap"
    with path.open("wb") as fh:
        w = McapWriter(fh, use_chunking=False)
        w.start(library="someone else")
        w.add_metadata("cellctl.clock", CLOCK)
        other = w.register_schema("other.Thing", "jsonschema", b"{}")
        other_channel = w.register_channel("/other", "json", other)  # not ours: counted only
        sample_schema = w.register_schema("cellctl.Sample", "protobuf", SAMPLE_SCHEMA_DATA)
        samples = w.register_channel("/cell/samples", "protobuf", sample_schema)
        diag_schema = w.register_schema("cellctl.Diagnostics", "jsonschema", b"{}")
        diag = w.register_channel("/cell/diagnostics", "json", diag_schema)
        wrench_schema = w.register_schema("cellctl.Wrench", "protobuf", WRENCH_SCHEMA_DATA)
        wrench = w.register_channel("/sensor/wrench", "protobuf", wrench_schema)
        times = np.array([log_ns(float(t)) for t in full["t_s"]], np.int64)
        records = encode_records(full, samples, times, times)
        for k, rec in enumerate(records):
            t = int(times[k])
            w.add_message(samples, t, rec.tobytes()[31:], t, int(full["cycle"][k]))
            if k % 100 == 0:
                w.add_message(other_channel, t, b'{"x": 1}', t)
                body = {"t_s": float(full["t_s"][k]), "lost": k}
                w.add_message(diag, t, json.dumps(body).encode(), t)
        ft = np.zeros(2, WRENCH_DTYPE)
        ft["rdt_sequence"], ft["fz"], ft["t_s"] = [5, 6], [-9.5, -9.75], [0.0, 0.001]
        for j, frow in enumerate(ft):
            w.add_message(wrench, ANCHOR_NS + j, encode_wrench(frow), ANCHOR_NS + j)
        w.add_message(99, ANCHOR_NS, b"?", ANCHOR_NS)  # a channel never declared
        w.finish()
    log = read_log(path)
    assert log.complete and log.chunks == 0
    assert np.array_equal(log.samples, full)
    assert log.channel_counts == {
        "/other": 3,
        "/cell/samples": N,
        "/cell/diagnostics": 3,
        "/sensor/wrench": 2,
        "channel 99": 1,
    }
    assert log.diagnostics == [
        {"log_time_ns": log_ns(float(full["t_s"][k])), "t_s": float(full["t_s"][k]), "lost": k}
        for k in (0, 100, 200)
    ]
    assert np.array_equal(log.wrench, ft)
    assert log.events == [] and log.state_names == {}


def test_a_foreign_file_cut_inside_a_chunk_is_recovered(tmp_path: Path) -> None:
    rows = foreign_rows()
    whole = tmp_path / "whole.mcap"
    write_with_protobuf_writer(whole, rows, CompressionType.ZSTD)
    with whole.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    index = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    k = len(index) // 2
    cut_chunk = index[k]
    cut_at = cut_chunk.chunk_start_offset + cut_chunk.chunk_length // 2
    src = tmp_path / "cut.mcap"
    src.write_bytes(whole.read_bytes()[:cut_at])
    with pytest.raises(Exception, match="truncated"):
        read_log(src)
    report = recover(src)
    out = tmp_path / "cut.recovered.mcap"  # a name without ".partial" gets ".recovered"
    kept = rows[[log_ns(float(t)) <= index[k - 1].message_end_time for t in rows["t_s"]]]
    assert 0 < kept.size < N
    assert report == {
        "source": str(src),
        "output": str(out),
        "chunks": k,
        "corrupt_chunks": 0,
        "samples": kept.size,
        "last_t_s": float(kept["t_s"][-1]),
        "dropped_bytes": cut_at - cut_chunk.chunk_start_offset,
    }
    assert not out.with_name(out.name + ".recovering").exists()
    log = read_log(out)
    assert np.array_equal(log.samples, kept)
    assert log.metadata["cellctl.clock"] == CLOCK
    events = [e for e in expected_events() if e[0] <= index[k - 1].message_end_time]
    assert [(e.log_time_ns, e.t_s, e.level, e.message, e.name) for e in log.events] == events
    with out.open("rb") as fh:  # the schemas that were only inside chunks are in the summary
        reader = make_reader(fh, validate_crcs=True)
        got = reader.get_summary()
        assert got is not None and got.statistics is not None
        assert {s.name for s in got.schemas.values()} == {
            "cellctl.Sample",
            "foxglove.FrameTransform",
            "foxglove.Log",
        }
        topics = {c.id: c.topic for c in got.channels.values()}
        counts = {topics[c]: n for c, n in got.statistics.channel_message_counts.items()}
        assert counts["/cell/samples"] == kept.size
        assert len(got.chunk_indexes) == k
        n = sum(1 for _ in reader.iter_messages(topics=["/cell/samples"], log_time_order=False))
        assert n == kept.size


# ---- files built record by record with mcap's own record classes ---------------------------


def build(*recs: Any) -> bytes:
    out = RecordBuilder()
    for rec in recs:
        rec.write(out)
    return bytes(out.end())


def chunk_of(inner: bytes, *, compression: str, crc: bool = True, size: int | None = None) -> Any:
    if compression == "zstd":  # a streamed frame: no content size in its header
        data = zstandard.ZstdCompressor(write_content_size=False).compress(inner)
    else:
        data = inner
    return mr.Chunk(compression=compression, data=data, message_start_time=ANCHOR_NS,
                    message_end_time=ANCHOR_NS + 10**9,
                    uncompressed_crc=zlib.crc32(inner) if crc else 0,
                    uncompressed_size=len(inner) if size is None else size)  # fmt: skip


def test_a_cut_file_with_high_ids_and_a_streamed_zstd_chunk_is_recovered(tmp_path: Path) -> None:
    """Schema and channel ids past 2^15 (uint16 in the spec), a zstd frame without its content
    size (as streaming compressors write it), a chunk without CRC, a message on a channel no
    record declares; no summary (the writer died)."""
    rows = foreign_rows()[:6]
    full = rows.copy()
    full["cycle"] += 1
    full["contact"], full["state"], full["fx"] = True, 4, 2.0
    times = np.array([log_ns(float(t)) for t in full["t_s"]], np.int64)
    records = encode_records(full, 50_000, times, times)
    schema = mr.Schema(id=40_000, name="cellctl.Sample", encoding="protobuf",
                       data=SAMPLE_SCHEMA_DATA)  # fmt: skip
    channel = mr.Channel(id=50_000, topic="/cell/samples", message_encoding="protobuf",
                         schema_id=40_000, metadata={})  # fmt: skip
    log_schema = mr.Schema(id=7, name="foxglove.Log", encoding="protobuf", data=b"")
    defs = [
        log_schema,  # a protobuf channel declared before the samples: not the sample channel
        mr.Channel(id=7, topic="/cell/events", message_encoding="protobuf", schema_id=7,
                   metadata={}),
        mr.Channel(id=8, topic="/raw", message_encoding="json", schema_id=0,
                   metadata={}),  # schema 0: no schema, as the spec allows
        schema,
        channel,
        mr.Channel(id=50_001, topic="/replay/samples", message_encoding="protobuf",
                   schema_id=40_000, metadata={}),  # a second channel of the same schema
    ]  # fmt: skip
    msgs = [mr.Message(channel_id=50_000, sequence=int(full["cycle"][k]), log_time=int(times[k]),
                       publish_time=int(times[k]), data=records[k].tobytes()[31:])
            for k in range(6)]  # fmt: skip
    replay = [mr.Message(channel_id=50_001, sequence=0, log_time=int(times[k]), publish_time=0,
                         data=records[k].tobytes()[31:]) for k in range(3)]  # fmt: skip
    first = [m for pair in zip(msgs[:3], replay, strict=True) for m in pair]  # interleaved
    second = msgs[3:]
    stray = mr.Message(channel_id=99, sequence=0, log_time=ANCHOR_NS, publish_time=0, data=b"?")
    body = build(
        mr.Header(profile="", library="built by hand"),
        mr.Metadata(name="cellctl.clock", metadata=CLOCK),
        chunk_of(build(*defs, *first, stray), compression="zstd"),
        chunk_of(build(*second), compression="", crc=False),
    )
    src = tmp_path / "hand.mcap.partial"
    src.write_bytes(b"\x89MCAP0\r\n" + body)
    report = recover(src)
    assert (report["chunks"], report["samples"], report["dropped_bytes"]) == (2, 6, 0)
    log = read_log(tmp_path / "hand.mcap")
    assert np.array_equal(log.samples, full)
    assert log.channel_counts == {"/cell/events": 0, "/raw": 0, "/cell/samples": 6,
                                  "/replay/samples": 3, "channel 99": 1}  # fmt: skip
    with (tmp_path / "hand.mcap").open("rb") as fh:
        summary = make_reader(fh, validate_crcs=True).get_summary()
    assert summary is not None and summary.statistics is not None
    counts = summary.statistics.channel_message_counts
    assert counts == {7: 0, 8: 0, 50_000: 6, 50_001: 3, 99: 1}
    assert [(c.id, c.schema_id, c.topic) for c in summary.channels.values()] == [
        (7, 7, "/cell/events"), (8, 0, "/raw"), (50_000, 40_000, "/cell/samples"),
        (50_001, 40_000, "/replay/samples"),
    ]  # fmt: skip
    assert {s.id: (s.name, s.data) for s in summary.schemas.values()} == {
        7: ("foxglove.Log", b""),
        40_000: ("cellctl.Sample", SAMPLE_SCHEMA_DATA),
    }
    offsets = {k for ci in summary.chunk_indexes for k in ci.message_index_offsets}
    assert offsets == {50_000, 50_001, 99}


def test_a_chunk_whose_size_is_wrong_is_corrupt_even_without_a_crc(tmp_path: Path) -> None:
    rows = foreign_rows()[:1]
    times = np.array([ANCHOR_NS], np.int64)
    rec = encode_records(rows, 1, times, times)[0].tobytes()
    inner = build(
        mr.Schema(id=1, name="cellctl.Sample", encoding="protobuf", data=SAMPLE_SCHEMA_DATA),
        mr.Channel(id=1, topic="/cell/samples", message_encoding="protobuf", schema_id=1,
                   metadata={}),
    ) + rec  # fmt: skip
    body = build(mr.Header(profile="", library="by hand"),
                 chunk_of(inner, compression="", crc=False, size=len(inner) + 1))  # fmt: skip
    path = tmp_path / "bad.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + body)
    log = read_log(path, allow_partial=True)
    assert (log.chunks, log.corrupt_chunks, log.samples.size) == (0, 1, 0)


@pytest.mark.parametrize("keep", [3, 5, 8])
def test_a_file_cut_inside_a_record_header_is_truncated(tmp_path: Path, keep: int) -> None:
    path = tmp_path / "cut.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + build(mr.Header(profile="", library="x"))[:keep])
    with pytest.raises(LogError, match="truncated"):
        read_log(path)
    assert read_log(path, allow_partial=True).samples.size == 0


def test_a_record_running_past_its_chunk_is_a_malformed_record(tmp_path: Path) -> None:
    inner = build(
        mr.Schema(id=1, name="cellctl.Sample", encoding="protobuf", data=SAMPLE_SCHEMA_DATA),
        mr.Channel(id=1, topic="/cell/samples", message_encoding="protobuf", schema_id=1,
                   metadata={}),
    ) + b"\x05" + (1000).to_bytes(8, "little") + b"abc"  # fmt: skip
    path = tmp_path / "bad.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + build(mr.Header(profile="", library="by hand"),
                                               chunk_of(inner, compression="")))  # fmt: skip
    with pytest.raises(LogError) as err:
        read_log(path, allow_partial=True)
    assert str(err.value) == (
        f"{path} has a malformed record (a record runs past the end of its chunk); "
        f"try `cellctl log recover {path}`"
    )
    with pytest.raises(LogError) as err:
        read_log(path)
    assert str(err.value) == (
        f"{path} is truncated (its writer did not close it): run `cellctl log recover {path}` "
        "to rebuild it from its complete chunks, or pass --recover to read them as they are"
    )


def test_the_reader_s_words_for_missing_and_unreadable_files(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    partial = tmp_path / "run.mcap.partial"
    partial.write_bytes(b"\x89MCAP0\r\n")
    with pytest.raises(LogError) as err:
        read_log(path)
    assert str(err.value) == (
        f"{path} was never closed, only {partial} exists (its writer was stopped): "
        f"run `cellctl log recover {partial}`"
    )
    long = tmp_path / ("x" * 300 + ".mcap")  # longer than a file name may be
    with pytest.raises(LogError) as err:
        read_log(long)
    assert str(err.value) == f"cannot read {long}: File name too long"


def test_rows_at_the_same_plc_time_keep_the_order_they_were_read_in(tmp_path: Path) -> None:
    """40 rows at five PLC times, every other one with zero fields (the generic decoder): the
    rows are merged by PLC time with a stable sort, so at each time the fixed-layout rows come
    in file order, then the others in theirs."""
    k = np.arange(40)
    rows = foreign_rows()[:40]
    rows["t_s"] = T0_S + ((k * 7) % 5) * 0.001
    rows["cycle"] = 100 + k
    full = k % 2 == 0
    for name in SAMPLE_DTYPE.names or ():
        if SAMPLE_DTYPE[name].kind == "f" and name != "t_s":
            rows[name] = np.where(full, 1.5, 0.0)
    rows["state"], rows["contact"] = np.where(full, 3, 0), full
    path = tmp_path / "same.mcap"
    write_with_protobuf_writer(path, rows, CompressionType.ZSTD)
    met = [i for i in range(40) if full[i]] + [i for i in range(40) if not full[i]]
    expected = sorted(met, key=lambda i: float(rows["t_s"][i]))  # Python's sort is stable
    assert read_log(path).samples["cycle"].tolist() == [100 + i for i in expected]


# ---- log times in the upper half of MCAP's uint64 ---------------------------------------------

HIGH_NS = 2**63 + 1_000  # a log time past int64's range (MCAP log times are uint64 ns)


def test_log_times_past_2_63_are_read_and_recovered_as_unsigned(tmp_path: Path) -> None:
    """Events at uint64 log times of 2^63 ns and more, read back and recovered unchanged."""
    times = [HIGH_NS + k * 1_000_000 for k in range(40)]  # one event a ms
    whole = tmp_path / "high.mcap"
    with whole.open("wb") as fh:
        writer = ProtobufWriter(fh, chunk_size=400, compression=CompressionType.ZSTD)
        writer._writer.add_metadata(
            "cellctl.clock", {"anchor_log_time_ns": str(HIGH_NS), "anchor_plc_time_s": "40.0"}
        )
        for k, t in enumerate(times):
            msg = Log(level=2 if k % 2 else 3, message=f"event {k}", name="plc")
            msg.timestamp.FromNanoseconds(t)
            writer.write_message("/cell/events", msg, t, t)
        writer.finish()
    got = read_log(whole).events
    assert [e.log_time_ns for e in got] == times
    assert [e.t_s for e in got] == [pytest.approx(40.0 + k * 0.001, abs=1e-9) for k in range(40)]
    assert [(e.level, e.message) for e in got[:2]] == [("warning", "event 0"), ("info", "event 1")]
    with whole.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    index = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(index) >= 3
    last = index[-1]
    src = tmp_path / "high-cut.mcap"  # cut inside its last chunk
    src.write_bytes(whole.read_bytes()[: last.chunk_start_offset + last.chunk_length // 2])
    report = recover(src)
    kept = [t for t in times if t <= index[-2].message_end_time]
    assert report["chunks"] == len(index) - 1 and report["corrupt_chunks"] == 0
    out = Path(report["output"])
    assert [e.log_time_ns for e in read_log(out).events] == kept
    with out.open("rb") as fh:  # the summary's times as mcap's reader reads them (uint64)
        reader = make_reader(fh, validate_crcs=True)
        rec = reader.get_summary()
        assert rec is not None and rec.statistics is not None
        assert rec.statistics.message_start_time == HIGH_NS
        assert rec.statistics.message_end_time == kept[-1]
        assert [(c.message_start_time, c.message_end_time) for c in rec.chunk_indexes] == [
            (c.message_start_time, c.message_end_time) for c in index[:-1]
        ]
        assert [m.log_time for _s, _c, m in reader.iter_messages()] == kept


def test_recover_writes_under_a_temporary_name_until_the_file_is_whole(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The output appears under its name only when complete: until then it is OUT.recovering."""
    from cellctl.logbook import mcapio

    whole = tmp_path / "whole.mcap"
    write_with_protobuf_writer(whole, foreign_rows(), CompressionType.ZSTD)
    src = tmp_path / "cut.mcap"
    src.write_bytes(whole.read_bytes()[: whole.stat().st_size // 2])
    whole.unlink()
    seen: list[list[str]] = []
    close = mcapio.McapFile.close

    def close_and_look(self: Any) -> None:
        seen.append(sorted(p.name for p in tmp_path.iterdir()))
        close(self)

    monkeypatch.setattr(mcapio.McapFile, "close", close_and_look)
    recover(src)
    assert seen == [["cut.mcap", "cut.recovered.mcap.recovering"]]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.mcap", "cut.recovered.mcap"]


# ---- lengths that run past their record --------------------------------------------------------


def _raw_record(opcode: int, content: bytes) -> bytes:
    return bytes([opcode]) + len(content).to_bytes(8, "little") + content


def _raw_str(text: str, length: int | None = None) -> bytes:
    raw = text.encode()
    return (len(raw) if length is None else length).to_bytes(4, "little") + raw


HEADER = build(mr.Header(profile="", library="x"))  # 9 + 4 + 4 + 1 bytes: 18


@pytest.mark.parametrize(
    ("record", "what"),
    [
        (  # a channel whose message encoding says 2^31 + 3 bytes (7 are left in its record)
            _raw_record(0x04, b"\x01\x00\x01\x00" + _raw_str("/t") + _raw_str("json", 2**31 + 3)
                        + bytes(4)),
            f"a string of {2**31 + 3} bytes",
        ),
        (  # a channel whose topic is 10 bytes longer than its record
            _raw_record(0x04, b"\x01\x00\x01\x00" + _raw_str("/t", 12)),
            "a string of 12 bytes",
        ),
        (  # a schema whose data says 2^31 + 5 bytes
            _raw_record(0x03, b"\x01\x00" + _raw_str("n") + _raw_str("jsonschema")
                        + (2**31 + 5).to_bytes(4, "little") + b"{}"),
            f"a schema's data of {2**31 + 5} bytes",
        ),
        (  # a schema whose data is one byte longer than its record holds
            _raw_record(0x03, b"\x01\x00" + _raw_str("n") + _raw_str("jsonschema")
                        + (3).to_bytes(4, "little") + b"{}"),
            "a schema's data of 3 bytes",
        ),
        (  # a metadata record whose map says 2^31 bytes
            _raw_record(0x0C, _raw_str("m") + (2**31).to_bytes(4, "little")
                        + _raw_str("k") + _raw_str("v")),
            f"a map of {2**31} bytes",
        ),
        (  # a metadata record whose value is 2 bytes longer than its record
            _raw_record(0x0C, _raw_str("m") + (10).to_bytes(4, "little")
                        + _raw_str("k") + _raw_str("v", 3)),
            "a string of 3 bytes",
        ),
    ],
)  # fmt: skip
def test_a_length_past_its_record_outside_the_chunks_is_a_clear_error(
    tmp_path: Path, record: bytes, what: str
) -> None:
    """MCAP strings, maps and schema data carry a uint32 length (the spec's Serialization);
    one that runs past its record must not take the bytes of the records after it."""
    path = tmp_path / "bad.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + HEADER + record + b"\x89MCAP0\r\n")
    message = (
        f"{path} has a malformed record at byte {8 + 18} ({what} runs past the end of its "
        "record): the file is damaged outside its chunks, so neither reading nor "
        "`cellctl log recover` can use it"
    )
    for call in (lambda: read_log(path, allow_partial=True), lambda: recover(path)):
        with pytest.raises(LogError) as err:
            call()
        assert str(err.value) == message
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.mcap"]  # nothing written


def test_a_length_past_its_record_inside_a_chunk_is_a_malformed_record(tmp_path: Path) -> None:
    inner = _raw_record(0x04, b"\x01\x00\x01\x00" + _raw_str("/t") + _raw_str("json", 2**31 + 3)
                        + bytes(4)) + build(mr.Message(channel_id=1, sequence=0, log_time=5,
                                                       publish_time=5, data=b"{}"))  # fmt: skip
    path = tmp_path / "bad.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + HEADER + build(chunk_of(inner, compression="")))
    with pytest.raises(LogError) as err:
        read_log(path, allow_partial=True)
    assert str(err.value) == (
        f"{path} has a malformed record (a string of {2**31 + 3} bytes runs past the end of "
        f"its record); try `cellctl log recover {path}`"
    )


def test_bytes_after_a_schema_s_data_are_not_part_of_it(tmp_path: Path) -> None:
    """The MCAP spec lets later versions append fields to a record; a reader ignores them. A
    schema record with one byte after its data keeps its data, here through a recovery."""
    schema = _raw_record(0x03, b"\x01\x00" + _raw_str("thing") + _raw_str("jsonschema")
                         + _raw_str("{}") + b"\x07")  # fmt: skip
    channel = build(mr.Channel(id=1, topic="/t", message_encoding="json", schema_id=1,
                               metadata={}))  # fmt: skip
    inner = build(mr.Message(channel_id=1, sequence=0, log_time=5, publish_time=5, data=b"{}"))
    src = tmp_path / "cut.mcap"  # no Data End: a file its writer did not close
    src.write_bytes(b"\x89MCAP0\r\n" + HEADER + schema + channel
                    + build(chunk_of(inner, compression="")))  # fmt: skip
    out = Path(recover(src)["output"])
    with out.open("rb") as fh:
        summary = make_reader(fh, validate_crcs=True).get_summary()
    assert summary is not None
    assert [(s.id, s.name, s.encoding, s.data) for s in summary.schemas.values()] == [
        (1, "thing", "jsonschema", b"{}")
    ]


def _chunk_with_a_record_past_its_end() -> Any:
    inner = build(
        mr.Schema(id=1, name="cellctl.Sample", encoding="protobuf", data=SAMPLE_SCHEMA_DATA),
        mr.Channel(id=1, topic="/cell/samples", message_encoding="protobuf", schema_id=1,
                   metadata={}),
    ) + b"\x05" + (1000).to_bytes(8, "little") + b"abc"  # fmt: skip
    return chunk_of(inner, compression="")


@pytest.mark.parametrize("closed", [False, True])
def test_recover_leaves_out_a_chunk_with_a_malformed_record(tmp_path: Path, closed: bool) -> None:
    """A chunk that passes its CRC but holds a record running past its end is dropped as
    corrupt, like the one before it that fails its size check; the good chunk after them is
    kept. A closed file with such a chunk is recovered too: reading it says to recover it."""
    good = build(mr.Message(channel_id=2, sequence=0, log_time=ANCHOR_NS, publish_time=0,
                            data=b"x"))  # fmt: skip
    channel = mr.Channel(id=2, topic="/t", message_encoding="raw", schema_id=0, metadata={})
    tail: list[Any] = [mr.DataEnd(data_section_crc=0)] if closed else []
    path = tmp_path / "bad.mcap"
    path.write_bytes(
        b"\x89MCAP0\r\n"
        + build(mr.Header(profile="", library="by hand"), channel,
                chunk_of(good, compression="", size=1), _chunk_with_a_record_past_its_end(),
                chunk_of(good, compression=""), *tail)
        + (b"\x89MCAP0\r\n" if closed else b"")
    )  # fmt: skip
    with pytest.raises(LogError, match="malformed record"):
        read_log(path, allow_partial=True)
    report = recover(path, tmp_path / "out.mcap")
    assert (report["chunks"], report["corrupt_chunks"], report["samples"]) == (1, 2, 0)
    log = read_log(tmp_path / "out.mcap")
    assert log.complete and log.chunks == 1 and log.corrupt_chunks == 0
    assert log.channel_counts["/t"] == 1


def test_a_row_in_another_encoding_orders_the_samples_by_plc_time(tmp_path: Path) -> None:
    """cellctl's writer writes its own fixed layout in PLC-time order, which the reader keeps; a
    row in another valid encoding (here the bool `contact` as the varint 2, which cellctl never
    writes) marks another writer, whose rows may come in any order, and the samples are then
    ordered by PLC time (stably), as the rows of the generic decoder are."""
    full = foreign_rows()[:6]
    full["contact"], full["state"], full["fx"] = True, 4, 2.0
    full["t_s"] = full["t_s"][::-1].copy()  # written newest first
    times = np.array([log_ns(float(t)) for t in full["t_s"]], np.int64)
    records = encode_records(full, 3, times, times)
    records["v_contact"][2] = 2
    schema = mr.Schema(id=1, name="cellctl.Sample", encoding="protobuf", data=SAMPLE_SCHEMA_DATA)
    channel = mr.Channel(id=3, topic="/cell/samples", message_encoding="protobuf", schema_id=1,
                         metadata={})  # fmt: skip
    msgs = [mr.Message(channel_id=3, sequence=k, log_time=int(times[k]), publish_time=int(times[k]),
                       data=records[k].tobytes()[31:]) for k in range(6)]  # fmt: skip
    path = tmp_path / "other.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + build(
        mr.Header(profile="", library="another writer"),
        mr.Metadata(name="cellctl.clock", metadata=CLOCK),
        chunk_of(build(schema, channel, *msgs), compression=""),
    ))  # fmt: skip
    samples = read_log(path, allow_partial=True).samples
    assert samples["cycle"].tolist() == full["cycle"][::-1].tolist()  # oldest first
    assert bool(np.all(samples["contact"]))
    records["v_contact"][2] = 1  # cellctl's own layout throughout: file order kept
    msgs[2] = mr.Message(channel_id=3, sequence=2, log_time=int(times[2]),
                         publish_time=int(times[2]), data=records[2].tobytes()[31:])  # fmt: skip
    path.write_bytes(b"\x89MCAP0\r\n" + build(
        mr.Header(profile="", library="another writer"),
        mr.Metadata(name="cellctl.clock", metadata=CLOCK),
        chunk_of(build(schema, channel, *msgs), compression=""),
    ))  # fmt: skip
    assert read_log(path, allow_partial=True).samples["cycle"].tolist() == full["cycle"].tolist()


def test_a_sample_message_that_is_not_a_sample_is_a_clear_error(tmp_path: Path) -> None:
    """Another writer's /cell/samples message whose payload is not a cellctl.Sample protobuf
    (b"\\xff\\xff": a truncated varint): reading says what is wrong, in one line."""
    path = tmp_path / "garbage.mcap"
    with path.open("wb") as fh:
        writer = McapWriter(fh)
        writer.start()
        sid = writer.register_schema("cellctl.Sample", "protobuf", SAMPLE_SCHEMA_DATA)
        cid = writer.register_channel("/cell/samples", "protobuf", sid)
        writer.add_message(cid, log_time=ANCHOR_NS, data=b"\xff\xff", publish_time=ANCHOR_NS)
        writer.finish()
    with pytest.raises(LogError) as err:
        read_log(path)
    assert str(err.value).startswith(
        f"{path} has a /cell/samples message that is not a cellctl.Sample ("
    )
    assert str(err.value).endswith("): the file was written so, and its samples cannot be read")
    assert "\n" not in str(err.value)
    with pytest.raises(LogError, match=r"is not a cellctl\.Sample"):
        log_info(path)
