"""Sub-requests of ADS sum commands: many reads, writes or notifications in one round trip.

Pure codec, little endian. Sum commands (index offset = number of sub-requests n)::

    0xF080 read:       write n x (ig, io, length)              read n x result, then the data
                                                                 (each slot its full length)
    0xF081 write:      write n x (ig, io, length), data...      read n x result
    0xF082 read/write: write n x (ig, io, rlen, wlen), data...  read n x (result, length), data
    0xF085 add notes:  write n x (ig, io, length, mode,         read n x (result, handle)
                                   max delay, cycle, res[16])
    0xF086 del notes:  write n x handle                          read n x result
"""

from __future__ import annotations

import struct

from fakes.ads.codec import AddNotificationRequest, PayloadError

_U32 = struct.Struct("<I")
_SUM_READ = struct.Struct("<III")
_SUM_RW = struct.Struct("<IIII")
_ADD_NOTE = struct.Struct("<IIIIII16s")


def _need(data: bytes, size: int, what: str) -> None:
    if len(data) < size:
        raise PayloadError(f"{what}: {len(data)} bytes, needs at least {size}")


def _check_count(data: bytes, count: int, item: int, what: str) -> None:
    if count * item > len(data):
        raise PayloadError(f"{what}: {count} sub-requests need {count * item} bytes")


def decode_sum_read(data: bytes, count: int) -> list[tuple[int, int, int]]:
    _check_count(data, count, _SUM_READ.size, "sum read")
    return [_SUM_READ.unpack_from(data, i * _SUM_READ.size) for i in range(count)]


def encode_sum_read(items: list[tuple[int, int, int]]) -> bytes:
    return b"".join(_SUM_READ.pack(*item) for item in items)


def decode_sum_write(data: bytes, count: int) -> list[tuple[int, int, bytes]]:
    heads = decode_sum_read(data, count)
    pos = count * _SUM_READ.size
    out: list[tuple[int, int, bytes]] = []
    for ig, io, length in heads:
        _need(data, pos + length, "sum write data")
        out.append((ig, io, bytes(data[pos : pos + length])))
        pos += length
    return out


def encode_sum_write(items: list[tuple[int, int, bytes]]) -> bytes:
    heads = b"".join(_SUM_READ.pack(ig, io, len(d)) for ig, io, d in items)
    return heads + b"".join(d for _, _, d in items)


def decode_sum_read_write(data: bytes, count: int) -> list[tuple[int, int, int, bytes]]:
    _check_count(data, count, _SUM_RW.size, "sum read/write")
    pos = count * _SUM_RW.size
    out: list[tuple[int, int, int, bytes]] = []
    for i in range(count):
        ig, io, read_length, write_length = _SUM_RW.unpack_from(data, i * _SUM_RW.size)
        _need(data, pos + write_length, "sum read/write data")
        out.append((ig, io, read_length, bytes(data[pos : pos + write_length])))
        pos += write_length
    return out


def encode_sum_read_write(items: list[tuple[int, int, int, bytes]]) -> bytes:
    heads = b"".join(_SUM_RW.pack(ig, io, rl, len(d)) for ig, io, rl, d in items)
    return heads + b"".join(d for *_, d in items)


def decode_sum_add_notifications(data: bytes, count: int) -> list[AddNotificationRequest]:
    _check_count(data, count, _ADD_NOTE.size, "sum add notifications")
    out: list[AddNotificationRequest] = []
    for i in range(count):
        ig, io, length, mode, delay, cycle, _ = _ADD_NOTE.unpack_from(data, i * _ADD_NOTE.size)
        out.append(AddNotificationRequest(ig, io, length, mode, delay, cycle))
    return out


def decode_sum_handles(data: bytes, count: int) -> list[int]:
    _check_count(data, count, 4, "sum delete notifications")
    return [_U32.unpack_from(data, 4 * i)[0] for i in range(count)]
