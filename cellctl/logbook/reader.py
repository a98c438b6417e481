"""Reading logbooks back: ``read_log``, ``log_info`` and ``recover`` (of a killed writer's file).

The reader walks the file's records in order, so it reads a closed file and the complete chunks
of a ``.partial`` alike; a truncated file is refused unless the caller allows it. Sample
messages in this logbook's fixed protobuf layout are decoded a run at a time with numpy; any
other valid ``cellctl.Sample`` encoding (another writer's) goes through the protobuf decoder.
Reads only the file it is given; ``recover`` writes only its output.
"""

from __future__ import annotations

import itertools
import json
import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from google.protobuf.message import DecodeError

from cellctl.errors import LogError
from cellctl.logbook import mcapio as io
from cellctl.logbook import messages as m
from cellctl.logbook.schema import (
    RECORD_BYTES,
    RECORD_DTYPE,
    SAMPLE_SCHEMA_NAME,
    decode_message,
    decode_records,
    sample_message_class,
    valid_records,
)
from cellctl.logbook.wrench import WRENCH_DTYPE, WRENCH_TOPIC, decode_wrench
from cellctl.samples import SAMPLE_DTYPE

_RUN_CHECK = 4096  # records checked at once for a run of fixed-layout samples


@dataclass(frozen=True)
class Event:
    log_time_ns: int
    t_s: float | None  # PLC time when the clock anchor is known
    level: str
    message: str
    name: str


@dataclass
class LogData:
    samples: np.ndarray
    events: list[Event]
    metadata: dict[str, dict[str, str]]
    state_names: dict[int, str]
    diagnostics: list[dict[str, Any]] = field(default_factory=list)
    complete: bool = True
    channel_counts: dict[str, int] = field(default_factory=dict)
    chunks: int = 0
    corrupt_chunks: int = 0  # chunks that failed their size or CRC check (not read)
    wrench: np.ndarray = field(default_factory=lambda: np.zeros(0, WRENCH_DTYPE))  # Net F/T


@dataclass
class _Raw:
    """What a walk over the file found, before decoding."""

    schemas: dict[int, tuple[str, str, bytes]] = field(default_factory=dict)
    channels: dict[int, tuple[int, str, str]] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    buf: memoryview = field(default_factory=lambda: memoryview(b""))  # the whole file
    chunk_spans: list[tuple[int, int]] = field(default_factory=list)  # contents of whole Chunks
    loose: list[bytes] = field(default_factory=list)  # messages outside chunks, as records
    complete: bool = False
    bad_chunks: int = 0
    good_end: int = 0  # file offset after the last record that was read whole


