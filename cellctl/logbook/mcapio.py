"""MCAP records on the wire: a chunked, indexed file writer and a record walker (MCAP spec v0).

The writer puts Header, Schema, Channel and Metadata records first, then one Chunk (zstd) plus
its Message Index records per call of :meth:`McapFile.write_chunk`, each written to the OS in one
piece, so a writer killed at any point leaves every finished chunk readable. :meth:`close` adds
Data End, the summary (schemas, channels, statistics, chunk and metadata indexes, summary offsets)
and the footer, with the CRCs the spec defines. The walker reads records in file order and stops
cleanly at the first incomplete one, which is what reading or recovering a killed writer's file
needs. Touches only the file objects it is given.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import BinaryIO

import numpy as np
import zstandard

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = (
    0x01,
    0x02,
    0x03,
    0x04,
    0x05,
    0x06,
)
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS, OP_METADATA = 0x07, 0x08, 0x0B, 0x0C
OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0D, 0x0E, 0x0F
_U64 = struct.Struct("<Q")
_ZSTD_LEVEL = 1  # fast; the samples compress ~40x anyway


def _s(text: str) -> bytes:
    raw = text.encode()
    return struct.pack("<I", len(raw)) + raw


def _map(entries: Mapping[str, str]) -> bytes:
    body = b"".join(_s(k) + _s(v) for k, v in entries.items())
    return struct.pack("<I", len(body)) + body


def record(opcode: int, content: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(content)) + content


def message_record(
    channel_id: int, sequence: int, log_ns: int, publish_ns: int, data: bytes
) -> bytes:
    return record(OP_MESSAGE, struct.pack("<HIQQ", channel_id, sequence, log_ns, publish_ns) + data)


@dataclass
class _ChunkIndex:
    start_ns: int
    end_ns: int
    offset: int
    length: int
    index_offsets: dict[int, int]
    index_length: int
    compressed_size: int
    uncompressed_size: int


@dataclass
class McapFile:
    """An MCAP file being written; records go to ``stream`` as soon as they are complete."""

    stream: BinaryIO
    schemas: dict[int, bytes] = field(default_factory=dict)  # id -> Schema record
    channels: dict[int, bytes] = field(default_factory=dict)  # id -> Channel record
    _pos: int = 0
    _crc: int = 0
    _chunks: list[_ChunkIndex] = field(default_factory=list)
    _metadata_index: list[tuple[int, int, str]] = field(default_factory=list)
    _counts: dict[int, int] = field(default_factory=dict)
    _start_ns: int | None = None
    _end_ns: int = 0
    _zstd: zstandard.ZstdCompressor = field(
        default_factory=lambda: zstandard.ZstdCompressor(level=_ZSTD_LEVEL)
    )

    def _write(self, data: bytes) -> None:
        self.stream.write(data)
        self.stream.flush()
        self._crc = zlib.crc32(data, self._crc)
        self._pos += len(data)

    def start(self, library: str) -> None:
        self._write(MAGIC + record(OP_HEADER, _s("") + _s(library)))

    def add_schema(self, schema_id: int, name: str, encoding: str, data: bytes) -> None:
        body = struct.pack("<H", schema_id) + _s(name) + _s(encoding)
        rec = record(OP_SCHEMA, body + struct.pack("<I", len(data)) + data)
        self.schemas[schema_id] = rec
        self._write(rec)

    def add_channel(self, channel_id: int, schema_id: int, topic: str, encoding: str) -> None:
        body = struct.pack("<HH", channel_id, schema_id) + _s(topic) + _s(encoding) + _map({})
        rec = record(OP_CHANNEL, body)
        self.channels[channel_id] = rec
        self._counts.setdefault(channel_id, 0)
        self._write(rec)

    def add_metadata(self, name: str, entries: Mapping[str, str]) -> None:
        rec = record(OP_METADATA, _s(name) + _map(entries))
        self._metadata_index.append((self._pos, len(rec), name))
        self._write(rec)

    def write_chunk(
        self, records: bytes, index: Mapping[int, tuple[np.ndarray, np.ndarray]]
    ) -> None:
        """One Chunk of message ``records`` and its Message Index records.

        ``index`` maps a channel id to (log times [ns], offsets of its records in ``records``).
        """
        if not index:
            return
        start_ns = min(int(t.min()) for t, _ in index.values())
        end_ns = max(int(t.max()) for t, _ in index.values())
        compressed = self._zstd.compress(records)
        head = struct.pack("<QQQI", start_ns, end_ns, len(records), zlib.crc32(records))
        chunk = record(OP_CHUNK, head + _s("zstd") + _U64.pack(len(compressed)) + compressed)
        pieces = [chunk]
        index_offsets: dict[int, int] = {}
        at = self._pos + len(chunk)
        for channel_id, (times, offsets) in sorted(index.items()):
            pairs = np.empty((times.size, 2), dtype="<u8")
            pairs[:, 0], pairs[:, 1] = times, offsets
            if times.size > 1 and not bool(np.all(times[1:] >= times[:-1])):
                pairs = pairs[np.argsort(times, kind="stable")]
            raw = pairs.tobytes()
            rec = record(OP_MESSAGE_INDEX, struct.pack("<HI", channel_id, len(raw)) + raw)
            index_offsets[channel_id] = at
            at += len(rec)
            pieces.append(rec)
            self._counts[channel_id] = self._counts.get(channel_id, 0) + int(times.size)
        self._chunks.append(
            _ChunkIndex(
                start_ns, end_ns, self._pos, len(chunk), index_offsets,
                at - self._pos - len(chunk), len(compressed), len(records),
            )
        )  # fmt: skip
        self._start_ns = start_ns if self._start_ns is None else min(self._start_ns, start_ns)
        self._end_ns = max(self._end_ns, end_ns)
        self._write(b"".join(pieces))

    def close(self) -> None:
        """Data End, summary, summary offsets, footer and the closing magic."""
        self._write(record(OP_DATA_END, struct.pack("<I", self._crc)))
        summary_start = self._pos
        groups: list[tuple[int, bytes]] = [
            (OP_SCHEMA, b"".join(self.schemas.values())),
            (OP_CHANNEL, b"".join(self.channels.values())),
            (OP_STATISTICS, record(OP_STATISTICS, self._statistics())),
            (OP_CHUNK_INDEX, b"".join(
                record(OP_CHUNK_INDEX, self._chunk_index(c)) for c in self._chunks
            )),
            (OP_METADATA_INDEX, b"".join(
                record(OP_METADATA_INDEX, struct.pack("<QQ", off, ln) + _s(name))
                for off, ln, name in self._metadata_index
            )),
        ]  # fmt: skip
        summary = bytearray()
        offsets = bytearray()
        for opcode, data in groups:
            if data:
                start = summary_start + len(summary)
                offsets += record(OP_SUMMARY_OFFSET, struct.pack("<BQQ", opcode, start, len(data)))
                summary += data
        offset_start = summary_start + len(summary)
        footer_head = struct.pack("<BQQQ", OP_FOOTER, 20, summary_start, offset_start)
        summary_crc = zlib.crc32(bytes(summary) + bytes(offsets) + footer_head)
        self._write(bytes(summary) + bytes(offsets) + footer_head + struct.pack("<I", summary_crc))
        self._write(MAGIC)

    def _statistics(self) -> bytes:
        counts = b"".join(struct.pack("<HQ", k, v) for k, v in sorted(self._counts.items()))
        return struct.pack(
            "<QHIIIIQQ", sum(self._counts.values()), len(self.schemas), len(self.channels), 0,
            len(self._metadata_index), len(self._chunks), self._start_ns or 0, self._end_ns,
        ) + struct.pack("<I", len(counts)) + counts  # fmt: skip

    @staticmethod
    def _chunk_index(c: _ChunkIndex) -> bytes:
        offsets = b"".join(struct.pack("<HQ", k, v) for k, v in sorted(c.index_offsets.items()))
        return (
            struct.pack("<QQQQ", c.start_ns, c.end_ns, c.offset, c.length)
            + struct.pack("<I", len(offsets)) + offsets
            + _U64.pack(c.index_length) + _s("zstd")
            + struct.pack("<QQ", c.compressed_size, c.uncompressed_size)
        )  # fmt: skip


# ---- reading ---------------------------------------------------------------------------------
class Truncated(Exception):
    """The data ends inside a record: the file was not closed."""


def walk(buf: bytes | memoryview, pos: int = 0) -> Iterator[tuple[int, int, int]]:
    """(opcode, content start, content end) of each record from ``pos``; stops at the end.

    Raises :class:`Truncated` when the last record is cut short.
    """
    n = len(buf)
    while pos < n:
        if pos + 9 > n:
            raise Truncated(pos)
        opcode = buf[pos]
        (length,) = _U64.unpack_from(buf, pos + 1)
        end = pos + 9 + length
        if end > n:
            raise Truncated(pos)
        yield opcode, pos + 9, end
        pos = end


def read_str(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    """The string at ``pos`` and the position after it; ``buf`` ends where its record ends."""
    (n,) = struct.unpack_from("<I", buf, pos)
    end = pos + 4 + n
    if end > len(buf):  # a damaged length: the string would take bytes of the next records
        raise ValueError(f"a string of {n} bytes runs past the end of its record")
    return bytes(buf[pos + 4 : end]).decode(), end


def read_map(buf: bytes | memoryview, pos: int) -> tuple[dict[str, str], int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    end, pos = pos + 4 + n, pos + 4
    if end > len(buf):
        raise ValueError(f"a map of {n} bytes runs past the end of its record")
    out: dict[str, str] = {}
    while pos < end:
        key, pos = read_str(buf, pos)
        out[key], pos = read_str(buf, pos)
    return out, end


def chunk_records(buf: bytes | memoryview, start: int, end: int) -> bytes:
    """The decompressed records of the Chunk record whose content is ``buf[start:end]``."""
    _t0, _t1, size, crc = struct.unpack_from("<QQQI", buf, start)
    compression, pos = read_str(buf, start + 28)
    (n,) = _U64.unpack_from(buf, pos)
    data = bytes(buf[pos + 8 : pos + 8 + n])
    if compression == "zstd":
        data = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    elif compression == "lz4":
        import lz4.frame

        data = lz4.frame.decompress(data)
    elif compression:
        raise ValueError(f"unsupported chunk compression {compression!r}")
    if len(data) != size or (crc and zlib.crc32(data) != crc):
        raise ValueError("chunk fails its size or CRC check")
    return data
