"""The Net F/T codec without sockets: requests, records, status words, calibration, sequences."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.netft import (
    Calibration,
    Command,
    NetFtError,
    RdtRecord,
    SequenceTracker,
    StatusKind,
    decode_records,
    decode_request,
    decode_status,
    encode_records,
    encode_request,
    parse_calibration,
    to_reading,
)

U32 = 1 << 32


def test_request_layout_is_header_command_count_big_endian() -> None:
    assert encode_request(Command.START_BUFFERED, 10) == bytes.fromhex("1234 0003 0000000a")
    assert encode_request(Command.STOP) == bytes.fromhex("1234 0000 00000000")
    assert decode_request(bytes.fromhex("1234 0042 00000000")) == (Command.SET_BIAS, 0)


@pytest.mark.parametrize(
    "data", [b"", b"\x12\x34\x00\x02\x00\x00\x00", bytes.fromhex("4321000200000000")]
)
def test_bad_requests_are_refused(data: bytes) -> None:
    with pytest.raises(NetFtError):
        decode_request(data)


def test_record_layout_matches_the_documented_struct() -> None:
    raw = struct.pack(">IIIiiiiii", U32 - 1, 7, 0x80020000, -1, 2, -3, 4, -5, 6)
    (rec,) = decode_records(raw)
    assert rec == RdtRecord(U32 - 1, 7, 0x80020000, (-1, 2, -3, 4, -5, 6))
    assert encode_records([rec]) == raw


def test_buffered_datagrams_hold_several_records_and_partial_ones_are_refused() -> None:
    recs = [RdtRecord(i, 10 * i, 0, (i, 0, 0, 0, 0, -i)) for i in range(5)]
    data = encode_records(recs)
    assert len(data) == 5 * 36
    assert decode_records(data) == recs
    with pytest.raises(NetFtError, match="36-byte"):
        decode_records(data[:-1])
    with pytest.raises(NetFtError):
        decode_records(b"")


@pytest.mark.parametrize(
    ("word", "kind"),
    [
        (0, StatusKind.HEALTHY),
        (0x80020000, StatusKind.SATURATED),  # bit 31 with bit 17: saturation, not a bare error
        (0x80030000, StatusKind.SATURATED),  # saturation wins over the monitor latch
        (0x00020000, StatusKind.SATURATED),
        (0x80010000, StatusKind.WARNING),  # monitor latch only
        (0x80000004, StatusKind.ERROR),
        (0x80000000, StatusKind.ERROR),
        (0x00000100, StatusKind.WARNING),
    ],
)
def test_status_words(word: int, kind: StatusKind) -> None:
    status = decode_status(word)
    assert status.kind is kind
    assert status.ok == (kind in (StatusKind.HEALTHY, StatusKind.WARNING))
    assert f"0x{word:08X}" in status.describe()


def test_status_out_of_range_is_refused() -> None:
    with pytest.raises(NetFtError):
        decode_status(U32)


XML = (
    "<netft><setserial>FT1234</setserial><cfgcpf>{cpf}</cfgcpf><cfgcpt>{cpt}</cfgcpt>"
    "<scfgfu>{fu}</scfgfu><scfgtu>{tu}</scfgtu><comrdtrate>7000</comrdtrate>"
    "<comrdtbsiz>40</comrdtbsiz></netft>"
)


def test_calibration_comes_from_the_document_in_its_units() -> None:
    cal = parse_calibration(XML.format(cpf=123456, cpt=654321, fu="lbf", tu="lbf-in"))
    assert (cal.counts_per_force, cal.counts_per_torque) == (123456.0, 654321.0)
    assert cal.serial == "FT1234" and cal.rdt_rate_hz == 7000.0 and cal.rdt_buffer_size == 40
    rec = RdtRecord(1, 1, 0, (123456, -246912, 0, 654321, 0, 0))
    r = to_reading(rec, cal)
    assert r.force_n == pytest.approx((4.4482216152605, -8.896443230521, 0.0))
    assert r.torque_nm[0] == pytest.approx(0.1129848290276167)


def test_si_units_scale_by_counts_only() -> None:
    cal = parse_calibration(XML.format(cpf=1e6, cpt=1e6, fu="N", tu="N-m"))
    assert isinstance(cal, Calibration)
    assert cal.force_n(-9_810_000) == pytest.approx(-9.81)
    assert cal.torque_nm(500_000) == pytest.approx(0.5)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("not xml <", "not XML"),
        ("<netft><cfgcpt>1</cfgcpt><scfgfu>N</scfgfu><scfgtu>Nm</scfgtu></netft>", "cfgcpf"),
        (XML.format(cpf=0, cpt=1, fu="N", tu="Nm"), "> 0"),
        (XML.format(cpf="abc", cpt=1, fu="N", tu="Nm"), "not a number"),
        (XML.format(cpf=1, cpt=1, fu="furlong", tu="Nm"), "unknown force unit"),
        (XML.format(cpf=1, cpt=1, fu="N", tu="ft"), "unknown torque unit"),
    ],
)
def test_bad_calibration_documents_say_what_is_wrong(text: str, message: str) -> None:
    with pytest.raises(NetFtError, match=message):
        parse_calibration(text)


def _track(seqs: list[int]) -> SequenceTracker:
    t = SequenceTracker()
    for s in seqs:
        t.accept(s)
    return t


def test_gaps_reordering_and_duplicates_are_told_apart() -> None:
    t = _track([1, 2, 4, 3, 5, 5, 8, 2, 9])
    assert (t.unique, t.lost, t.reordered, t.duplicates) == (7, 2, 1, 2)  # 6, 7 lost


def test_sequences_wrap_at_2_to_the_32() -> None:
    t = _track([U32 - 2, U32 - 1, 1, 0, 2, 4])  # 0 late, 3 lost
    assert (t.unique, t.lost, t.reordered, t.duplicates) == (6, 1, 1, 0)
    assert t.newest == 4


def test_loss_against_the_requested_count_includes_the_ends() -> None:
    t = _track([2, 3, 5])  # asked for 0..6: 0, 1, 4 and 6 are lost; gaps alone see only 4
    assert t.lost == 1
    assert t.lost_against(7) == 4


def test_gaps_wider_than_the_window_are_lost_for_good() -> None:
    t = SequenceTracker(window=10)
    for s in (0, 100, 50):
        t.accept(s)
    assert t.lost == 98 and t.reordered == 1  # 50 came late, after it was given up


@settings(max_examples=200, deadline=None)
@given(
    start=st.integers(0, U32 - 1),
    plan=st.lists(st.sampled_from(["keep", "drop", "dup"]), min_size=2, max_size=300),
    swaps=st.lists(st.integers(0, 400), max_size=20),
)
def test_exact_counts_for_any_mix_of_faults(start: int, plan: list[str], swaps: list[int]) -> None:
    plan[0] = plan[-1] = "keep"  # the ends are known to be sent
    wire: list[int] = []
    dropped = dups = 0
    for i, action in enumerate(plan):
        seq = (start + i) % U32
        if action == "drop":
            dropped += 1
            continue
        wire.append(seq)
        if action == "dup":
            wire.append(seq)
            dups += 1
    firsts = {seq: wire.index(seq) for seq in set(wire)}
    used: set[int] = set()
    swapped = 0
    for p in sorted(set(swaps)):
        q = p + 1
        if q >= len(wire) or p in used or q in used or wire[p] == wire[q]:
            continue
        if firsts[wire[p]] != p or firsts[wire[q]] != q:
            continue  # swap two first arrivals only: that makes exactly one late record
        wire[p], wire[q] = wire[q], wire[p]
        firsts[wire[p]], firsts[wire[q]] = p, q
        used |= {p, q}
        swapped += 1
    t = _track(wire)
    assert (t.lost, t.duplicates, t.reordered) == (dropped, dups, swapped)
    assert t.unique == len(plan) - dropped
    assert t.lost_against(len(plan)) == dropped


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=400))
def test_any_datagram_decodes_or_is_refused_clearly(data: bytes) -> None:
    try:
        records = decode_records(data)
    except NetFtError:
        assert not data or len(data) % 36
        return
    assert len(records) == len(data) // 36
    assert encode_records(records) == data
    for r in records:
        decode_status(r.status)  # every 32-bit word classifies