def _load(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        partial = path.with_name(path.name + ".partial")
        if partial.exists():
            raise LogError(
                f"{path} was never closed, only {partial} exists (its writer was stopped): "
                f"run `cellctl log recover {partial}`"
            ) from None
        raise LogError(f"no such log: {path}; check the path (cellctl writes FILE.mcap)") from None
    except IsADirectoryError:
        raise LogError(f"{path} is a directory, not an MCAP log") from None
    except OSError as exc:
        raise LogError(f"cannot read {path}: {exc.strerror}") from None


def _define(raw: _Raw, view: memoryview, opcode: int, start: int, end: int) -> None:
    """Note a Schema or Channel record (at the top level or inside a chunk) ending at ``end``.

    A length that runs past the record is a ValueError, not bytes of the records after it.
    """
    view = view[:end]
    if opcode == io.OP_SCHEMA:
        (sid,) = struct.unpack_from("<H", view, start)
        name, pos = io.read_str(view, start + 2)
        enc, pos = io.read_str(view, pos)
        (n,) = struct.unpack_from("<I", view, pos)
        if pos + 4 + n > end:
            raise ValueError(f"a schema's data of {n} bytes runs past the end of its record")
        raw.schemas[sid] = (name, enc, bytes(view[pos + 4 : pos + 4 + n]))
    else:
        cid, sid = struct.unpack_from("<HH", view, start)
        topic, pos = io.read_str(view, start + 4)
        enc, pos = io.read_str(view, pos)
        raw.channels[cid] = (sid, topic, enc)


def _define_top_level(raw: _Raw, path: Path, opcode: int, start: int, end: int) -> None:
    """A Schema, Channel or Metadata record outside the chunks; a malformed one is a LogError."""
    try:
        if opcode == io.OP_METADATA:
            record = raw.buf[:end]
            name, pos = io.read_str(record, start)
            raw.metadata[name], _ = io.read_map(record, pos)
        else:
            _define(raw, raw.buf, opcode, start, end)
    except (ValueError, struct.error) as exc:  # UnicodeDecodeError is a ValueError
        raise LogError(
            f"{path} has a malformed record at byte {start - 9} ({exc}): the file is damaged "
            "outside its chunks, so neither reading nor `cellctl log recover` can use it"
        ) from None


def _walk_file(path: Path) -> _Raw:
    buf = _load(path)
    if not buf.startswith(io.MAGIC):
        raise LogError(f"{path} is not an MCAP file (no MCAP magic at its start)")
    view = memoryview(buf)
    raw = _Raw(buf=view)
    try:
        for opcode, start, end in io.walk(view, len(io.MAGIC)):
            if opcode in (io.OP_SCHEMA, io.OP_CHANNEL, io.OP_METADATA):
                _define_top_level(raw, path, opcode, start, end)
            elif opcode == io.OP_CHUNK:
                raw.chunk_spans.append((start, end))
            elif opcode == io.OP_MESSAGE:
                raw.loose.append(bytes(view[start - 9 : end]))
            elif opcode == io.OP_DATA_END:
                raw.complete = bytes(view[-len(io.MAGIC) :]) == io.MAGIC
                raw.good_end = end
                break
            raw.good_end = end
    except io.Truncated:
        pass
    return raw


def _chunks(raw: _Raw) -> Iterator[bytes]:
    """The decompressed records of each whole chunk, one at a time (memory: one chunk)."""
    raw.bad_chunks = 0
    for start, end in raw.chunk_spans:
        try:
            data = io.chunk_records(raw.buf, start, end)
        except Exception:  # a corrupt chunk (e.g. a torn write): counted, not read
            raw.bad_chunks += 1
            continue
        yield data


def _records(data: bytes, raw: _Raw) -> Iterator[tuple[int, Any]]:
    """(channel, (offset, item)) per message: a run of sample records (numpy) or one record.

    Schema and Channel records met on the way (other writers put them in chunks) go to ``raw``.
    """
    view = memoryview(data)
    pos = 0
    n = len(data)
    sample_channel = _sample_channel(raw)
    while pos < n:
        opcode = data[pos]
        (length,) = struct.unpack_from("<Q", view, pos + 1)
        end = pos + 9 + length
        if end > n:
            raise ValueError("a record runs past the end of its chunk")
        if opcode != io.OP_MESSAGE:
            if opcode in (io.OP_SCHEMA, io.OP_CHANNEL):
                _define(raw, view, opcode, pos + 9, end)
                sample_channel = _sample_channel(raw)
            pos = end
            continue
        (cid,) = struct.unpack_from("<H", view, pos + 9)
        if cid == sample_channel and length == RECORD_BYTES - 9:
            count = min((n - pos) // RECORD_BYTES, _RUN_CHECK)
            block = np.frombuffer(data, RECORD_DTYPE, count, offset=pos)
            ok = valid_records(block, cid)
            k = count if bool(ok.all()) else int(np.argmin(ok))
            if k:
                yield cid, (pos, block[:k])
                pos += k * RECORD_BYTES
                continue
        yield cid, (pos, bytes(view[pos:end]))
        pos = end


def _sample_channel(raw: _Raw) -> int | None:
    for cid, (sid, _topic, enc) in raw.channels.items():
        schema = raw.schemas.get(sid)
        if enc == "protobuf" and schema is not None and schema[0] == SAMPLE_SCHEMA_NAME:
            return cid
    return None


def _topic(raw: _Raw, cid: int) -> str:
    channel = raw.channels.get(cid)
    return f"channel {cid}" if channel is None else channel[1]


def _decode(raw: _Raw) -> LogData:
    counts = {topic: 0 for _s, topic, _e in raw.channels.values()}
    blocks: list[np.ndarray] = []  # decoded rows of other writers' encodings
    runs: list[np.ndarray] = []  # rows of the fixed-layout sample records
    others: list[tuple[int, bytes]] = []
    slow_class: Any = None
    for data in itertools.chain(_chunks(raw), raw.loose):
        for cid, (_pos, item) in _records(data, raw):
            topic = _topic(raw, cid)
            if isinstance(item, np.ndarray):
                runs.append(decode_records(item))
                counts[topic] = counts.get(topic, 0) + item.shape[0]
                continue
            counts[topic] = counts.get(topic, 0) + 1
            if cid == _sample_channel(raw):  # another writer's encoding of the same schema
                slow_class = slow_class or sample_message_class()
                blocks.append(decode_message(item[31:], slow_class))
            else:
                others.append((cid, item))
    clock = raw.metadata.get("cellctl.clock")
    anchor = (
        None
        if clock is None
        else (int(clock["anchor_log_time_ns"]), float(clock["anchor_plc_time_s"]))
    )
    events: list[Event] = []
    diagnostics: list[dict[str, Any]] = []
    wrench: list[np.ndarray] = []
    for cid, rec in others:
        (log_ns,) = struct.unpack_from("<Q", rec, 15)
        payload = rec[31:]
        t_s = None if anchor is None else anchor[1] + (log_ns - anchor[0]) / 1e9
        if _topic(raw, cid) == "/cell/events":
            _ts, level, message, name = m.decode_log(payload)
            events.append(Event(log_ns, t_s, level, message, name))
        elif _topic(raw, cid) == "/cell/diagnostics":
            diagnostics.append({"log_time_ns": log_ns, **json.loads(payload)})
        elif _topic(raw, cid) == WRENCH_TOPIC:
            wrench.append(decode_wrench(payload))
    events.sort(key=lambda e: e.log_time_ns)
    samples = np.empty(sum(r.size for r in runs), dtype=SAMPLE_DTYPE)
    at = 0
    for r in runs:  # slices, not np.concatenate: that is slow for structured arrays
        samples[at : at + r.size] = r
        at += r.size
    if blocks:  # rows in another writer's encoding (rare): its order is unknown, so all by PLC time
        samples = np.concatenate([samples, *blocks])
        samples = samples[np.argsort(samples["t_s"], kind="stable")]
    names = {int(k): v for k, v in raw.metadata.get("cellctl.state_names", {}).items()}
    return LogData(
        samples, events, raw.metadata, names, diagnostics, raw.complete, counts,
        len(raw.chunk_spans) - raw.bad_chunks, raw.bad_chunks,
        np.concatenate(wrench) if wrench else np.zeros(0, WRENCH_DTYPE),
    )  # fmt: skip


def read_log(path: str | os.PathLike[str], *, allow_partial: bool = False) -> LogData:
    """Everything in a logbook; a truncated file only with ``allow_partial`` (its whole chunks)."""
    p = Path(path)
    raw = _walk_file(p)
    if not raw.complete and not allow_partial:
        raise LogError(
            f"{p} is truncated (its writer did not close it): run `cellctl log recover {p}` "
            "to rebuild it from its complete chunks, or pass --recover to read them as they are"
        )
    try:
        log = _decode(raw)
    except (ValueError, KeyError, struct.error) as exc:
        raise LogError(
            f"{p} has a malformed record ({exc}); try `cellctl log recover {p}`"
        ) from None
    except DecodeError as exc:  # a well-formed record whose payload is not a cellctl.Sample
        raise LogError(
            f"{p} has a /cell/samples message that is not a cellctl.Sample ({exc}): the file "
            "was written so, and its samples cannot be read"
        ) from None
    if log.corrupt_chunks and not allow_partial:
        raise LogError(
            f"{p}: {log.corrupt_chunks} chunk(s) fail their CRC check: run "
            f"`cellctl log recover {p}` to keep the good ones, or pass --recover to read them"
        )
    return log


def sample_gaps(cycles: np.ndarray) -> tuple[list[dict[str, int]], int]:
    """Gaps in the cycle numbers (UDINT, wrapping): [{after_cycle, missing}], total missing."""
    if cycles.size < 2:
        return [], 0
    step = np.diff(cycles.astype(np.uint32))  # wraps modulo 2^32 like the PLC counter
    stride = int(np.median(step)) or 1
    at = np.flatnonzero((step != stride) & (step < 2**31))
    gaps = [{"after_cycle": int(cycles[i]), "missing": int(step[i]) // stride - 1} for i in at]
    gaps = [g for g in gaps if g["missing"] > 0]
    return gaps, sum(g["missing"] for g in gaps)


def log_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Channels and counts, duration, metadata, complete or partial, and sample gaps."""
    log = read_log(path, allow_partial=True)
    t = log.samples["t_s"]
    gaps, lost = sample_gaps(log.samples["cycle"])
    return {
        "file": str(path),
        "complete": log.complete,
        "chunks": log.chunks,
        "corrupt_chunks": log.corrupt_chunks,
        "channels": log.channel_counts,
        "samples": int(log.samples.size),
        "start_t_s": float(t[0]) if t.size else None,
        "duration_s": float(t[-1] - t[0]) if t.size else 0.0,
        "lost_samples": lost,
        "gaps": gaps,
        "events": len(log.events),
        "wrench_records": int(log.wrench.size),
        "metadata": {k: v for k, v in log.metadata.items() if k != "cellctl.clock"},
    }


def _chunk_index(data: bytes, raw: _Raw) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    times: dict[int, list[np.ndarray]] = {}
    offsets: dict[int, list[np.ndarray]] = {}
    for cid, (pos, item) in _records(data, raw):
        if isinstance(item, np.ndarray):
            t = item["log_time"].astype(np.uint64)
            off = pos + np.arange(item.shape[0], dtype=np.uint64) * RECORD_BYTES
        else:
            t = np.array(struct.unpack_from("<Q", item, 15), np.uint64)
            off = np.array([pos], np.uint64)
        times.setdefault(cid, []).append(t)
        offsets.setdefault(cid, []).append(off)
    return {cid: (np.concatenate(times[cid]), np.concatenate(offsets[cid])) for cid in times}


def recover(
    src: str | os.PathLike[str], dst: str | os.PathLike[str] | None = None
) -> dict[str, Any]:
    """Rebuild a valid, indexed MCAP file at ``dst`` from the complete chunks of ``src``."""
    s = Path(src)
    if not s.exists() and s.with_name(s.name + ".partial").exists():
        s = s.with_name(s.name + ".partial")  # the name the pass was given; its writer died
    raw = _walk_file(s)
    chunks: list[bytes] = []
    indexes: list[dict[int, tuple[np.ndarray, np.ndarray]]] = []
    for data in _chunks(raw):
        try:
            indexes.append(_chunk_index(data, raw))  # also finds in-chunk definitions
        except (ValueError, KeyError, struct.error):  # a record inside is malformed: left out
            raw.bad_chunks += 1
            continue
        chunks.append(data)
    if raw.complete and not raw.bad_chunks:
        raise LogError(
            f"{s} is a complete log; it needs no recovery (read it with `cellctl replay`)"
        )
    if dst is None:
        name = s.name.removesuffix(".partial")
        d = s.with_name(name if name != s.name else f"{s.stem}.recovered.mcap")
    else:
        d = Path(dst)
    if d.exists():
        raise LogError(f"{d} exists; choose another output with -o OUT (nothing was written)")
    tmp = d.with_name(d.name + ".recovering")
    with open(tmp, "wb") as stream:
        out = io.McapFile(stream)
        out.start("cellctl log recover")
        for sid, (name, enc, data) in sorted(raw.schemas.items()):
            out.add_schema(sid, name, enc, data)
        for cid, (sid, topic, enc) in sorted(raw.channels.items()):
            out.add_channel(cid, sid, topic, enc)
        for name, entries in raw.metadata.items():
            out.add_metadata(name, entries)
        for data, index in zip(chunks, indexes, strict=True):
            out.write_chunk(data, index)
        out.close()
    os.replace(tmp, d)
    log = read_log(d)
    t = log.samples["t_s"]
    return {
        "source": str(s),
        "output": str(d),
        "chunks": len(chunks),
        "corrupt_chunks": raw.bad_chunks,
        "samples": int(log.samples.size),
        "last_t_s": float(t[-1]) if t.size else None,
        "dropped_bytes": s.stat().st_size - raw.good_end,
    }
