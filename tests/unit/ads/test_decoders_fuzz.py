"""Every decoder turns arbitrary bytes into a record or a PayloadError/FrameError, nothing else."""

from __future__ import annotations

import contextlib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fakes.ads import entries, stream, sums
from fakes.ads.codec import FrameError, PayloadError, StreamDeframer, decode_packet, decode_request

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
