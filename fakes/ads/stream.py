"""The device notification stream (ADS command 8, server -> client): stamps of samples.

Pure codec, little endian.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from fakes.ads.codec import PayloadError

_U32 = struct.Struct("<I")
_NOTE_HEAD = struct.Struct("<II")
_STAMP_HEAD = struct.Struct("<QI")
_SAMPLE_HEAD = struct.Struct("<II")


def _need(data: bytes, size: int, what: str) -> None:
    if len(data) < size:
        raise PayloadError(f"{what} payload of {len(data)} bytes, needs at least {size}")


@dataclass(frozen=True)
class Stamp:
    """Samples taken at one instant; ``filetime`` counts 100 ns since 1601-01-01 UTC."""

    filetime: int
    samples: tuple[tuple[int, bytes], ...]  # (notification handle, data)


def encode_notification(stamps: list[Stamp]) -> bytes:
    """Payload of a device notification::

        +--------+--------+----------------------------------------------------------+
        | length | stamps | stamp 1 .. n                                             |
        | u32    | u32    |  +----------+---------+------------------------------+   |
        +--------+--------+  | FILETIME | samples | sample: handle u32, size u32, |   |
                             | u64      | u32     |         data[size]            |   |
                             +----------+---------+------------------------------+   |

    ``length`` counts the bytes after itself (stamps field included).
    """
    parts = [b""]
    for stamp in stamps:
        parts.append(_STAMP_HEAD.pack(stamp.filetime, len(stamp.samples)))
        for handle, data in stamp.samples:
            parts.append(_SAMPLE_HEAD.pack(handle, len(data)))
            parts.append(data)
    body = _U32.pack(len(stamps)) + b"".join(parts)
    return _U32.pack(len(body)) + body


def decode_notification(data: bytes) -> list[Stamp]:
    _need(data, _NOTE_HEAD.size, "device notification")
    length, count = _NOTE_HEAD.unpack_from(data)
    if length != len(data) - 4:
        raise PayloadError(f"notification announces {length} bytes, carries {len(data) - 4}")
    pos = _NOTE_HEAD.size
    stamps: list[Stamp] = []
    for _ in range(count):
        _need(data, pos + _STAMP_HEAD.size, "notification stamp")
        filetime, n_samples = _STAMP_HEAD.unpack_from(data, pos)
        pos += _STAMP_HEAD.size
        samples: list[tuple[int, bytes]] = []
        for _ in range(n_samples):
            _need(data, pos + _SAMPLE_HEAD.size, "notification sample")
            handle, size = _SAMPLE_HEAD.unpack_from(data, pos)
            pos += _SAMPLE_HEAD.size
            _need(data, pos + size, "notification sample data")
            samples.append((handle, bytes(data[pos : pos + size])))
            pos += size
        stamps.append(Stamp(filetime, tuple(samples)))
    if pos != len(data):
        raise PayloadError(f"{len(data) - pos} bytes left after the last notification stamp")
    return stamps
