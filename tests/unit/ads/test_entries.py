"""Symbol and data-type entries, upload info and sum sub-requests."""

from __future__ import annotations

import struct

import pytest

from fakes.ads import entries, sums
from fakes.ads.codec import AddNotificationRequest, PayloadError
from tests.unit.ads.double import ARRAY, E_MODE, STATUS, SYMBOLS


def test_symbol_entry_layout() -> None:
    symbol = SYMBOLS[0]
    raw = entries.encode_symbol_entry(symbol)
    length, ig, io, size, ads_type, flags, n, t, c = struct.unpack_from("<IIIIIIHHH", raw)
    assert length == len(raw) and length % 4 == 0
    assert (ig, io, size, ads_type) == (0x4040, 0, 4, 19)
    assert (n, t, c) == (len("GVL_Test.nCounter"), 5, len("cycle counter"))
    assert raw[30:].startswith(b"GVL_Test.nCounter\0UDINT\0cycle counter\0")
    assert flags == 0


def test_symbol_entries_round_trip_with_attributes() -> None:
    table = entries.encode_symbol_table(SYMBOLS)
    decoded = entries.decode_symbol_table(table, len(SYMBOLS))
    assert [s.name for s in decoded] == [s.name for s in SYMBOLS]
    linked = decoded[6]
    assert linked.attributes == {"TcLinkTo": "x"}
    assert linked.flags & 0x1000  # ADSSYMBOLFLAG_ATTRIBUTES
    with pytest.raises(PayloadError):
        entries.decode_symbol_table(table[:-4], len(SYMBOLS))


def test_datatype_entry_with_members() -> None:
    raw = entries.encode_datatype_entry(STATUS)
    assert struct.unpack_from("<I", raw)[0] == len(raw)
    decoded, end = entries.decode_datatype_entry(raw)
    assert end == len(raw)
    assert (decoded.name, decoded.size, decoded.flags & 1) == ("ST_Status", 11, 1)
    assert [(m.name, m.type_name, m.offset, m.size) for m in decoded.sub_items] == [
        ("nState", "INT", 0, 2), ("fPos", "LREAL", 2, 8), ("bOk", "BOOL", 10, 1),
    ]  # fmt: skip
    assert decoded.sub_items[1].comment == "position [m]"
    assert decoded.attributes == {"pack_mode": "1"}


def test_datatype_entry_array_and_enum() -> None:
    array, _ = entries.decode_datatype_entry(entries.encode_datatype_entry(ARRAY))
    assert (array.type_name, array.array_dims) == ("INT", ((0, 10),))
    enum, _ = entries.decode_datatype_entry(entries.encode_datatype_entry(E_MODE))
    assert enum.enum_values == (("Idle", 0), ("Run", 1), ("Fault", -1))


def test_datatype_entry_negative_lower_bound() -> None:
    from fakes.softplc.tables import DataTypeEntry

    entry = DataTypeEntry("ARRAY [-2..2] OF INT", 10, 2, base_type="INT", array_dims=((-2, 5),))
    decoded, _ = entries.decode_datatype_entry(entries.encode_datatype_entry(entry))
    assert decoded.array_dims == ((-2, 5),)


def test_upload_info_sizes() -> None:
    assert struct.unpack("<II", entries.encode_upload_info(8, 400)) == (8, 400)
    info2 = entries.encode_upload_info2(8, 400, 3, 300)
    assert struct.unpack("<6I", info2) == (8, 400, 3, 300, 0, 0)


def test_sum_requests_round_trip() -> None:
    reads = [(0x4040, 0, 4), (0xF020, 8, 2)]
    assert sums.decode_sum_read(sums.encode_sum_read(reads), 2) == reads
    writes = [(0x4040, 0, b"\x01\x02"), (0xF030, 4, b"abcd")]
    assert sums.decode_sum_write(sums.encode_sum_write(writes), 2) == writes
    rws = [(0xF003, 0, 4, b"GVL.a\0"), (0xF003, 0, 4, b"GVL.bb\0")]
    assert sums.decode_sum_read_write(sums.encode_sum_read_write(rws), 2) == rws
    with pytest.raises(PayloadError):
        sums.decode_sum_write(sums.encode_sum_write(writes)[:-1], 2)
    with pytest.raises(PayloadError):
        sums.decode_sum_read(sums.encode_sum_read(reads), 3)


def test_sum_add_notifications_layout() -> None:
    raw = struct.pack("<IIIIII16s", 0x4040, 4, 8, 3, 10, 20, bytes(16)) * 2
    notes = sums.decode_sum_add_notifications(raw, 2)
    assert notes == [AddNotificationRequest(0x4040, 4, 8, 3, 10, 20)] * 2
    assert sums.decode_sum_handles(struct.pack("<II", 5, 6), 2) == [5, 6]
