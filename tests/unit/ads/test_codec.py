"""Frame codec: AMS/TCP framing, AMS header, command payloads, notification stream."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from fakes.ads.codec import (
    AddNotificationRequest,
    AmsHeader,
    DeleteNotificationRequest,
    FrameError,
    PayloadError,
    ReadRequest,
    ReadWriteRequest,
    StreamDeframer,
    WriteControlRequest,
    WriteRequest,
    decode_add_notification,
    decode_data_response,
    decode_device_info,
    decode_packet,
    decode_request,
    decode_state,
    encode_add_notification,
    encode_data_response,
    encode_device_info,
    encode_error,
    encode_packet,
    encode_request,
    encode_state,
    format_net_id,
    parse_net_id,
)
from fakes.ads.constants import STATE_FLAGS_REQUEST, Command
from fakes.ads.stream import Stamp, decode_notification, encode_notification

HEADER = AmsHeader(
    parse_net_id("5.1.2.3.1.1"), 851, parse_net_id("10.0.0.7.1.1"), 32905,
    Command.READ, STATE_FLAGS_REQUEST, 0, 0, 0x01020304,
)  # fmt: skip


def test_net_id_round_trip_and_errors() -> None:
    assert format_net_id(parse_net_id("5.1.2.3.1.1")) == "5.1.2.3.1.1"
    for bad in ("1.2.3.4.5", "1.2.3.4.5.256", "a.b.c.d.e.f"):
        with pytest.raises(ValueError):
            parse_net_id(bad)


def test_packet_layout_matches_the_spec() -> None:
    frame = encode_packet(HEADER, b"\xaa\xbb")
    assert frame[:6] == b"\x00\x00" + (32 + 2).to_bytes(4, "little")
    assert frame[6:12] == bytes([5, 1, 2, 3, 1, 1])
    assert frame[12:14] == (851).to_bytes(2, "little")
    assert frame[22:24] == (2).to_bytes(2, "little")  # command
    assert frame[24:26] == b"\x04\x00"  # state flags
    assert frame[26:30] == (2).to_bytes(4, "little")  # data length
    assert frame[34:38] == (0x01020304).to_bytes(4, "little")
    packet = decode_packet(frame[6:])
    assert packet.header == AmsHeader(*[*vars(HEADER).values()][:6], 2, 0, 0x01020304)
    assert packet.data == b"\xaa\xbb"


def test_response_header_swaps_addresses() -> None:
    response = HEADER.response(8, error_code=7)
    assert response.target_net_id == HEADER.source_net_id
    assert response.target_port == HEADER.source_port
    assert response.source_port == 851
    assert response.state_flags == 0x0005  # ADS command | response (spec: state flags)
    assert (response.error_code, response.invoke_id) == (7, HEADER.invoke_id)


def test_decode_packet_rejects_inconsistent_lengths() -> None:
    frame = bytearray(encode_packet(HEADER, b"1234"))
    with pytest.raises(FrameError):
        decode_packet(bytes(frame[6:20]))
    frame[26:30] = (5).to_bytes(4, "little")
    with pytest.raises(FrameError):
        decode_packet(bytes(frame[6:]))


@given(st.lists(st.binary(max_size=300), min_size=1, max_size=8), st.data())
def test_deframer_handles_split_and_coalesced_frames(
    payloads: list[bytes], data: st.DataObject
) -> None:
    stream = b"".join(encode_packet(HEADER, p) for p in payloads)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=20)))
    deframer = StreamDeframer()
    bodies: list[bytes] = []
    for start, end in zip([0, *cuts], [*cuts, len(stream)], strict=True):
        bodies += [body for _, body in deframer.feed(stream[start:end])]
    assert [decode_packet(b).data for b in bodies] == payloads
    assert deframer.pending_bytes == 0


def test_deframer_keeps_partial_frames_and_bounds_length() -> None:
    deframer = StreamDeframer(max_frame_bytes=100)
    frame = encode_packet(HEADER, b"x" * 10)
    assert deframer.feed(frame[:-1]) == []
    assert len(deframer.feed(frame[-1:])) == 1
    with pytest.raises(FrameError):
        deframer.feed(b"\x00\x00" + (101).to_bytes(4, "little"))


REQUESTS = [
    (Command.READ, ReadRequest(0x4040, 12, 8)),
    (Command.WRITE, WriteRequest(0xF005, 0x3000001, b"\x01\x02\x03")),
    (Command.READ_WRITE, ReadWriteRequest(0xF003, 0, 4, b"GVL.x\x00")),
    (Command.WRITE_CONTROL, WriteControlRequest(16, 0, b"")),
    (Command.ADD_NOTIFICATION, AddNotificationRequest(0x4040, 0, 4, 3, 50_000, 10_000)),
    (Command.DELETE_NOTIFICATION, DeleteNotificationRequest(17)),
]


@pytest.mark.parametrize(("command", "request_"), REQUESTS)
def test_request_round_trip(command: int, request_: object) -> None:
    raw = encode_request(request_)  # type: ignore[arg-type]
    assert decode_request(command, raw) == request_
    if raw:
        with pytest.raises(PayloadError):
            decode_request(command, raw[:-1])


def test_add_notification_request_is_40_bytes() -> None:
    assert len(encode_request(REQUESTS[4][1])) == 40  # type: ignore[arg-type]


def test_responses_round_trip() -> None:
    assert decode_data_response(encode_data_response(0, b"abc")) == (0, b"abc")
    assert decode_state(encode_state(0, 15, 0)) == (0, 15, 0)
    assert decode_add_notification(encode_add_notification(0, 9)) == (0, 9)
    info = encode_device_info(0, 3, 1, 4024, "Plc30 App")
    assert len(info) == 24
    assert decode_device_info(info) == (0, 3, 1, 4024, "Plc30 App")
    with pytest.raises(PayloadError):
        decode_data_response(encode_data_response(0, b"abc")[:-1])


def test_error_responses_keep_the_shape_of_the_command() -> None:
    assert len(encode_error(Command.READ, 0x701)) == 8
    assert len(encode_error(Command.READ_STATE, 0x701)) == 8
    assert len(encode_error(Command.READ_DEVICE_INFO, 0x701)) == 24
    assert len(encode_error(Command.WRITE, 0x701)) == 4


def test_notification_stream_round_trip() -> None:
    stamps = [
        Stamp(133_000_000_000_000_000, ((1, b"\x01\x00\x00\x00"), (2, b"xy"))),
        Stamp(133_000_000_000_010_000, ((1, b"\x02\x00\x00\x00"),)),
    ]
    raw = encode_notification(stamps)
    assert int.from_bytes(raw[:4], "little") == len(raw) - 4
    assert int.from_bytes(raw[4:8], "little") == 2
    assert decode_notification(raw) == stamps
    with pytest.raises(PayloadError):
        decode_notification(raw[:-1])
    with pytest.raises(PayloadError):
        decode_notification(raw + b"\0")
