"""AMS/TCP framing, the AMS header and the payloads of ADS commands 1-9 (sans-I/O).

Bytes in, records out: nothing here touches a socket. All integers are little endian.

AMS/TCP frame (what travels on TCP port 48898)::

    +----------+-----------+---------------------------+----------------------+
    | reserved | length    | AMS header (32 bytes)     | ADS data             |
    | u16 = 0  | u32       |                           | (header.length bytes)|
    +----------+-----------+---------------------------+----------------------+
               |<----------------------- length ------------------------------>|

AMS header::

    +----------------+-------------+----------------+-------------+
    | target NetId 6 | target port | source NetId 6 | source port |
    |                | u16         |                | u16         |
    +---------+------------+------------+------------+------------+
    | command | state flags| data length| error code | invoke id  |
    | u16     | u16        | u32        | u32        | u32        |
    +---------+------------+------------+------------+------------+

Command payloads (request -> response)::

    1 read device info  ()                              -> result u32, major u8, minor u8,
                                                           build u16, name char[16]
    2 read              ig u32, io u32, length u32      -> result u32, length u32, data
    3 write             ig u32, io u32, length u32, data-> result u32
    4 read state        ()                              -> result u32, ads state u16,
                                                           device state u16
    5 write control     ads state u16, device state u16,-> result u32
                        length u32, data
    6 add notification  ig u32, io u32, length u32,     -> result u32, handle u32
                        mode u32, max delay u32,
                        cycle time u32, reserved[16]    (times in 100 ns)
    7 delete notif.     handle u32                      -> result u32
    8 device notif.     (server -> client, no response) see ``fakes.ads.stream``
    9 read/write        ig u32, io u32, read length u32,-> result u32, length u32, data
                        write length u32, data
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from fakes.ads.constants import (
    AMS_HEADER_SIZE,
    AMS_TCP_HEADER_SIZE,
    STATE_FLAGS_RESPONSE,
    Command,
)

_TCP_HEADER = struct.Struct("<HI")
_AMS_HEADER = struct.Struct("<6sH6sHHHIII")
_U32 = struct.Struct("<I")
_RESULT_LENGTH = struct.Struct("<II")
_IG_IO_LEN = struct.Struct("<III")
_IG_IO_LEN_LEN = struct.Struct("<IIII")
_STATE = struct.Struct("<IHH")
_CONTROL = struct.Struct("<HHI")
_ADD_NOTE = struct.Struct("<IIIIII16s")
_DEVICE_INFO = struct.Struct("<IBBH16s")

DEFAULT_MAX_FRAME_BYTES = 16 * 1024 * 1024  # bound on one AMS/TCP frame; larger closes the link


class FrameError(ValueError):
    """The byte stream or a frame cannot be parsed; the connection cannot be trusted further."""


class PayloadError(ValueError):
    """A command payload is too short or inconsistent; answered with an ADS error code."""


def parse_net_id(text: str) -> bytes:
    """``"5.1.2.3.1.1"`` -> 6 bytes."""
    parts = text.strip().split(".")
    if len(parts) != 6:
        raise ValueError(f"AMS NetId needs six dotted numbers, got {text!r}")
    try:
        values = [int(p) for p in parts]
    except ValueError as exc:
        raise ValueError(f"AMS NetId needs six dotted numbers, got {text!r}") from exc
    if any(not 0 <= v <= 255 for v in values):
        raise ValueError(f"AMS NetId parts must be 0..255, got {text!r}")
    return bytes(values)


def format_net_id(net_id: bytes) -> str:
    return ".".join(str(b) for b in net_id)


@dataclass(frozen=True)
class AmsHeader:
    target_net_id: bytes
    target_port: int
    source_net_id: bytes
    source_port: int
    command: int
    state_flags: int
    length: int
    error_code: int
    invoke_id: int

    def response(self, length: int, error_code: int = 0) -> AmsHeader:
        """The header of the answer: addresses swapped, response flag set, same invoke id."""
        return AmsHeader(
            self.source_net_id,
            self.source_port,
            self.target_net_id,
            self.target_port,
            self.command,
            STATE_FLAGS_RESPONSE,
            length,
            error_code,
            self.invoke_id,
        )


@dataclass(frozen=True)
class AmsPacket:
    header: AmsHeader
    data: bytes


def encode_packet(header: AmsHeader, data: bytes) -> bytes:
    """A complete AMS/TCP frame; ``header.length`` is replaced by ``len(data)``."""
    ams = _AMS_HEADER.pack(
        header.target_net_id,
        header.target_port,
        header.source_net_id,
        header.source_port,
        header.command,
        header.state_flags,
        len(data),
        header.error_code,
        header.invoke_id,
    )
    return _TCP_HEADER.pack(0, AMS_HEADER_SIZE + len(data)) + ams + data


def decode_packet(body: bytes) -> AmsPacket:
    """An AMS packet from the body of one AMS/TCP frame (AMS header + data)."""
    if len(body) < AMS_HEADER_SIZE:
        raise FrameError(f"AMS packet of {len(body)} bytes is shorter than its 32-byte header")
    fields = _AMS_HEADER.unpack_from(body)
    header = AmsHeader(*fields)
    if header.length != len(body) - AMS_HEADER_SIZE:
        raise FrameError(
            f"AMS header says {header.length} data bytes, frame carries {len(body) - 32}"
        )
    return AmsPacket(header, bytes(body[AMS_HEADER_SIZE:]))


class StreamDeframer:
    """Cuts a TCP byte stream into AMS/TCP frames, whatever the segment boundaries.

    ``feed`` returns every complete frame as ``(tcp_command, body)``; a partial frame stays
    buffered. A frame longer than ``max_frame_bytes`` raises ``FrameError`` (the stream is then
    unusable: the caller closes the connection).
    """

    def __init__(self, max_frame_bytes: int = DEFAULT_MAX_FRAME_BYTES) -> None:
        self.max_frame_bytes = max_frame_bytes
        self._buffer = bytearray()

    @property
    def pending_bytes(self) -> int:
        return len(self._buffer)

    def feed(self, chunk: bytes) -> list[tuple[int, bytes]]:
        if not self._buffer and len(chunk) >= AMS_TCP_HEADER_SIZE:
            # The usual case, one whole request per segment: no copy through the buffer.
            tcp_command, length = _TCP_HEADER.unpack_from(chunk)
            if len(chunk) == AMS_TCP_HEADER_SIZE + length and length <= self.max_frame_bytes:
                return [(tcp_command, chunk[AMS_TCP_HEADER_SIZE:])]
        self._buffer += chunk
        frames: list[tuple[int, bytes]] = []
        start = 0
        buf = self._buffer
        while len(buf) - start >= AMS_TCP_HEADER_SIZE:
            tcp_command, length = _TCP_HEADER.unpack_from(buf, start)
            if length > self.max_frame_bytes:
                raise FrameError(f"AMS/TCP frame of {length} bytes exceeds the bound")
            end = start + AMS_TCP_HEADER_SIZE + length
            if end > len(buf):
                break
            frames.append((tcp_command, bytes(buf[start + AMS_TCP_HEADER_SIZE : end])))
            start = end
        if start:
            del buf[:start]
        return frames


# --- Request payloads -------------------------------------------------------------------------


@dataclass(frozen=True)
class ReadRequest:
    index_group: int
    index_offset: int
    length: int


@dataclass(frozen=True)
class WriteRequest:
    index_group: int
    index_offset: int
    data: bytes


@dataclass(frozen=True)
class ReadWriteRequest:
    index_group: int
    index_offset: int
    read_length: int
    data: bytes


@dataclass(frozen=True)
class WriteControlRequest:
    ads_state: int
    device_state: int
    data: bytes


@dataclass(frozen=True)
class AddNotificationRequest:
    index_group: int
    index_offset: int
    length: int
    trans_mode: int
    max_delay_100ns: int
    cycle_time_100ns: int


@dataclass(frozen=True)
class DeleteNotificationRequest:
    handle: int


Request = (
    ReadRequest
    | WriteRequest
    | ReadWriteRequest
    | WriteControlRequest
    | AddNotificationRequest
    | DeleteNotificationRequest
    | None
)


def _need(data: bytes, size: int, what: str) -> None:
    if len(data) < size:
        raise PayloadError(f"{what} payload of {len(data)} bytes, needs at least {size}")


def _body(data: bytes, start: int, length: int, what: str) -> bytes:
    """The data after a request's fixed head, which must be exactly the announced length."""
    body = data[start:]
    if len(body) != length:
        raise PayloadError(f"{what} announces {length} bytes, carries {len(body)}")
    return bytes(body)


