"""Every decoder turns arbitrary bytes into a record or a PayloadError/FrameError, nothing else;
and known frames, laid out by hand from the specification, decode to the right values."""

from __future__ import annotations

import contextlib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fakes.ads import entries, stream, sums
from fakes.ads.codec import (
    AddNotificationRequest,
    FrameError,
    PayloadError,
    ReadRequest,
    StreamDeframer,
    decode_packet,
    decode_request,
)

SETTINGS = settings(max_examples=300, deadline=None)
EXPECTED = (PayloadError, FrameError)


@SETTINGS
@given(st.integers(0, 12), st.binary(max_size=128))
def test_request_decoder(command: int, data: bytes) -> None:
    with contextlib.suppress(EXPECTED):
        decode_request(command, data)


@SETTINGS
@given(st.binary(max_size=256))
def test_entry_decoders(data: bytes) -> None:
    for decode in (entries.decode_symbol_entry, entries.decode_datatype_entry):
        with contextlib.suppress(EXPECTED):
            decode(data, 0)
    with contextlib.suppress(EXPECTED):
        stream.decode_notification(data)


@SETTINGS
@given(st.binary(max_size=256), st.integers(0, 2**32 - 1))
def test_sum_decoders(data: bytes, count: int) -> None:
    for decode in (
        sums.decode_sum_read,
        sums.decode_sum_write,
        sums.decode_sum_read_write,
        sums.decode_sum_add_notifications,
        sums.decode_sum_handles,
    ):
        with contextlib.suppress(EXPECTED):
            decode(data, count)


@SETTINGS
@given(st.binary(max_size=512))
def test_stream_and_packet_decoders(data: bytes) -> None:
    try:
        for _, body in StreamDeframer(max_frame_bytes=4096).feed(data):
            decode_packet(body)
    except EXPECTED:
        pass


def test_mutated_entries_never_escape_as_other_errors() -> None:
    from tests.unit.ads.double import STATUS, SYMBOLS

    raw_symbol = entries.encode_symbol_entry(SYMBOLS[6])
    raw_type = entries.encode_datatype_entry(STATUS)
    for raw, decode in ((raw_symbol, entries.decode_symbol_entry),
                        (raw_type, entries.decode_datatype_entry)):  # fmt: skip
        for i in range(len(raw)):
            for value in (0x00, 0xFF, 0x7F):
                mutated = raw[:i] + bytes((value,)) + raw[i + 1 :]
                with contextlib.suppress(EXPECTED):
                    decode(mutated, 0)
    with pytest.raises(PayloadError):
        entries.decode_datatype_entry(raw_type[:-8], 0)


def test_decoders_read_known_frames() -> None:
    """Frames laid out by hand from Beckhoff's ADS specification decode to the right values."""
    # AMS/TCP: reserved 0, length 44; AMS header to 5.1.2.3.1.1:851 from 10.0.0.7.1.1:32905,
    # command 2 (read), flags 4, 12 data bytes, no error, invoke id 0x01020304; then the read
    # request: index group 0xF005 (value by handle), offset = handle 0x03000001, 4 bytes.
    frame = bytes.fromhex(
        "0000" "2c000000"
        "050102030101" "5303" "0a0000070101" "8980"
        "0200" "0400" "0c000000" "00000000" "04030201"
        "05f00000" "01000003" "04000000"
    )  # fmt: skip
    ((tcp_command, body),) = StreamDeframer().feed(frame)
    packet = decode_packet(body)
    assert tcp_command == 0
    assert packet.header.target_net_id == bytes((5, 1, 2, 3, 1, 1))
    assert (packet.header.target_port, packet.header.source_port) == (851, 32905)
    assert packet.header.source_net_id == bytes((10, 0, 0, 7, 1, 1))
    assert (packet.header.command, packet.header.state_flags) == (2, 4)
    assert (packet.header.length, packet.header.invoke_id) == (12, 0x01020304)
    assert decode_request(2, packet.data) == ReadRequest(0xF005, 0x0300_0001, 4)
    # Add notification: group 0x4040, offset 0, 4 bytes, mode 4 (on change), max delay 0,
    # cycle 10000 x 100 ns = 1 ms, 16 reserved bytes.
    add = bytes.fromhex("404000000000000004000000040000000000000010270000")
    assert decode_request(6, add + bytes(16)) == AddNotificationRequest(0x4040, 0, 4, 4, 0, 10000)
    # Device notification: 28 bytes follow the length; one stamp, one sample of handle 7.
    note = bytes.fromhex(
        "1c000000" "01000000" "0080a6d3e4a1d901" "01000000" "07000000" "04000000" "2a000000"
    )  # fmt: skip
    assert stream.decode_notification(note) == [
        stream.Stamp(0x01D9A1E4D3A68000, ((7, b"\x2a\x00\x00\x00"),))
    ]
    # Sum read of two sub-reads (group, offset, length).
    subs = bytes.fromhex("40400000000000000400000020f000000800000002000000")
    assert sums.decode_sum_read(subs, 2) == [(0x4040, 0, 4), (0xF020, 8, 2)]
    # Symbol entry: length 44 (41 padded to 4), group 0x4040, offset 16, size 4, type 19
    # (ADST_UINT32), flags 0, name "abc", type "UDINT", no comment.
    entry = bytes.fromhex(
        "2c000000" "40400000" "10000000" "04000000" "13000000" "00000000"
        "0300" "0500" "0000" "61626300" "5544494e5400" "00" "000000"
    )  # fmt: skip
    symbol, end = entries.decode_symbol_entry(entry, 0)
    assert end == 44
    assert (symbol.name, symbol.type_name, symbol.comment) == ("abc", "UDINT", "")
    assert (symbol.index_group, symbol.index_offset, symbol.size, symbol.ads_type) == (
        0x4040, 16, 4, 19,
    )  # fmt: skip