def decode_request(command: int, data: bytes) -> Request:
    """The request record of a command; ``None`` for commands without a payload (1, 4)."""
    if command in (Command.READ_DEVICE_INFO, Command.READ_STATE):
        return None
    if command == Command.READ:
        _need(data, _IG_IO_LEN.size, "read")
        return ReadRequest(*_IG_IO_LEN.unpack_from(data))
    if command == Command.WRITE:
        _need(data, _IG_IO_LEN.size, "write")
        ig, io, length = _IG_IO_LEN.unpack_from(data)
        return WriteRequest(ig, io, _body(data, _IG_IO_LEN.size, length, "write"))
    if command == Command.READ_WRITE:
        _need(data, _IG_IO_LEN_LEN.size, "read/write")
        ig, io, read_length, write_length = _IG_IO_LEN_LEN.unpack_from(data)
        body = _body(data, _IG_IO_LEN_LEN.size, write_length, "read/write")
        return ReadWriteRequest(ig, io, read_length, body)
    if command == Command.WRITE_CONTROL:
        _need(data, _CONTROL.size, "write control")
        ads_state, device_state, length = _CONTROL.unpack_from(data)
        body = _body(data, _CONTROL.size, length, "write control")
        return WriteControlRequest(ads_state, device_state, body)
    if command == Command.ADD_NOTIFICATION:
        _need(data, _ADD_NOTE.size, "add notification")
        ig, io, length, mode, max_delay, cycle, _ = _ADD_NOTE.unpack_from(data)
        return AddNotificationRequest(ig, io, length, mode, max_delay, cycle)
    if command == Command.DELETE_NOTIFICATION:
        _need(data, 4, "delete notification")
        return DeleteNotificationRequest(_U32.unpack_from(data)[0])
    raise PayloadError(f"command {command} has no request payload")


def encode_request(request: Request) -> bytes:
    """The payload of a request record (the client side; used by tests and benchmarks)."""
    if request is None:
        return b""
    if isinstance(request, ReadRequest):
        return _IG_IO_LEN.pack(request.index_group, request.index_offset, request.length)
    if isinstance(request, WriteRequest):
        head = _IG_IO_LEN.pack(request.index_group, request.index_offset, len(request.data))
        return head + request.data
    if isinstance(request, ReadWriteRequest):
        head = _IG_IO_LEN_LEN.pack(
            request.index_group, request.index_offset, request.read_length, len(request.data)
        )
        return head + request.data
    if isinstance(request, WriteControlRequest):
        return _CONTROL.pack(request.ads_state, request.device_state, len(request.data)) + (
            request.data
        )
    if isinstance(request, AddNotificationRequest):
        return _ADD_NOTE.pack(
            request.index_group,
            request.index_offset,
            request.length,
            request.trans_mode,
            request.max_delay_100ns,
            request.cycle_time_100ns,
            bytes(16),
        )
    return _U32.pack(request.handle)


# --- Response payloads ------------------------------------------------------------------------


def encode_result(result: int) -> bytes:
    """Response of write (3), write control (5) and delete notification (7)."""
    return _U32.pack(result)


def encode_data_response(result: int, data: bytes) -> bytes:
    """Response of read (2) and read/write (9)."""
    return _RESULT_LENGTH.pack(result, len(data)) + data


def encode_device_info(result: int, major: int, minor: int, build: int, name: str) -> bytes:
    return _DEVICE_INFO.pack(result, major, minor, build, name.encode("latin-1")[:15])


def encode_state(result: int, ads_state: int, device_state: int) -> bytes:
    return _STATE.pack(result, ads_state, device_state)


def encode_add_notification(result: int, handle: int) -> bytes:
    return _RESULT_LENGTH.pack(result, handle)


def encode_error(command: int, code: int) -> bytes:
    """A refusal shaped like the command's normal response (fields after the result zeroed)."""
    if command in (Command.READ, Command.READ_WRITE, Command.ADD_NOTIFICATION):
        return _RESULT_LENGTH.pack(code, 0)
    if command == Command.READ_STATE:
        return encode_state(code, 0, 0)
    if command == Command.READ_DEVICE_INFO:
        return encode_device_info(code, 0, 0, 0, "")
    return _U32.pack(code)


def decode_result(data: bytes) -> int:
    _need(data, 4, "result")
    return int(_U32.unpack_from(data)[0])


def decode_data_response(data: bytes) -> tuple[int, bytes]:
    _need(data, 8, "read response")
    result, length = _RESULT_LENGTH.unpack_from(data)
    body = data[8:]
    if len(body) != length:
        raise PayloadError(f"read response announces {length} bytes, carries {len(body)}")
    return int(result), bytes(body)


def decode_device_info(data: bytes) -> tuple[int, int, int, int, str]:
    _need(data, _DEVICE_INFO.size, "device info")
    result, major, minor, build, name = _DEVICE_INFO.unpack_from(data)
    return result, major, minor, build, name.split(b"\0", 1)[0].decode("latin-1")


def decode_state(data: bytes) -> tuple[int, int, int]:
    _need(data, _STATE.size, "read state")
    result, ads_state, device_state = _STATE.unpack_from(data)
    return int(result), int(ads_state), int(device_state)


def decode_add_notification(data: bytes) -> tuple[int, int]:
    _need(data, 8, "add notification response")
    result, handle = _RESULT_LENGTH.unpack_from(data)
    return int(result), int(handle)
